"""Constants and small helpers shared by the plant's MAVLink pieces (``sim/mav_*.py``).

Message ids the plant produces, Rover's mode flags and type-mask bits, and the value checks every
handler uses.  No state, no I/O.
"""

from __future__ import annotations

import math
from typing import Any, Iterable

from protocols.mavlink import mav

AUTOPILOT_MODES = frozenset({"AUTO", "GUIDED", "RTL", "LOITER"})   # Mode::is_autopilot_mode() in Rover
MANUAL_INPUT_MODES = frozenset({"MANUAL"})                         # Mode::has_manual_input()

FORCE_ARM_MAGIC = 21196

# Rover's type-mask bits (Rover/defines.h: only x/y are looked at, z is a boat's don't-care)
POS_IGNORE = (1 << 0) | (1 << 1)
VEL_IGNORE = (1 << 3) | (1 << 4)
ACC_IGNORE = (1 << 6) | (1 << 7)
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE = 1 << 11
ATT_YAW_RATE_IGNORE = 1 << 2
ATT_THROTTLE_IGNORE = 1 << 6

GLOBAL_FRAMES = frozenset({
    mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})
LOCAL_FRAMES = frozenset({mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_OFFSET_NED, mav.MAV_FRAME_BODY_NED,
                          mav.MAV_FRAME_BODY_OFFSET_NED})

# message ids we can produce
M = mav
ID_HEARTBEAT = M.MAVLINK_MSG_ID_HEARTBEAT
ID_SYS_STATUS = M.MAVLINK_MSG_ID_SYS_STATUS
ID_SYSTEM_TIME = M.MAVLINK_MSG_ID_SYSTEM_TIME
ID_GPS_RAW_INT = M.MAVLINK_MSG_ID_GPS_RAW_INT
ID_ATTITUDE = M.MAVLINK_MSG_ID_ATTITUDE
ID_LOCAL_POSITION_NED = M.MAVLINK_MSG_ID_LOCAL_POSITION_NED
ID_GLOBAL_POSITION_INT = M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
ID_MISSION_CURRENT = M.MAVLINK_MSG_ID_MISSION_CURRENT
ID_NAV_CONTROLLER_OUTPUT = M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT
ID_VFR_HUD = M.MAVLINK_MSG_ID_VFR_HUD
ID_POSITION_TARGET_GLOBAL_INT = M.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT
ID_AUTOPILOT_VERSION = M.MAVLINK_MSG_ID_AUTOPILOT_VERSION
ID_HOME_POSITION = M.MAVLINK_MSG_ID_HOME_POSITION
ID_AIS_VESSEL = M.MAVLINK_MSG_ID_AIS_VESSEL
ID_EXTENDED_SYS_STATE = M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE

# messages a client may ask for with MAV_CMD_REQUEST_MESSAGE / SET_MESSAGE_INTERVAL
PRODUCIBLE = frozenset({ID_HEARTBEAT, ID_SYS_STATUS, ID_SYSTEM_TIME, ID_GPS_RAW_INT, ID_ATTITUDE,
                        ID_LOCAL_POSITION_NED, ID_GLOBAL_POSITION_INT, ID_MISSION_CURRENT,
                        ID_NAV_CONTROLLER_OUTPUT, ID_VFR_HUD, ID_POSITION_TARGET_GLOBAL_INT,
                        ID_AUTOPILOT_VERSION, ID_HOME_POSITION, ID_AIS_VESSEL, ID_EXTENDED_SYS_STATE})


def finite(*xs: float) -> bool:
    return all(isinstance(x, (int, float)) and math.isfinite(x) for x in xs)


def wrap_2pi(a: float) -> float:
    return a % (2.0 * math.pi)


def cdeg_0_36000(rad: float) -> int:
    """Compass angle (rad) -> centidegrees in [0, 35999]."""
    c = int(round(math.degrees(wrap_2pi(rad)) * 100.0))
    return 0 if c >= 36000 else c


def valid_latlon_e7(lat_e7: int, lon_e7: int) -> bool:
    """ArduPilot ``check_latlng``: |lat| <= 90 deg, |lon| <= 180 deg."""
    return abs(lat_e7) <= 900000000 and abs(lon_e7) <= 1800000000


def valid_latlon_deg(lat: float, lon: float) -> bool:
    """A usable position in degrees (0/0 is ArduPilot's "no position")."""
    return finite(lat, lon) and abs(lat) <= 90 and abs(lon) <= 180 and not (lat == 0 and lon == 0)


def quaternion_yaw_rad(q: Iterable[float]) -> float:
    """Yaw (rad, NED, clockwise from north) of a [w, x, y, z] quaternion (ZYX Euler, as
    ArduPilot's ``Quaternion::get_euler_yaw``)."""
    w, x, y, z = (float(c) for c in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def ok_reason(res: Any) -> tuple[bool, str]:
    """The autopilot's ``(ok, reason)`` answers (``set_mode``, ``arm``); a bare bool is also taken."""
    if isinstance(res, tuple):
        return bool(res[0]), str(res[1]) if len(res) > 1 else ""
    return bool(res), ""
