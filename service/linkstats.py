"""Counters and wire-format helpers of the MAVLink link (``service.link``): kept apart so the link
module stays about the link.  Re-exported by ``service.link``."""

from __future__ import annotations

import math
import unicodedata
from dataclasses import dataclass, field

STATUSTEXT_CHUNK = 50


@dataclass
class LinkStats:
    messages_in: int = 0
    by_type: dict[str, int] = field(default_factory=dict)
    foreign_messages: int = 0        # from systems other than the autopilot (GCS, other vehicles)
    own_echoes: int = 0              # our own frames routed back to us
    autopilot_heartbeats: int = 0
    heartbeats_out: int = 0
    link_up: int = 0                 # autopilot heartbeat (re)gained
    link_lost: int = 0
    reopens: int = 0
    commands_sent: int = 0
    command_retries: int = 0
    command_timeouts: int = 0
    acks_in: int = 0
    acks_unmatched: int = 0
    stream_requests: int = 0
    stream_requests_ok: int = 0
    param_reads: int = 0
    statustexts_out: int = 0
    setpoints_out: int = 0
    mode_requests: int = 0
    handler_errors: int = 0
    bad_bytes: int = 0               # sum of the codecs' bad_data (updated on read)
    params_rejected: int = 0         # PARAM_VALUE not requested, or not from the autopilot component
    foreign_component: int = 0       # own-ship / mode / ACK / AIS messages from another component
    other_autopilot: int = 0         # autopilot heartbeats from another sysid/compid than the pinned one

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["by_type"] = dict(self.by_type)
        return d


def velocity_ned(course_rad: float, speed_mps: float) -> tuple[float, float]:
    """Compass course χ (clockwise from north) and speed v -> NED ``(vx, vy) = (v cos χ, v sin χ)`` in m/s
    (the frame of SET_POSITION_TARGET_GLOBAL_INT vx/vy; Rover steers to ``atan2(vy, vx)``)."""
    return speed_mps * math.cos(course_rad), speed_mps * math.sin(course_rad)


def ascii_text(text: str) -> str:
    """STATUSTEXT is ASCII on the wire (pymavlink decodes it as ASCII): ° -> 'deg', accents dropped."""
    text = text.replace("°", "deg")
    return unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")


def statustext_chunks(text: str, size: int = STATUSTEXT_CHUNK) -> list[str]:
    t = ascii_text(text)
    if not t:
        return [""]
    return [t[i:i + size] for i in range(0, len(t), size)]
