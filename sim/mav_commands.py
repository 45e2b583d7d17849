"""COMMAND_LONG / COMMAND_INT / SET_MODE of the plant (sans-I/O), as ArduPilot Rover answers them.

Every command gets a COMMAND_ACK (MAV_RESULT_UNSUPPORTED when unknown), sent back on the link it
came in on; messages a command produces (a HEARTBEAT after a mode change, HOME_POSITION, ...) follow
the ACK.  A handler is ``fn(v, msg, p, lat_lon) -> (result, [messages])`` with ``p`` the seven
parameters (COMMAND_INT: x, y as raw integers) and ``lat_lon`` the position in degrees.
"""

from __future__ import annotations

from typing import Any

from protocols.geo import e7_to_deg
from protocols.mavlink import mav
from sim import mav_telemetry as tm
from sim.autopilot import MODE_NAMES
from sim.mav_common import (
    AUTOPILOT_MODES, ID_AIS_VESSEL, ID_AUTOPILOT_VERSION, PRODUCIBLE, finite, ok_reason,
    valid_latlon_deg,
)
from sim.mav_routing import DEFAULT_INTERVALS_S

R = mav


def handle(v: Any, msg: Any, link: Any) -> list[Any]:
    """COMMAND_LONG or COMMAND_INT -> [COMMAND_ACK, what follows it]."""
    v.stats.commands += 1
    cmd = int(msg.command)
    if msg.get_type() == "COMMAND_INT":
        p = [msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z]
        lat_lon = (e7_to_deg(msg.x), e7_to_deg(msg.y))
    else:
        p = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
        lat_lon = (msg.param5, msg.param6)
    fn = COMMANDS.get(cmd)
    if fn is None:
        return [_ack(v, msg, cmd, R.MAV_RESULT_UNSUPPORTED)]
    result, after = fn(v, msg, p, lat_lon, link)
    return [_ack(v, msg, cmd, result)] + [m for m in after if m is not None]


def _ack(v: Any, msg: Any, command: int, result: int) -> Any:
    return v.mk.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())


def _nan(v: Any, *xs: float) -> bool:
    if finite(*xs):
        return False
    v.reject("nan_param")
    return True


def _arm(v, msg, p, *_):
    if _nan(v, p[0], p[1]):
        return R.MAV_RESULT_DENIED, []
    if p[0] not in (0.0, 1.0):
        return R.MAV_RESULT_UNSUPPORTED, []
    want = p[0] == 1.0
    if v.ap.armed == want:
        return R.MAV_RESULT_ACCEPTED, []
    # force (21196) skips the pre-arm checks in ArduPilot; this autopilot has none to skip
    ok, reason = ok_reason(v.ap.arm(want))
    if not ok:
        what = "Arm" if want else "Disarm"
        v.send_statustext(R.MAV_SEVERITY_CRITICAL, f"{what}: {reason or 'failed'}")
        return R.MAV_RESULT_FAILED, []
    return R.MAV_RESULT_ACCEPTED, [tm.heartbeat(v)]


def set_mode_common(v: Any, base_mode: float, custom_mode: float) -> int:
    """ArduPilot ``GCS_MAVLINK::_set_mode_common``."""
    if _nan(v, base_mode, custom_mode):
        return R.MAV_RESULT_DENIED
    if not int(base_mode) & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return R.MAV_RESULT_DENIED
    number = int(custom_mode)
    if number not in MODE_NAMES:
        v.reject("bad_mode")
        return R.MAV_RESULT_FAILED
    ok, _reason = ok_reason(v.ap.set_mode(number))
    return R.MAV_RESULT_ACCEPTED if ok else R.MAV_RESULT_FAILED


def on_set_mode(v: Any, msg: Any, link: Any) -> list[Any]:
    """SET_MODE: ArduPilot acks it with a COMMAND_ACK whose "command" is the message id (11)."""
    res = set_mode_common(v, float(msg.base_mode), float(msg.custom_mode))
    out = [_ack(v, msg, R.MAVLINK_MSG_ID_SET_MODE, res)]
    return out + [tm.heartbeat(v)] if res == R.MAV_RESULT_ACCEPTED else out


def _do_set_mode(v, msg, p, *_):
    res = set_mode_common(v, p[0], p[1])
    return res, ([tm.heartbeat(v)] if res == R.MAV_RESULT_ACCEPTED else [])


def _mode_command(mode: str):
    """A command that just switches mode (NAV_RETURN_TO_LAUNCH, MISSION_START)."""
    def handler(v, msg, p, *_):
        ok, _r = ok_reason(v.ap.set_mode(mode))
        return (R.MAV_RESULT_ACCEPTED if ok else R.MAV_RESULT_FAILED), []
    return handler


def _request_message(v, msg, p, *_):
    if _nan(v, p[0]):
        return R.MAV_RESULT_DENIED, []
    mid = int(p[0])
    if mid not in PRODUCIBLE:
        return R.MAV_RESULT_FAILED, []
    if mid == ID_AIS_VESSEL:
        return R.MAV_RESULT_ACCEPTED, []   # AP sends the next due vessel, if any
    m = tm.build(v, mid)
    return (R.MAV_RESULT_ACCEPTED, [m]) if m is not None else (R.MAV_RESULT_FAILED, [])


