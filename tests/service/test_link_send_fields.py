"""The link's heartbeat and velocity setpoint go out through ``MavCodec.encode_fields`` (no message
object): the very frames (bytes, sequence numbers, counters) that ``send(mav.*_encode(...))`` made."""

from __future__ import annotations

import math

from protocols.mavlink import mav
from service.config import load_config
from service.link import VELOCITY_ONLY_TYPE_MASK, AutopilotLink, velocity_ned


class _Capture:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def send(self, data: bytes) -> None:
        self.frames.append(bytes(data))


def _link() -> AutopilotLink:
    link = AutopilotLink(load_config("config/usv-colav.toml").mavlink)
    link.endpoint = _Capture()
    link.target_system, link.target_component = 1, 1
    return link


def _old_way(link: AutopilotLink, course_rad: float, speed_mps: float, boot_ms: int) -> None:
    link.send(link._tx.mav.heartbeat_encode(mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                                            mav.MAV_STATE_ACTIVE))
    vx, vy = velocity_ned(course_rad, speed_mps)
    link.send(link._tx.mav.set_position_target_global_int_encode(
        int(boot_ms) & 0xFFFFFFFF, link.target_system, link.target_component, mav.MAV_FRAME_GLOBAL_INT,
        VELOCITY_ONLY_TYPE_MASK, 0, 0, 0.0, vx, vy, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))


def test_heartbeat_and_setpoint_frames_are_the_encoded_messages():
    new, old = _link(), _link()
    for k in range(300):                       # (past a sequence number wrap)
        course, speed, boot = (k * 0.37) % (2 * math.pi), (k % 7) * 0.9, k * 250 + (2**32 if k % 50 == 0 else 0)
        new.send_heartbeat()
        new.send_velocity_setpoint(course, speed, boot)
        _old_way(old, course, speed, boot)
    assert new.endpoint.frames == old.endpoint.frames
    assert (new._tx.mav.seq, new._tx.mav.total_packets_sent, new._tx.mav.total_bytes_sent) == (
        old._tx.mav.seq, old._tx.mav.total_packets_sent, old._tx.mav.total_bytes_sent)
    assert new._tx.stats == old._tx.stats
    assert new.stats.heartbeats_out == 300 and new.stats.setpoints_out == 300
