"""GUIDED setpoints of the plant (sans-I/O): SET_POSITION_TARGET_GLOBAL_INT / _LOCAL_NED and
SET_ATTITUDE_TARGET decoded exactly as ``GCS_MAVLINK_Rover::handle_set_position_target_*`` and
``handle_set_attitude_target`` do (Rover's type-mask bits: POS 0-1, VEL 3-4, ACC 6-7, YAW 10,
YAW_RATE 11); ignored (counted as ``not_guided``) outside GUIDED.  The 3 s target timeout lives in
the autopilot (``sim.autopilot``).  Handlers send nothing back.
"""

from __future__ import annotations

import math
from typing import Any

from protocols.geo import e7_to_deg
from protocols.mavlink import mav
from sim.mav_common import (
    ACC_IGNORE, ATT_THROTTLE_IGNORE, ATT_YAW_RATE_IGNORE, GLOBAL_FRAMES, LOCAL_FRAMES, POS_IGNORE, VEL_IGNORE,
    YAW_IGNORE, YAW_RATE_IGNORE, finite, quaternion_yaw_rad, valid_latlon_e7, wrap_2pi,
)

_BODY_FRAMES = (mav.MAV_FRAME_BODY_NED, mav.MAV_FRAME_BODY_OFFSET_NED)


def speed_max(ap: Any) -> float:
    """Rover ``Mode::get_speed_default``: WP_SPEED, or CRUISE_SPEED when WP_SPEED is 0."""
    wp = float(ap.params.get("WP_SPEED", 0.0))
    return wp if wp > 0 else float(ap.params.get("CRUISE_SPEED", 2.0))


def _guided(v: Any) -> bool:
    if v.ap.mode == "GUIDED":
        return True
    v.reject("not_guided")
    return False


def apply_targets(v: Any, *, pos_ne, vx, vy, yaw, yaw_rate, mask, body_yaw=None) -> None:
    """The branch ladder of ``GCS_MAVLINK_Rover::handle_set_position_target_*``."""
    pos_ignore = bool(mask & POS_IGNORE)
    vel_ignore = bool(mask & VEL_IGNORE)
    acc_ignore = bool(mask & ACC_IGNORE)
    yaw_ignore = bool(mask & YAW_IGNORE)
    yaw_rate_ignore = bool(mask & YAW_RATE_IGNORE)
    ap, now = v.ap, v.now_s
    speed = course = rate = 0.0
    if not vel_ignore:
        if not finite(vx, vy):
            v.reject("nan_velocity")
            return
        speed = min(math.hypot(vx, vy), speed_max(ap))
        course = math.atan2(vy, vx) + (body_yaw or 0.0)
    if not yaw_ignore:
        if not finite(yaw):
            v.reject("nan_yaw")
            return
        course = float(yaw) + (body_yaw or 0.0)
    if not yaw_rate_ignore:
        if not finite(yaw_rate):
            v.reject("nan_yaw_rate")
            return
        rate = float(yaw_rate)
    speed_dir = -1.0 if (not vel_ignore and (not yaw_ignore or not yaw_rate_ignore) and vx < 0) else 1.0
    course = wrap_2pi(course)
    if not pos_ignore:
        if pos_ne is not None:
            ap.guided_position(pos_ne[0], pos_ne[1], now)
    elif not vel_ignore and acc_ignore and yaw_ignore and yaw_rate_ignore:
        ap.guided_velocity(course, speed_dir * speed, now)
    elif not vel_ignore and acc_ignore and yaw_ignore and not yaw_rate_ignore:
        ap.guided_yaw_rate(rate, speed_dir * speed, now)
    elif not vel_ignore and acc_ignore and not yaw_ignore and yaw_rate_ignore:
        ap.guided_heading(course, speed_dir * speed, now)
    elif vel_ignore and acc_ignore and not yaw_ignore and yaw_rate_ignore:
        ap.guided_heading(course, 0.0, now)
    elif vel_ignore and acc_ignore and yaw_ignore and not yaw_rate_ignore:
        ap.guided_yaw_rate(rate, 0.0, now)
    else:
        v.reject("unsupported_type_mask")


def on_global_int(v: Any, msg: Any, link: Any) -> list[Any]:
    if not _guided(v):
        return []
    if msg.coordinate_frame not in GLOBAL_FRAMES:
        v.reject("bad_frame")
        return []
    pos_ne = None
    if not (msg.type_mask & POS_IGNORE):
        if not valid_latlon_e7(msg.lat_int, msg.lon_int):
            v.reject("bad_latlon")
            return []
        pos_ne = v.to_ned(e7_to_deg(msg.lat_int), e7_to_deg(msg.lon_int))
    apply_targets(v, pos_ne=pos_ne, vx=msg.vx, vy=msg.vy, yaw=msg.yaw, yaw_rate=msg.yaw_rate, mask=msg.type_mask)
    return []


def on_local_ned(v: Any, msg: Any, link: Any) -> list[Any]:
    if not _guided(v):
        return []
    frame = msg.coordinate_frame
    if frame not in LOCAL_FRAMES:
        v.reject("bad_frame")
        return []
    f = v.own_fields()
    pos_ne = None
    if not (msg.type_mask & POS_IGNORE):
        if not finite(msg.x, msg.y) or abs(msg.x) > 1e7 or abs(msg.y) > 1e7:
            v.reject("bad_position")
            return []
        if frame in _BODY_FRAMES:
            c, s = math.cos(f["heading"]), math.sin(f["heading"])
            pos_ne = (f["north"] + msg.x * c - msg.y * s, f["east"] + msg.x * s + msg.y * c)
        elif frame == mav.MAV_FRAME_LOCAL_OFFSET_NED:
            pos_ne = (f["north"] + msg.x, f["east"] + msg.y)
        else:   # MAV_FRAME_LOCAL_NED: offset from the EKF origin = the scenario origin
            pos_ne = (float(msg.x), float(msg.y))
    body_yaw = f["heading"] if frame in _BODY_FRAMES else None
    apply_targets(v, pos_ne=pos_ne, vx=msg.vx, vy=msg.vy, yaw=msg.yaw, yaw_rate=msg.yaw_rate,
                  mask=msg.type_mask, body_yaw=body_yaw)
    return []


def on_attitude(v: Any, msg: Any, link: Any) -> list[Any]:
    """Rover ``handle_set_attitude_target``: speed = thrust x WP_SPEED; heading from q."""
    if not _guided(v):
        return []
    if msg.type_mask & ATT_THROTTLE_IGNORE:
        v.reject("throttle_ignored")
        return []
    if not finite(msg.thrust):
        v.reject("nan_thrust")
        return []
    speed = speed_max(v.ap) * min(max(float(msg.thrust), -1.0), 1.0)
    if msg.type_mask & ATT_YAW_RATE_IGNORE:
        if not finite(*msg.q) or all(abs(c) < 1e-12 for c in msg.q):
            v.reject("bad_quaternion")
            return []
        v.ap.guided_heading(wrap_2pi(quaternion_yaw_rad(msg.q)), speed, v.now_s)
    else:
        if not finite(msg.body_yaw_rate):
            v.reject("nan_yaw_rate")
            return []
        v.ap.guided_yaw_rate(float(msg.body_yaw_rate), speed, v.now_s)
    return []
