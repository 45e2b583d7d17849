"""MAVLink 2 (ardupilotmega dialect) codec and asyncio endpoints, shared by the service and the plant.

Importing this package sets ``MAVLINK20=1`` (if unset) *before* pymavlink's dialect is imported, so every
frame we pack is MAVLink 2.  ``mav`` is the dialect module (message classes and enums).
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "ardupilotmega")

from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

__all__ = ["mav"]
