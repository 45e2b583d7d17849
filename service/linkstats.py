"""Counters and wire-format helpers of the MAVLink link (``service.link``): kept apart so the link
module stays about the link.  Re-exported by ``service.link``."""

from __future__ import annotations

import asyncio
import logging
import math
import unicodedata
from dataclasses import dataclass, field

from protocols.mavlink import mav

STATUSTEXT_CHUNK = 50
log = logging.getLogger("usv_colav.link")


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


def silence_reason(link) -> str:
    """Why no autopilot is heard, as far as this side can tell."""
    ep = link.endpoint
    if ep is None:
        return "the link could not be opened (retrying)"
    if ep.last_error:
        return f"{ep.last_error} (retrying)"
    if ep.peer_count == 0:
        return {"udpin": "no datagram received yet", "tcpin": "no client connected"}.get(
            ep.spec.kind, "not connected")
    if ep.stats.bytes_in == 0:
        return "connected, but nothing received"
    sg = link.signer
    if sum(c.stats.messages_in for c in link._rx.values()) == 0:
        if sg is not None and sg.stats.rejected_total:
            why = ", ".join(f"{k} {v}" for k, v in sorted(sg.stats.rejected.items()))
            return (f"MAVLink received, but not signed with our key ({why}): is signing set up on "
                    "the autopilot with the same passphrase?")
        return "bytes received, but no valid MAVLink 2 (wrong baud rate or protocol?)"
    if link._pinned:
        return (f"MAVLink received, but no HEARTBEAT from the configured autopilot "
                f"{link.target_system}:{link.target_component}")
    return "MAVLink received, but no autopilot HEARTBEAT (only GCS / companion ones)"


def warn_silent(link, now: float, repeat_s: float) -> None:
    """WARNING with the reason when no autopilot heartbeat for ``heartbeat_timeout_s`` (since start
    or since it was lost), then again every ``repeat_s``."""
    since = link.last_heartbeat_wall if link.last_heartbeat_wall is not None else link._started_wall
    if since is None or now - since < link.cfg.heartbeat_timeout_s:
        return
    if link._warned_wall is not None and now - link._warned_wall < repeat_s:
        return
    link._warned_wall = now
    log.warning("event=no_autopilot url=%s silent_s=%.0f reason=%r", link.url, now - since,
                link.silence_reason())


async def set_mode_confirmed(link, custom_mode: int, timeout_s: float | None = None,
                             retries: int | None = None) -> bool:
    """Change mode; True once COMMAND_ACK accepted *and* a heartbeat shows ``custom_mode``."""
    timeout_s = link.cfg.command_timeout_s if timeout_s is None else timeout_s
    retries = link.cfg.command_retries if retries is None else retries
    loop = asyncio.get_running_loop()
    for attempt in range(retries + 1):
        hb = loop.create_future()
        entry = (custom_mode, hb)
        link._mode_waiters.append(entry)
        try:
            result = await link.command(
                mav.MAV_CMD_DO_SET_MODE, (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode),
                timeout_s=timeout_s, retries=0)
            if result == mav.MAV_RESULT_ACCEPTED:
                if link.custom_mode == custom_mode:
                    return True
                try:
                    await asyncio.wait_for(hb, max(timeout_s, 2.5 * link.cfg.heartbeat_period_s))
                    return True
                except asyncio.TimeoutError:
                    pass
        finally:
            if entry in link._mode_waiters:
                link._mode_waiters.remove(entry)
        if attempt < retries:
            link.stats.command_retries += 1
    return False
