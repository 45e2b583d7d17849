"""MAVLink routing between the plant's links and per-link stream rates, as ArduPilot does them.

Sans-I/O: a *link* is whatever key the caller gives (the runner uses the endpoint index; a
single-link caller uses the default ``0``), like ArduPilot's ``mavlink_channel_t``.

Routing (``libraries/GCS_MAVLink/MAVLink_routing.cpp``, ``check_and_forward``):

* Every message received teaches a route ``(sysid, compid) -> link`` (not for sysid 0 or our own
  ids; at most ``MAX_ROUTES`` = 20, ``MAVLINK_MAX_ROUTES``).
* HEARTBEAT goes to every *active* link (one that has received MAVLink) except the one it came
  in on and those where that sysid/compid itself was heard (``handle_heartbeat``).
* Other messages: targets are taken from ``target_system`` / ``target_component`` (absent or 0 =
  broadcast).  A message only for us is not forwarded.  Otherwise it goes, once per link and never
  back on the incoming link, to every link with a route that matches: any route for a broadcast
  system; routes of the target system (of the target component too when the message is for our
  system and names a component).  It is processed locally when it is for our system and our (or any)
  component, or when it is for our system and nothing was forwarded (rule 1e).
* RADIO / RADIO_STATUS and ADSB_VEHICLE are never forwarded.  Private channels and
  ``no_route_mask`` are not modelled (no plant link needs them).

Forwarded frames are the original bytes (``msg.get_msgbuf()``): source ids and sequence numbers stay
the sender's.

Streams (``GCS_MAVLINK::handle_request_data_stream`` / ``set_message_interval``, the ``SRn_``
parameters): each link has its own schedule.  REQUEST_DATA_STREAM and MAV_CMD_SET_MESSAGE_INTERVAL
change only the schedule of the link they came in on, so a GCS asking for 4 Hz on its link leaves a
companion computer's 5 Hz on another link alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Hashable

from protocols.mavlink import mav
from sim.mav_common import (
    ID_AIS_VESSEL, ID_ATTITUDE, ID_EXTENDED_SYS_STATE, ID_GLOBAL_POSITION_INT, ID_GPS_RAW_INT, ID_HEARTBEAT,
    ID_HOME_POSITION, ID_LOCAL_POSITION_NED, ID_MISSION_CURRENT, ID_NAV_CONTROLLER_OUTPUT,
    ID_POSITION_TARGET_GLOBAL_INT, ID_SYS_STATUS, ID_SYSTEM_TIME, ID_VFR_HUD,
)

Link = Hashable
MAX_ROUTES = 20
_NEVER_FORWARD = frozenset({"RADIO", "RADIO_STATUS", "ADSB_VEHICLE"})

# SRx_ stream groups (Rover/GCS_Mavlink.cpp), restricted to what this plant produces.
STREAM_GROUPS: dict[str, tuple[int, ...]] = {
    "EXT_STAT": (ID_SYS_STATUS, ID_MISSION_CURRENT, ID_GPS_RAW_INT, ID_NAV_CONTROLLER_OUTPUT,
                 ID_POSITION_TARGET_GLOBAL_INT),
    "POSITION": (ID_GLOBAL_POSITION_INT, ID_LOCAL_POSITION_NED),
    "EXTRA1": (ID_ATTITUDE,),
    "EXTRA2": (ID_VFR_HUD,),
    "EXTRA3": (ID_SYSTEM_TIME,),
    "ADSB": (ID_AIS_VESSEL,),
}
# MAV_DATA_STREAM ids -> group (REQUEST_DATA_STREAM); ADSB has no MAV_DATA_STREAM id.
DATA_STREAM_GROUPS = {
    mav.MAV_DATA_STREAM_EXTENDED_STATUS: "EXT_STAT",
    mav.MAV_DATA_STREAM_POSITION: "POSITION",
    mav.MAV_DATA_STREAM_EXTRA1: "EXTRA1",
    mav.MAV_DATA_STREAM_EXTRA2: "EXTRA2",
    mav.MAV_DATA_STREAM_EXTRA3: "EXTRA3",
}
# Default rates (Hz) as a Rover SITL with a GCS attached typically streams them.
DEFAULT_GROUP_RATES_HZ = {"EXT_STAT": 2.0, "POSITION": 5.0, "EXTRA1": 10.0, "EXTRA2": 4.0,
                          "EXTRA3": 1.0, "ADSB": 0.0}
HEARTBEAT_INTERVAL_S = 1.0


def _default_intervals() -> dict[int, float]:
    out = {mid: (1.0 / rate if rate > 0 else 0.0)
           for group, rate in DEFAULT_GROUP_RATES_HZ.items() for mid in STREAM_GROUPS[group]}
    out[ID_HEARTBEAT] = HEARTBEAT_INTERVAL_S
    out[ID_HOME_POSITION] = 0.0
    out[ID_EXTENDED_SYS_STATE] = 0.0
    return out


DEFAULT_INTERVALS_S = _default_intervals()


# --------------------------------------------------------------------------------------- routing
@dataclass(frozen=True, slots=True)
class Route:
    sysid: int
    compid: int
    link: Link
    mavtype: int = 0


@dataclass
class Router:
    """ArduPilot's ``MAVLink_routing`` over caller-chosen link keys."""

    system_id: int
    component_id: int
    routes: list[Route] = field(default_factory=list)
    active: list[Link] = field(default_factory=list)     # links that have received MAVLink, in order
    forwarded: int = 0

    def learn(self, link: Link, msg: Any) -> None:
        """``learn_route`` (and the channel becomes active)."""
        if link not in self.active:
            self.active.append(link)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if sysid == 0 or (sysid, compid) == (self.system_id, self.component_id):
            return
        for i, r in enumerate(self.routes):
            if (r.sysid, r.compid, r.link) == (sysid, compid, link):
                if r.mavtype == 0 and msg.get_type() == "HEARTBEAT":
                    self.routes[i] = Route(sysid, compid, link, int(msg.type))
                return
        if len(self.routes) < MAX_ROUTES:
            mavtype = int(msg.type) if msg.get_type() == "HEARTBEAT" else 0
            self.routes.append(Route(sysid, compid, link, mavtype))

    def check_and_forward(self, link: Link, msg: Any) -> tuple[bool, list[Link]]:
        """(process locally?, links to forward the frame to) for ``msg`` received on ``link``."""
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if (sysid, compid) == (self.system_id, self.component_id):
            return True, []          # our own frame looped back (the caller counts it)
        self.learn(link, msg)
        mtype = msg.get_type()
        if mtype in _NEVER_FORWARD:
            return True, []
        if mtype == "HEARTBEAT":
            own_links = {r.link for r in self.routes if (r.sysid, r.compid) == (sysid, compid)}
            out = [lk for lk in self.active if lk != link and lk not in own_links]
            self.forwarded += len(out)
            return True, out
        ts = getattr(msg, "target_system", -1)
        tc = getattr(msg, "target_component", -1)
        broadcast_system = ts in (0, -1)
        broadcast_component = tc in (0, -1)
        match_system = broadcast_system or ts == self.system_id
        local = match_system and (broadcast_component or tc == self.component_id)
        if local and not broadcast_system and not broadcast_component:
            return True, []
        out: list[Link] = []
        for r in self.routes:
            if r.link == link or r.link in out:
                continue
            if broadcast_system or (ts == r.sysid and (broadcast_component or tc == r.compid or not match_system)):
                out.append(r.link)
        if not out and match_system:
            local = True
        self.forwarded += len(out)
        return local, out


