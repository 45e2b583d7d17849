"""Sans-I/O MAVLink vehicle for the SITL plant: it looks like an ArduPilot Rover boat on the wire.

Bytes (or parsed messages) go in, MAVLink 2 frames come out; everything is driven by the plant's
simulated time (``plant.t_s``), so the same rules hold in real time and sped up.  No sockets,
clocks or tasks here: :mod:`sim.runner` owns those.

Public API (``link`` is optional everywhere; a single-link caller never names it)::

    v = MavlinkVehicle(plant, system_id=1, component_id=1, ais_vessel_always=False, links=(0,))
    v.receive(data: bytes, peer: str, link=0)   # raw bytes from one peer (one MavCodec per peer)
    v.handle_message(msg, link=0)               # an already parsed pymavlink message
    v.update()                                  # once per plant step: telemetry, timeouts, events
    v.push_ais(reports)                         # AIS reports that became due (AIS_VESSEL, id 301)
    v.drain_frames(link=0) -> list[bytes]       # frames queued for that link since the last drain
    v.drain(link=0) -> bytes                    # the same, concatenated
    v.drain_links() -> {link: [bytes, ...]}     # every link's frames (the runner's multi-link flush)
    v.register_param(name, getter, setter=None) # a plant-side SIM_* parameter
    v.stats, v.codec_stats, v.router, v.streams(link).intervals_s

A *link* is ArduPilot's channel (one SERIALn port): the runner uses the endpoint index.  As in
ArduPilot each link has its own stream rates (REQUEST_DATA_STREAM, SET_MESSAGE_INTERVAL) and its own
outgoing sequence numbers; replies go back on the link the request came in on; STATUSTEXT, mode-change
HEARTBEATs, MISSION_ITEM_REACHED and PARAM_SET answers go to every link; messages between other
systems are forwarded between links by :class:`sim.mav_routing.Router` (``MAVLink_routing.cpp``), so a
GCS on one link sees a companion computer's HEARTBEAT and STATUSTEXT from another.

The protocol pieces: :mod:`sim.mav_routing` (routing, per-link streams), :mod:`sim.mav_telemetry`
(what is streamed), :mod:`sim.mav_commands` (COMMAND_LONG/INT, SET_MODE), :mod:`sim.mav_guided`
(GUIDED setpoints), :mod:`sim.mav_params` (PARAM protocol), :mod:`sim.mav_mission` (mission server).
Garbage, CRC errors, unknown ids (counted by the codec) and out-of-range fields (NaN, bad enums, bad
lat/lon; counted in ``stats.rejected``) are dropped; a handler exception is counted, never raised.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Hashable, Iterable

from protocols.mavlink import mav
from protocols.mavlink.codec import MavCodec
from sim import mav_commands, mav_guided, mav_signing, mav_telemetry
from sim.autopilot import MODE_NUMBERS
from sim.mav_common import (
    ACC_IGNORE, ID_AIS_VESSEL, ID_HEARTBEAT, ID_MISSION_CURRENT, POS_IGNORE, VEL_IGNORE, YAW_IGNORE,
    YAW_RATE_IGNORE, quaternion_yaw_rad,
)
from sim.mav_mission import MissionServer
from sim.mav_params import ParamServer
from sim.mav_routing import STREAM_GROUPS, LinkStreams, Router, data_stream_groups

log = logging.getLogger(__name__)

DEFAULT_LINK = 0
AIS_RESEND_S = 30.0            # ArduPilot's AP_AIS re-sends an unchanged vessel after this long
MAX_PEERS = 256                # bound per-peer parser state against address churn


@dataclass
class VehicleStats:
    """What came in and what we did with it."""

    messages_in: int = 0
    messages_out: int = 0          # frames queued (a broadcast to n links counts n)
    forwarded: int = 0             # frames routed from one link to another
    commands: int = 0
    other_target: int = 0          # addressed to another system / component: not acted on
    handler_errors: int = 0        # a bug in a handler: message dropped, vehicle keeps running
    reboots: int = 0
    unhandled: dict[str, int] = field(default_factory=dict)   # valid messages we do not act on
    rejected: dict[str, int] = field(default_factory=dict)    # bad fields, wrong mode, bad mask...

    def reject(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1


@dataclass
class _Link:
    tx: MavCodec                   # this link's outgoing sequence numbers
    streams: LinkStreams = field(default_factory=LinkStreams)
    out: list[bytes] = field(default_factory=list)


@dataclass
class _AisEntry:
    fields: dict
    updated_s: float
    sent_s: float = -math.inf


class MavlinkVehicle:
    """ArduPilot-Rover-like MAVLink face of a :class:`sim.plant.Plant` (sans-I/O)."""

    def __init__(self, plant: Any, *, system_id: int = 1, component_id: int = 1,
                 ais_vessel_always: bool = False, unix_epoch_s: float | None = None,
                 banner: bool = True, links: Iterable[Hashable] = (DEFAULT_LINK,),
                 signing_key: bytes | None = None, signing_allow_unsigned: bool = False) -> None:
        self.plant = plant
        self._boot_at_s = 0.0              # plant time of the last (re)boot: time_boot_ms counts from it
        self.system_id = int(system_id)
        self.component_id = int(component_id)
        self.ais_vessel_always = bool(ais_vessel_always)
        self.unix_epoch_s = time.time() if unix_epoch_s is None else float(unix_epoch_s)
        # MAVLink 2 signing as ArduPilot (sim.mav_signing): the clock is the plant's GPS time
        self.signing = mav_signing.VehicleSigning(lambda: self.unix_epoch_s + self.now_s, signing_key,
                                                  allow_unsigned=signing_allow_unsigned)
        self.mk = MavCodec(self.system_id, self.component_id).mav   # builds message objects only
        self._links: dict[Hashable, _Link] = {}
        for lk in links:
            self._link(lk)
        self._rx: dict[str, MavCodec] = {}
        self._rx_link: dict[str, Hashable] = {}
        self.router = Router(self.system_id, self.component_id)
        self.stats = VehicleStats()
        self._fields_cache: dict[str, float] | None = None
        self._st_id = 0
        self._ais: dict[int, _AisEntry] = {}
        self._ais_cursor = 0
        self.params = ParamServer(plant.autopilot, self.mk, self.system_id, self.reject)
        self.mission = MissionServer(self)
        ais = plant.ais
        self.register_param("SIM_AIS_NOISE", lambda: ais.noise_m, _setter(ais, "noise_m", 0.0, math.inf))
        self.register_param("SIM_AIS_DROP", lambda: ais.drop_prob, _setter(ais, "drop_prob", 0.0, 1.0))
        self.register_param("SIM_STEP_S", lambda: plant.step_s)
        own = plant.own
        self._home_ned = (float(own.north_m), float(own.east_m))
        if banner:
            self.send_statustext(mav.MAV_SEVERITY_INFO, "ArduRover V4.5.7 (usv-colav SITL plant)")
            self.send_statustext(mav.MAV_SEVERITY_INFO, "Frame: BOAT")

    # ---------------------------------------------------------------------------------- state
    @property
    def ap(self) -> Any:
        return self.plant.autopilot

    @property
    def now_s(self) -> float:
        return float(self.plant.t_s)

    @property
    def time_boot_ms(self) -> int:
        return int(round((self.now_s - self._boot_at_s) * 1000.0)) & 0xFFFFFFFF

    def reboot(self) -> None:
        """The autopilot restarts, as ArduPilot does after a power glitch or a watchdog: its boot
        time starts again from 0, it comes up disarmed in its initial mode (``Autopilot.reboot``) and
        says so; mission, parameters, the signing key and the links' stream rates survive (stored;
        ArduPilot saves the SRx rates that REQUEST_DATA_STREAM sets).  The boat keeps drifting."""
        self._boot_at_s = self.now_s
        self.ap.reboot()
        self.mission.upload = None
        self.stats.reboots += 1
        self.send_statustext(mav.MAV_SEVERITY_INFO, "ArduRover V4.5.7 (usv-colav SITL plant)")
        self.send_statustext(mav.MAV_SEVERITY_INFO, "Frame: BOAT")
        self.send(mav_telemetry.build(self, ID_HEARTBEAT))

    def latlon(self, north_m: float, east_m: float) -> tuple[float, float]:
        return self.plant.frame.to_geodetic(north_m, east_m)

    def to_ned(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        return self.plant.frame.to_ned(lat_deg, lon_deg)

    def reject(self, reason: str) -> None:
        self.stats.reject(reason)

    def own_fields(self) -> dict[str, float]:
        """Own-ship values for telemetry (cached for the duration of one update)."""
        if self._fields_cache is None:
            # ``plant.own``'s values, read from its state (no OwnState snapshot of fields not used here)
            p = self.plant
            o = p.state
            north, east = float(o.north_m), float(o.east_m)
            lat, lon = p.frame.to_geodetic(o.north_m, o.east_m)
            sog, cog = float(o.sog_mps), float(o.cog_rad)
            self._fields_cache = {
                "north": north, "east": east, "heading": float(o.heading_rad),
                "sog": sog, "cog": cog, "r": float(o.r_rps), "vn": sog * math.cos(cog),
                "ve": sog * math.sin(cog), "lat": float(lat), "lon": float(lon)}
        return self._fields_cache

    @property
    def home_ned(self) -> tuple[float, float]:
        """HOME (north_m, east_m): the autopilot's home (RTL target), else the start position."""
        h = self.ap.home
        return (float(h[0]), float(h[1])) if h is not None else self._home_ned

    @home_ned.setter
    def home_ned(self, value: tuple[float, float]) -> None:
        self._home_ned = (float(value[0]), float(value[1]))
        self.ap.set_home(*self._home_ned)

    # ---------------------------------------------------------------------------------- links
    def _link(self, link: Hashable) -> _Link:
        lk = self._links.get(link)
        if lk is None:
            lk = self._links[link] = _Link(MavCodec(self.system_id, self.component_id,
                                                    self.signing.signer(link)))
        return lk

    @property
    def links(self) -> list[Hashable]:
        return list(self._links)

    def streams(self, link: Hashable = DEFAULT_LINK) -> LinkStreams:
        """That link's stream schedule (``.intervals_s``: {msgid: interval_s}, 0 = off)."""
        return self._link(link).streams

    @property
    def intervals_s(self) -> dict[int, float]:
        """The default link's stream intervals."""
        return self.streams(DEFAULT_LINK).intervals_s

    def send(self, msg: Any, link: Hashable | None = None) -> None:
        """Queue one message for ``link`` (None: every link), encoded now with that link's sequence."""
        if msg is not None:
            self._queue(link, "encode", (msg,), _msg_type)

    def send_fields(self, f: tuple | None, link: Hashable | None = None) -> None:
        """``send(cls(*args))`` for ``f = (cls, args)`` (``mav_telemetry.fields``): the same frames and
        counters, packed without the message object where the codec can (``MavCodec.encode_fields``)."""
        if f is not None:
            self._queue(link, "encode_fields", f, _class_msgname)

    def _queue(self, link: Hashable | None, encode: str, args: tuple,
               describe: Callable[..., str]) -> None:
        """Queue ``codec.<encode>(*args)`` on ``link`` (None: every link), each link's codec giving
        its own sequence; an encoding error is counted and logged (``describe(*args)`` names the
        message) and the remaining links are skipped."""
        targets = self._links.values() if link is None else (self._link(link),)
        for lk in targets:
            try:
                lk.out.append(getattr(lk.tx, encode)(*args))
                self.stats.messages_out += 1
            except Exception:  # a bad value in our own message must not stop the plant
                self.stats.handler_errors += 1
                log.exception("cannot encode %s", describe(*args))
                return

    def send_statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT to every link; longer than 50 chars: chunks with MAVLink 2 id/chunk_seq."""
        raw = text.encode("ascii", "replace")
        if len(raw) <= 50:
            self.send(self.mk.statustext_encode(severity, raw))
            return
        self._st_id = self._st_id % 65535 + 1
        for i in range(0, len(raw), 50):
            self.send(self.mk.statustext_encode(severity, raw[i:i + 50], self._st_id, i // 50))

    def drain_frames(self, link: Hashable = DEFAULT_LINK) -> list[bytes]:
        """All frames queued for ``link`` since the last call, one ``bytes`` per MAVLink frame."""
        lk = self._link(link)
        out, lk.out = lk.out, []
        return out

    def drain(self, link: Hashable = DEFAULT_LINK) -> bytes:
        """All frames queued for ``link`` since the last call, concatenated."""
        return b"".join(self.drain_frames(link))

    def drain_links(self) -> dict[Hashable, list[bytes]]:
        """Every link's queued frames (links with nothing queued are left out)."""
        return {k: self.drain_frames(k) for k, lk in self._links.items() if lk.out}

    def all_codecs(self) -> list[tuple[MavCodec, Hashable]]:
        """Every codec with its link (SETUP_SIGNING re-keys them all)."""
        return [(lk.tx, k) for k, lk in self._links.items()] + [
            (c, self._rx_link.get(p, DEFAULT_LINK)) for p, c in self._rx.items()]

    @property
    def codec_stats(self) -> dict[str, Any]:
        """Per-peer codec counters (garbage, CRC errors, unknown ids) summed over peers."""
        tot = {"bytes_in": 0, "messages_in": 0, "bad_data": 0, "crc_errors": 0, "unknown_ids": 0,
               "parser_resets": 0}
        for c in self._rx.values():
            for k in tot:
                tot[k] += getattr(c.stats, k)
        tot["peers"] = len(self._rx)
        return tot

    # ------------------------------------------------------------------------------- receiving
    def receive(self, data: bytes, peer: str = "", link: Hashable = DEFAULT_LINK) -> None:
        """Bytes from one peer on ``link`` (one parser per peer key).  Never raises."""
        codec = self._rx.get(peer)
        if codec is None:
            if len(self._rx) >= MAX_PEERS:
                old = next(iter(self._rx))
                self._rx.pop(old)
                self._rx_link.pop(old, None)
            codec = self._rx[peer] = MavCodec(self.system_id, self.component_id, self.signing.signer(link))
            self._rx_link[peer] = link
        for msg in codec.feed(data):
            self.handle_message(msg, link)

    def handle_message(self, msg: Any, link: Hashable = DEFAULT_LINK) -> None:
        """Route and act on one parsed message.  Never raises."""
        self.stats.messages_in += 1
        try:
            if (msg.get_srcSystem(), msg.get_srcComponent()) == (self.system_id, self.component_id):
                self.reject("own_echo")     # our own frame looped back
                return
            self._link(link)
            local, forward_to = self.router.check_and_forward(link, msg)
            if forward_to:
                frame = bytes(msg.get_msgbuf())
                for lk in forward_to:
                    self._link(lk).out.append(frame)
                self.stats.forwarded += len(forward_to)
            if not local:
                self.stats.other_target += 1
                return
            name = msg.get_type()
            handler = _HANDLERS.get(name)
            if handler is None:
                self.stats.unhandled[name] = self.stats.unhandled.get(name, 0) + 1
                return
            for reply in handler(self, msg, link):
                self.send(reply, link)
        except Exception:
            self.stats.handler_errors += 1
            log.exception("handler failed for %r", msg)

    # ---------------------------------------------------------------------------------- update
    def update(self) -> None:
        """Call after every plant step: autopilot events, mission timeouts, each link's streams."""
        now = self.now_s
        self._fields_cache = None
        self._forward_autopilot_events()
        if self.mission.upload is not None:
            self.mission.timeouts(now, self.send)
        built: dict[int, Any] = {}
        for key, lk in self._links.items():
            for mid in lk.streams.due(now):
                if mid == ID_AIS_VESSEL:
                    self._send_next_ais(key)
                    continue
                if mid not in built:
                    built[mid] = mav_telemetry.fields(self, mid)
                self.send_fields(built[mid], key)
        self._fields_cache = None

    def _forward_autopilot_events(self) -> None:
        for ev in self.ap.drain_events():
            kind = type(ev).__name__
            if kind == "ItemReached":
                self.send(self.mk.mission_item_reached_encode(int(ev.seq)))
            elif kind == "MissionCurrent":
                self.send(mav_telemetry.build(self, ID_MISSION_CURRENT))
            elif kind == "StatusText":
                self.send_statustext(int(ev.severity), str(ev.text))
            elif kind == "ModeChanged":
                self.send(mav_telemetry.build(self, ID_HEARTBEAT))

    # ------------------------------------------------------------------------------------- AIS
    def push_ais(self, reports: Iterable[Any]) -> None:
        """AIS reports that became due at the current sim time (from ``plant.ais_due``).

        Like ArduPilot's AP_AIS the latest position report per MMSI (its ``mavlink`` AIS_VESSEL
        fields; static reports carry none) is kept and sent one vessel per AIS_VESSEL interval tick
        on each link that asked for it, only if it changed (or 30 s passed); with
        ``ais_vessel_always`` each report goes to every link at once.
        """
        now = self.now_s
        for rep in reports:
            fields = rep.mavlink
            if not fields:
                continue
            mmsi = int(fields.get("MMSI", 0))
            old = self._ais.get(mmsi)
            entry = self._ais[mmsi] = _AisEntry(fields, now, old.sent_s if old else -math.inf)
            if self.ais_vessel_always:
                self._send_ais(entry, now, None)

    def _send_ais(self, entry: _AisEntry, now: float, link: Hashable | None) -> None:
        f = entry.fields
        tslc = int(min(max(now - entry.updated_s, 0.0), 255.0))
        self.send(self.mk.ais_vessel_encode(
            int(f.get("MMSI", 0)), int(f.get("lat", 0)), int(f.get("lon", 0)), int(f.get("COG", 36000)),
            int(f.get("heading", 36000)), int(f.get("velocity", 0)), int(f.get("turn_rate", 0)),
            int(f.get("navigational_status", 0)), int(f.get("type", 0)), int(f.get("dimension_bow", 0)),
            int(f.get("dimension_stern", 0)), int(f.get("dimension_port", 0)),
            int(f.get("dimension_starboard", 0)), _b(f.get("callsign", b""), 7), _b(f.get("name", b""), 20),
            tslc, int(f.get("flags", 0))), link)
        entry.sent_s = now

    def _send_next_ais(self, link: Hashable) -> None:
        if not self._ais:
            return
        now = self.now_s
        keys = list(self._ais)
        n = len(keys)
        for _ in range(n):
            self._ais_cursor = (self._ais_cursor + 1) % n
            e = self._ais[keys[self._ais_cursor]]
            if e.sent_s < e.updated_s or now - e.sent_s > AIS_RESEND_S:
                self._send_ais(e, now, link)
                return

    # ---------------------------------------------------------------------------------- params
    def register_param(self, name: str, getter: Callable[[], float],
                       setter: Callable[[float], Any] | None = None) -> None:
        """Expose a plant-side parameter (like ArduPilot SITL's ``SIM_*``) over the PARAM protocol;
        without a setter it is read-only (PARAM_SET is answered with the unchanged value)."""
        self.params.register(name, getter, setter)

    def _param_set(self, msg: Any, link: Hashable) -> list[Any]:
        for m in self.params.param_set(msg):     # ArduPilot announces a new value on every link
            self.send(m)
        return []

    # ---------------------------------------------------------------------------- other msgs
    def _request_data_stream(self, msg: Any, link: Hashable) -> list[Any]:
        """ArduPilot ``handle_request_data_stream`` on the asking link: start_stop 0 stops, 1 sets
        the group rate."""
        if msg.start_stop not in (0, 1):
            self.reject("bad_start_stop")
            return []
        groups = data_stream_groups(msg.req_stream_id)
        if groups is None:
            self.reject("bad_stream_id")
            return []
        self.streams(link).set_group_rate(groups, float(msg.req_message_rate) if msg.start_stop == 1 else 0.0)
        return []

    def _timesync(self, msg: Any, link: Hashable) -> list[Any]:
        if msg.tc1 == 0:
            return [self.mk.timesync_encode(int(round(self.now_s * 1e9)), msg.ts1)]
        return []


