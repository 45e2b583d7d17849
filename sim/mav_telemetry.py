"""Telemetry messages of the plant's MAVLink face, built from the plant's state (no I/O).

``fields(v, msgid)`` returns one message as its class and constructor arguments, ``build(v, msgid)``
the message object (pymavlink, not yet packed); either None when it does not apply now.  ``v`` is
the :class:`sim.mavlink_vehicle.MavlinkVehicle` (``ap`` / ``plant`` / ``now_s`` / ``own_fields()`` /
``home_ned`` give the state).

What it imitates (ArduPilot Rover 4.5, ``Rover/GCS_Mavlink.cpp``):

* HEARTBEAT: MAV_TYPE_SURFACE_BOAT, MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode = CUSTOM_MODE_ENABLED |
  MANUAL_INPUT_ENABLED (MANUAL) | GUIDED_ENABLED (AUTO, GUIDED, RTL, LOITER) | SAFETY_ARMED (armed);
  Rover never sets AUTO_ENABLED.  custom_mode = Rover mode number; system_status STANDBY in HOLD,
  ACTIVE otherwise.
* NAV_CONTROLLER_OUTPUT and POSITION_TARGET_GLOBAL_INT only in autopilot modes; in AUTO / RTL the
  position target is the destination (``get_desired_location``).
"""

from __future__ import annotations

import math
from typing import Any, Tuple

from protocols.geo import deg_to_e7
from protocols.mavlink import mav
from sim.dynamics import wrap_pi
from sim.mav_common import (
    AUTOPILOT_MODES, ID_ATTITUDE, ID_AUTOPILOT_VERSION, ID_EXTENDED_SYS_STATE, ID_GLOBAL_POSITION_INT,
    ID_GPS_RAW_INT, ID_HEARTBEAT, ID_HOME_POSITION, ID_LOCAL_POSITION_NED, ID_MISSION_CURRENT,
    ID_NAV_CONTROLLER_OUTPUT, ID_POSITION_TARGET_GLOBAL_INT, ID_SYS_STATUS, ID_SYSTEM_TIME, ID_VFR_HUD,
    MANUAL_INPUT_MODES, POS_IGNORE, VEL_IGNORE, YAW_IGNORE, YAW_RATE_IGNORE, cdeg_0_36000, finite, wrap_2pi,
)

FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (7 << 8) | mav.FIRMWARE_VERSION_TYPE_OFFICIAL
CAPABILITIES = (mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mav.MAV_PROTOCOL_CAPABILITY_COMPASS_CALIBRATION)

SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_GPS
           | mav.MAV_SYS_STATUS_AHRS | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
           | mav.MAV_SYS_STATUS_SENSOR_BATTERY)


#: a message as its class and its constructor's arguments (the dialect's ``*_encode`` arguments, in order)
Fields = Tuple[type, tuple]


def _heartbeat(v: Any) -> Fields:
    ap = v.ap
    mode = ap.mode
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if mode in MANUAL_INPUT_MODES:
        base |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    if mode in AUTOPILOT_MODES:
        base |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
    if ap.armed:
        base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
    status = mav.MAV_STATE_STANDBY if mode == "HOLD" else mav.MAV_STATE_ACTIVE
    return (mav.MAVLink_heartbeat_message, (mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
                                 int(ap.custom_mode), status, 3))


def _mission_current(v: Any) -> Fields:
    ap = v.ap
    n = len(ap.mission)
    seq = ap.current_seq
    mode = ap.mode
    if n <= 1:
        state = mav.MISSION_STATE_NO_MISSION
    elif ap.mission_complete:
        state = mav.MISSION_STATE_COMPLETE
    elif mode == "AUTO":
        state = mav.MISSION_STATE_ACTIVE
    elif seq > 1:
        state = mav.MISSION_STATE_PAUSED
    else:
        state = mav.MISSION_STATE_NOT_STARTED
    return (mav.MAVLink_mission_current_message, (seq, max(n - 1, 0), state, 1 if mode == "AUTO" else 0))


def _nav_output(v: Any) -> Fields | None:
    if v.ap.mode not in AUTOPILOT_MODES:
        return None      # Rover sends it only in autopilot modes
    nav = v.ap.nav_output
    nb, tb, wd, xt = (float(x) if finite(x) else 0.0 for x in
                      (nav.nav_bearing_rad, nav.target_bearing_rad, nav.wp_dist_m, nav.xtrack_error_m))
    return (mav.MAVLink_nav_controller_output_message, (
        0.0, 0.0, int(round(math.degrees(wrap_pi(nb)))), int(round(math.degrees(wrap_pi(tb)))),
        int(min(max(wd, 0.0), 65535)), 0.0, 0.0, xt))