def _request_caps(v, msg, p, *_):
    return R.MAV_RESULT_ACCEPTED, ([tm.autopilot_version(v)] if p[0] == 1.0 else [])


def _get_home(v, msg, p, *_):
    return R.MAV_RESULT_ACCEPTED, [tm.home_position(v)]


def _set_message_interval(v, msg, p, lat_lon, link):
    """ArduPilot ``GCS_MAVLINK::set_message_interval`` on the asking link: -1 stops, 0 = default,
    < 1 ms -> 1 ms, > 60 s -> 60 s."""
    if _nan(v, p[0], p[1]):
        return R.MAV_RESULT_DENIED, []
    mid, interval_us = int(p[0]), int(p[1])
    if mid not in PRODUCIBLE or mid == ID_AUTOPILOT_VERSION:
        v.send_statustext(R.MAV_SEVERITY_INFO, f"No ap_message for mavlink id ({mid})")
        return R.MAV_RESULT_DENIED, []
    if interval_us == 0:
        interval_s = DEFAULT_INTERVALS_S.get(mid, 0.0)
    elif interval_us == -1:
        interval_s = 0.0
    elif interval_us < 0:
        return R.MAV_RESULT_DENIED, []
    else:
        interval_s = min(max(interval_us, 1000), 60_000_000) * 1e-6
    v.streams(link).set_interval(mid, interval_s)
    return R.MAV_RESULT_ACCEPTED, []


def _get_message_interval(v, msg, p, lat_lon, link):
    if _nan(v, p[0]):
        return R.MAV_RESULT_DENIED, []
    mid = int(p[0])
    if mid not in PRODUCIBLE:
        return R.MAV_RESULT_FAILED, [v.mk.message_interval_encode(mid, 0)]
    return R.MAV_RESULT_ACCEPTED, [v.mk.message_interval_encode(mid, v.streams(link).interval_us(mid))]


def _change_speed(v, msg, p, *_):
    speed = p[1]
    if _nan(v, speed):
        return R.MAV_RESULT_DENIED, []
    if v.ap.mode not in AUTOPILOT_MODES:
        return R.MAV_RESULT_FAILED, []   # Mode::set_desired_speed is false in MANUAL/HOLD
    if speed < 0:
        return R.MAV_RESULT_ACCEPTED, []   # -1: "no change" (MAVLink spec)
    return (R.MAV_RESULT_ACCEPTED if v.ap.change_speed(float(speed)) else R.MAV_RESULT_FAILED), []


def _set_mission_current(v, msg, p, *_):
    if _nan(v, p[0]):
        return R.MAV_RESULT_DENIED, []
    seq = int(p[0])
    if seq < 0 or not v.ap.set_current(seq):
        return R.MAV_RESULT_FAILED, []
    return R.MAV_RESULT_ACCEPTED, [tm.mission_current(v)]


def _do_set_home(v, msg, p, lat_lon, link):
    if p[0] == 1.0:
        f = v.own_fields()
        v.home_ned = (f["north"], f["east"])
        return R.MAV_RESULT_ACCEPTED, [tm.home_position(v)]
    if not valid_latlon_deg(*lat_lon):
        v.reject("bad_latlon")
        return R.MAV_RESULT_FAILED, []
    v.home_ned = v.to_ned(float(lat_lon[0]), float(lat_lon[1]))
    return R.MAV_RESULT_ACCEPTED, [tm.home_position(v)]


def _do_reposition(v, msg, p, lat_lon, link):
    """Rover ``handle_command_int_do_reposition``."""
    change_mode = finite(p[1]) and (int(p[1]) & R.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE)
    if v.ap.mode != "GUIDED" and not change_mode:
        return R.MAV_RESULT_DENIED, []
    if not valid_latlon_deg(*lat_lon):
        v.reject("bad_latlon")
        return R.MAV_RESULT_DENIED, []
    if v.ap.mode != "GUIDED":
        ok, _r = ok_reason(v.ap.set_mode("GUIDED"))
        if not ok:
            return R.MAV_RESULT_FAILED, []
    if finite(p[0]) and p[0] > 0:
        v.ap.change_speed(float(p[0]))
    north, east = v.to_ned(float(lat_lon[0]), float(lat_lon[1]))
    v.ap.guided_position(north, east, v.now_s)
    return R.MAV_RESULT_ACCEPTED, []


COMMANDS = {
    R.MAV_CMD_COMPONENT_ARM_DISARM: _arm,
    R.MAV_CMD_DO_SET_MODE: _do_set_mode,
    R.MAV_CMD_REQUEST_MESSAGE: _request_message,
    R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _request_caps,
    R.MAV_CMD_GET_HOME_POSITION: _get_home,
    R.MAV_CMD_SET_MESSAGE_INTERVAL: _set_message_interval,
    R.MAV_CMD_GET_MESSAGE_INTERVAL: _get_message_interval,
    R.MAV_CMD_DO_CHANGE_SPEED: _change_speed,
    R.MAV_CMD_DO_SET_MISSION_CURRENT: _set_mission_current,
    R.MAV_CMD_DO_SET_HOME: _do_set_home,
    R.MAV_CMD_DO_REPOSITION: _do_reposition,
    R.MAV_CMD_NAV_RETURN_TO_LAUNCH: _mode_command("RTL"),
    R.MAV_CMD_MISSION_START: _mode_command("AUTO"),
}
