"""ArduPilot Rover constants shared by the service and the SITL plant (no pymavlink import).

``ROVER_MODES``: Rover's ``custom_mode`` numbers (ArduPilot Rover/mode.h, ``enum class Mode::Number``;
the same numbers as the ardupilotmega dialect's ``ROVER_MODE_*``, tested).
"""

from __future__ import annotations

__all__ = ["ROVER_MODES", "ROVER_MODE_NAMES"]

ROVER_MODES: dict[str, int] = {
    "MANUAL": 0, "ACRO": 1, "STEERING": 3, "HOLD": 4, "LOITER": 5, "FOLLOW": 6, "SIMPLE": 7,
    "DOCK": 8, "CIRCLE": 9, "AUTO": 10, "RTL": 11, "SMART_RTL": 12, "GUIDED": 15,
    "INITIALISING": 16,
}
ROVER_MODE_NAMES: dict[int, str] = {v: k for k, v in ROVER_MODES.items()}