# --------------------------------------------------------------------------------------- streams
class LinkStreams:
    """One link's stream schedule: ``{msgid: interval_s}`` (0 = off) and when each is next due."""

    def __init__(self) -> None:
        self.intervals_s: dict[int, float] = dict(DEFAULT_INTERVALS_S)
        self._next_due: dict[int, float] = {}
        self._earliest_due = -math.inf

    def set_interval(self, mid: int, interval_s: float) -> None:
        self.intervals_s[mid] = max(float(interval_s), 0.0)
        self._next_due.pop(mid, None)
        self._earliest_due = -math.inf

    def set_group_rate(self, groups: list[str], rate_hz: float) -> None:
        """REQUEST_DATA_STREAM: every message of the groups at ``rate_hz`` (0 stops them)."""
        for g in groups:
            for mid in STREAM_GROUPS[g]:
                self.set_interval(mid, 1.0 / rate_hz if rate_hz > 0 else 0.0)

    def interval_us(self, mid: int) -> int:
        """GET_MESSAGE_INTERVAL's answer: microseconds, -1 when off."""
        interval = self.intervals_s.get(mid, 0.0)
        return int(round(interval * 1e6)) if interval > 0 else -1

    def due(self, now: float) -> list[int]:
        """Message ids due at ``now`` (each advanced by its interval; re-anchored if behind)."""
        if now + 1e-9 < self._earliest_due:
            return []
        out: list[int] = []
        earliest = math.inf
        next_due = self._next_due
        for mid, interval in self.intervals_s.items():
            if interval <= 0.0:
                continue
            due = next_due.get(mid, now)       # first emission now
            if now + 1e-9 >= due:
                out.append(mid)
                due += interval
                if due <= now:                 # fell behind (e.g. a big step): re-anchor
                    due = now + interval
            next_due[mid] = due
            earliest = min(earliest, due)
        self._earliest_due = earliest
        return out


def data_stream_groups(stream_id: int) -> list[str] | None:
    """REQUEST_DATA_STREAM's ``req_stream_id`` -> stream groups (None = no such stream)."""
    if stream_id == mav.MAV_DATA_STREAM_ALL:
        return list(DATA_STREAM_GROUPS.values())
    g = DATA_STREAM_GROUPS.get(stream_id)
    return [g] if g is not None else None