def _position_target(v: Any) -> Fields | None:
    """POSITION_TARGET_GLOBAL_INT: what GUIDED (or AUTO/RTL) is driving to / at."""
    ap = v.ap
    mode = ap.mode
    if mode not in AUTOPILOT_MODES:
        return None
    north = east = course = yaw_rate = None
    speed = 0.0
    pt = ap.position_target
    if pt is not None:
        north, east, course, speed, yaw_rate = pt.north_m, pt.east_m, pt.course_rad, pt.speed_mps, pt.yaw_rate_rps
    elif mode == "RTL":
        north, east = v.home_ned
    elif mode == "AUTO":
        seq, items = ap.current_seq, ap.mission
        if 0 < seq < len(items):
            north, east = items[seq].north_m, items[seq].east_m
    if pt is None and north is None:
        return None
    f = v.own_fields()
    mask = 0xF000 | (1 << 2) | (1 << 5) | (1 << 6) | (1 << 7) | (1 << 8)
    if north is not None and east is not None and finite(north, east):
        lat, lon = v.latlon(float(north), float(east))
    else:
        lat, lon = f["lat"], f["lon"]
        mask |= POS_IGNORE
    vx = vy = yaw = yr = 0.0
    if course is not None and finite(course, speed):
        vx, vy = float(speed) * math.cos(course), float(speed) * math.sin(course)
        yaw = wrap_pi(float(course))
    else:
        mask |= VEL_IGNORE | YAW_IGNORE
    if yaw_rate is not None and finite(yaw_rate):
        yr = float(yaw_rate)
    else:
        mask |= YAW_RATE_IGNORE
    return (mav.MAVLink_position_target_global_int_message, (
        v.time_boot_ms, mav.MAV_FRAME_GLOBAL_INT, mask, deg_to_e7(lat), deg_to_e7(lon), 0.0,
        vx, vy, 0.0, 0.0, 0.0, 0.0, yaw, yr))


def _home_position(v: Any) -> Fields:
    home = v.home_ned
    lat, lon = v.latlon(*home)
    return (mav.MAVLink_home_position_message, (deg_to_e7(lat), deg_to_e7(lon), 0, home[0], home[1], 0.0,
                                     [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(round(v.now_s * 1e6))))


def _autopilot_version(v: Any) -> Fields:
    return (mav.MAVLink_autopilot_version_message, (
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x1209, 0x5741,
        0x5553564341560000 | v.system_id))


def fields(v: Any, mid: int) -> Fields | None:
    """One telemetry message by id as ``(message class, constructor arguments)``, or None if it does
    not apply right now (``MavlinkVehicle.send_fields`` packs it without building the message)."""
    special = _SPECIAL.get(mid)
    if special is not None:
        return special(v)
    if mid == ID_EXTENDED_SYS_STATE:   # ArduPilot's generic one: Rover has no VTOL / landed state
        return (mav.MAVLink_extended_sys_state_message, (mav.MAV_VTOL_STATE_UNDEFINED, mav.MAV_LANDED_STATE_UNDEFINED))
    if mid == ID_SYS_STATUS:
        return (mav.MAVLink_sys_status_message, (SENSORS, SENSORS, SENSORS, 100, 12600, -1, -1, 0, 0, 0, 0, 0, 0))
    if mid == ID_SYSTEM_TIME:
        return (mav.MAVLink_system_time_message, (int(round((v.unix_epoch_s + v.now_s) * 1e6)), v.time_boot_ms))
    f = v.own_fields()
    lat, lon = f["lat"], f["lon"]
    if mid == ID_GLOBAL_POSITION_INT:
        return (mav.MAVLink_global_position_int_message, (
            v.time_boot_ms, deg_to_e7(lat), deg_to_e7(lon), 0, 0,
            int(round(f["vn"] * 100.0)), int(round(f["ve"] * 100.0)), 0, cdeg_0_36000(f["heading"])))
    if mid == ID_LOCAL_POSITION_NED:
        return (mav.MAVLink_local_position_ned_message,
                (v.time_boot_ms, f["north"], f["east"], 0.0, f["vn"], f["ve"], 0.0))
    if mid == ID_ATTITUDE:
        return (mav.MAVLink_attitude_message, (v.time_boot_ms, 0.0, 0.0, wrap_pi(f["heading"]), 0.0, 0.0, f["r"]))
    if mid == ID_VFR_HUD:
        thr = int(round(v.plant.throttle_signed_pct))
        hdg = int(round(math.degrees(wrap_2pi(f["heading"])))) % 360
        # VFR_HUD.throttle is uint16 (0..100): astern thrust is reported by its magnitude
        return (mav.MAVLink_vfr_hud_message, (f["sog"], f["sog"], hdg, min(abs(thr), 100), 0.0, 0.0))
    if mid == ID_GPS_RAW_INT:
        cog = cdeg_0_36000(f["cog"]) if f["sog"] > 0.05 else 0
        return (mav.MAVLink_gps_raw_int_message, (int(round(v.now_s * 1e6)), mav.GPS_FIX_TYPE_RTK_FIXED, deg_to_e7(lat),
                                     deg_to_e7(lon), 0, 70, 120, int(round(f["sog"] * 100.0)), cog, 16))
    return None


_SPECIAL = {
    ID_HEARTBEAT: _heartbeat,
    ID_MISSION_CURRENT: _mission_current,
    ID_NAV_CONTROLLER_OUTPUT: _nav_output,
    ID_POSITION_TARGET_GLOBAL_INT: _position_target,
    ID_HOME_POSITION: _home_position,
    ID_AUTOPILOT_VERSION: _autopilot_version,
}


def _message(f: Fields | None) -> Any | None:
    return None if f is None else f[0](*f[1])      # (what the dialect's ``*_encode`` methods do)


def build(v: Any, mid: int) -> Any | None:
    """One telemetry message by id (a pymavlink message object, not yet packed), or None if it does
    not apply right now."""
    return _message(fields(v, mid))


def heartbeat(v: Any) -> Any:
    return _message(_heartbeat(v))


def mission_current(v: Any) -> Any:
    return _message(_mission_current(v))


def nav_output(v: Any) -> Any | None:
    return _message(_nav_output(v))


def position_target(v: Any) -> Any | None:
    return _message(_position_target(v))


def home_position(v: Any) -> Any:
    return _message(_home_position(v))


def autopilot_version(v: Any) -> Any:
    return _message(_autopilot_version(v))