def _msg_type(msg: Any) -> str:
    return msg.get_type()


def _class_msgname(cls: type, args: tuple) -> str:
    return cls.msgname


def _setter(obj: Any, attr: str, lo: float, hi: float) -> Callable[[float], bool]:
    def set_(value: float) -> bool:
        if not lo <= value <= hi:
            return False
        setattr(obj, attr, float(value))
        return True
    return set_


def _b(v: Any, n: int) -> bytes:
    if isinstance(v, bytes):
        return v[:n]
    return str(v or "").encode("ascii", "replace")[:n]


def _nothing(v: MavlinkVehicle, msg: Any, link: Hashable) -> list[Any]:
    return []


V = MavlinkVehicle
_HANDLERS: dict[str, Callable[[MavlinkVehicle, Any, Hashable], list[Any]]] = {
    "HEARTBEAT": _nothing,                    # a GCS / companion announcing itself (routed above)
    "COMMAND_LONG": mav_commands.handle,
    "COMMAND_INT": mav_commands.handle,
    "SET_MODE": mav_commands.on_set_mode,
    "PARAM_REQUEST_LIST": lambda v, m, lk: v.params.request_list(m),
    "PARAM_REQUEST_READ": lambda v, m, lk: v.params.request_read(m),
    "PARAM_SET": V._param_set,
    "REQUEST_DATA_STREAM": V._request_data_stream,
    "SET_POSITION_TARGET_GLOBAL_INT": mav_guided.on_global_int,
    "SET_POSITION_TARGET_LOCAL_NED": mav_guided.on_local_ned,
    "SET_ATTITUDE_TARGET": mav_guided.on_attitude,
    "MISSION_COUNT": lambda v, m, lk: v.mission.on_count(m, lk),
    "MISSION_ITEM_INT": lambda v, m, lk: v.mission.on_item(m, lk),
    "MISSION_ITEM": lambda v, m, lk: v.mission.on_item(m, lk),
    "MISSION_REQUEST_LIST": lambda v, m, lk: v.mission.on_request_list(m, lk),
    "MISSION_REQUEST_INT": lambda v, m, lk: v.mission.on_request(m, lk),
    "MISSION_REQUEST": lambda v, m, lk: v.mission.on_request(m, lk),
    "MISSION_CLEAR_ALL": lambda v, m, lk: v.mission.on_clear_all(m, lk),
    "MISSION_SET_CURRENT": lambda v, m, lk: v.mission.on_set_current(m, lk),
    "MISSION_ACK": lambda v, m, lk: v.mission.on_ack(m, lk),
    "TIMESYNC": V._timesync,
    "AUTOPILOT_VERSION_REQUEST": lambda v, m, lk: [mav_telemetry.autopilot_version(v)],
    "SYSTEM_TIME": _nothing,
    "COMMAND_ACK": _nothing,
    "SETUP_SIGNING": mav_signing.on_setup_signing,
}

__all__ = ["MavlinkVehicle", "VehicleStats", "MODE_NUMBERS", "STREAM_GROUPS", "DEFAULT_LINK",
           "quaternion_yaw_rad", "POS_IGNORE", "VEL_IGNORE", "ACC_IGNORE", "YAW_IGNORE", "YAW_RATE_IGNORE"]
