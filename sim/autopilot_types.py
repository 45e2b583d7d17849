"""Value types and constants of the plant's autopilot (:mod:`sim.autopilot`, which re-exports them):
Rover mode numbers, MAV_CMD ids the autopilot acts on, default parameters, mission items, the events
it emits and what it reports for NAV_CONTROLLER_OUTPUT / POSITION_TARGET_GLOBAL_INT."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from protocols.ardupilot import ROVER_MODES

#: the Rover modes this plant implements (numbers: protocols.ardupilot.ROVER_MODES)
MODE_NUMBERS: dict[str, int] = {m: ROVER_MODES[m] for m in ("MANUAL", "HOLD", "LOITER", "AUTO", "RTL", "GUIDED")}
MODE_NAMES: dict[int, str] = {v: k for k, v in MODE_NUMBERS.items()}

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_SPLINE_WAYPOINT = 82
MAV_CMD_DO_CHANGE_SPEED = 178
NAV_WAYPOINT_COMMANDS = frozenset({MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_SPLINE_WAYPOINT})

MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_NOTICE = 5
MAV_SEVERITY_INFO = 6

DEFAULT_PARAMS: dict[str, float] = {
    "CRUISE_SPEED": 5.0,
    "WP_SPEED": 0.0,
    "WP_RADIUS": 5.0,
    "LOIT_RADIUS": 5.0,
    "RTL_SPEED": 0.0,
    "MIS_RESTART": 0.0,
    "GUID_TIMEOUT": 3.0,
    "WP_DECEL": 0.5,
    "LOS_LOOKAHEAD": 20.0,
    "SPEED_MAX": 10.0,
    "STOP_RUNOUT": 2.9,
    # GUIDED course/speed targets: 0 = direct heading and speed control, as ArduPilot Rover's
    # ModeGuided (HeadingAndSpeed) does; 1 = the paper's trajectory tracking (Eqs 26-28 on a reference
    # point advancing at the commanded velocity), which overshoots the speed while it catches up.
    "SIM_GUID_TRACK": 0.0,
}


# ----------------------------------------------------------------------------- value types
@dataclass(frozen=True, slots=True)
class MissionItem:
    """One mission item.  ``north_m``/``east_m`` are local NED (the MAVLink layer converts lat/lon
    with ``protocols.geo.LocalFrame``); the raw MAVLink fields are kept so a download returns
    exactly what was uploaded."""

    seq: int
    command: int = MAV_CMD_NAV_WAYPOINT
    north_m: float = 0.0
    east_m: float = 0.0
    frame: int = 3  # MAV_FRAME_GLOBAL_RELATIVE_ALT
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int | float = 0
    y: int | float = 0
    z: float = 0.0
    autocontinue: int = 1
    current: int = 0
    mission_type: int = 0


@dataclass(frozen=True, slots=True)
class ItemReached:
    seq: int


@dataclass(frozen=True, slots=True)
class MissionCurrent:
    seq: int


@dataclass(frozen=True, slots=True)
class StatusText:
    severity: int
    text: str


@dataclass(frozen=True, slots=True)
class ModeChanged:
    mode: str
    custom_mode: int = 0


@dataclass(frozen=True, slots=True)
class NavOutput:
    """NAV_CONTROLLER_OUTPUT content: desired course, bearing to the target, distance, cross-track."""

    nav_bearing_rad: float = 0.0      # desired course (compass)
    target_bearing_rad: float = 0.0   # bearing from the boat to the active target point
    wp_dist_m: float = 0.0
    xtrack_error_m: float = 0.0       # + = boat right (starboard) of the leg


@dataclass(frozen=True, slots=True)
class PositionTarget:
    """What GUIDED is flying (for POSITION_TARGET_GLOBAL_INT)."""

    kind: str                      # "velocity" | "heading" | "yaw_rate" | "position" | "stop"
    north_m: float | None = None   # position targets / hold point
    east_m: float | None = None
    course_rad: float | None = None
    speed_mps: float = 0.0
    yaw_rate_rps: float | None = None
    time_s: float = 0.0

    @property
    def velocity_ned_mps(self) -> tuple[float, float]:
        if self.course_rad is None:
            return (0.0, 0.0)
        return (self.speed_mps * math.cos(self.course_rad), self.speed_mps * math.sin(self.course_rad))


class _StateLike(Protocol):
    north_m: float
    east_m: float
    heading_rad: float
    cog_rad: float
    sog_mps: float


@dataclass(slots=True)
class _Guided:
    kind: str = "stop"
    course_rad: float | None = None
    speed_mps: float = 0.0
    yaw_rate_rps: float | None = None
    north_m: float | None = None
    east_m: float | None = None
    t_s: float = 0.0
    timed_out: bool = False
