"""The mission microservice of the plant (sans-I/O), MISSION type only, as ArduPilot's
``MissionItemProtocol``: uploads (MISSION_COUNT -> MISSION_REQUEST_INT ... -> MISSION_ACK) with a
1 s re-request and an 8 s timeout on simulated time, one upload at a time, downloads, clear-all and
set-current.  Seq 0 is HOME.  Legacy MISSION_ITEM / MISSION_REQUEST (float lat/lon) are answered in
kind; items are stored with degE7 lat/lon exactly as uploaded.

Each handler returns the messages to send back to the peer that asked.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from protocols.geo import deg_to_e7, e7_to_deg
from protocols.mavlink import mav
from sim import mav_telemetry
from sim.autopilot import MissionItem
from sim.mav_common import GLOBAL_FRAMES, finite

MISSION_REQUEST_RETRY_S = 1.0
MISSION_UPLOAD_TIMEOUT_S = 8.0
MAX_ITEMS = 5000
_KNOWN_MAV_CMDS = frozenset(mav.enums["MAV_CMD"].keys())


@dataclass
class Upload:
    count: int
    src: tuple[int, int]
    link: Any
    items: list = field(default_factory=list)
    last_rx_s: float = 0.0
    last_req_s: float = 0.0
    legacy: bool = False

    @property
    def next_seq(self) -> int:
        return len(self.items)


def _src(msg: Any) -> tuple[int, int]:
    return msg.get_srcSystem(), msg.get_srcComponent()


class MissionServer:
    """``v`` gives ``ap``, ``mk``, ``now_s``, ``to_ned``, ``latlon``, ``home_ned`` and ``reject``."""

    def __init__(self, v: Any) -> None:
        self.v = v
        self.upload: Upload | None = None

    def _ack(self, src: tuple[int, int], result: int, mission_type: int = 0) -> Any:
        return self.v.mk.mission_ack_encode(src[0], src[1], result, mission_type)

    def _request(self, up: Upload, now: float) -> Any:
        enc = self.v.mk.mission_request_encode if up.legacy else self.v.mk.mission_request_int_encode
        up.last_req_s = now
        return enc(up.src[0], up.src[1], up.next_seq, mav.MAV_MISSION_TYPE_MISSION)

    def _other_type(self, msg: Any, allowed=(mav.MAV_MISSION_TYPE_MISSION,)) -> list[Any] | None:
        mt = msg.mission_type
        return None if mt in allowed else [self._ack(_src(msg), mav.MAV_MISSION_UNSUPPORTED, mt)]

    def on_count(self, msg: Any, link: Any) -> list[Any]:
        bad = self._other_type(msg)
        if bad is not None:
            return bad
        now = self.v.now_s
        src = _src(msg)
        if msg.count == 0:
            self.v.ap.clear_mission()
            self.upload = None
            return [self._ack(src, mav.MAV_MISSION_ACCEPTED)]
        if msg.count > MAX_ITEMS:
            return [self._ack(src, mav.MAV_MISSION_NO_SPACE)]
        if self.upload is not None and self.upload.src != src:
            return [self._ack(src, mav.MAV_MISSION_DENIED)]   # one upload at a time
        self.upload = Upload(count=int(msg.count), src=src, link=link, last_rx_s=now)
        return [self._request(self.upload, now)]

    def on_item(self, msg: Any, link: Any) -> list[Any]:
        up = self.upload
        if up is None:
            self.v.reject("mission_item_unexpected")
            return []
        bad = self._other_type(msg)
        if bad is not None:
            return bad
        legacy = msg.get_type() == "MISSION_ITEM"
        if _src(msg) != up.src:
            self.v.reject("mission_item_other_source")
            return []
        if msg.seq != up.next_seq:
            if msg.seq < up.next_seq:
                return []   # a duplicate of an item we already have (our request crossed it)
            return [self._ack(up.src, mav.MAV_MISSION_INVALID_SEQUENCE)]
        item, err = self._item_from_msg(msg, legacy)
        if err is not None:
            self.upload = None
            return [self._ack(up.src, err)]
        up.items.append(item)
        up.legacy = legacy
        now = self.v.now_s
        up.last_rx_s = now
        if up.next_seq >= up.count:
            self.upload = None
            self.v.ap.set_mission(up.items)
            return [self._ack(up.src, mav.MAV_MISSION_ACCEPTED)]
        return [self._request(up, now)]

    def _item_from_msg(self, msg: Any, legacy: bool) -> tuple[MissionItem | None, int | None]:
        cmd = int(msg.command)
        if cmd not in _KNOWN_MAV_CMDS:
            return None, mav.MAV_MISSION_UNSUPPORTED
        frame = int(msg.frame)
        needs_position = cmd == mav.MAV_CMD_NAV_WAYPOINT or frame in GLOBAL_FRAMES
        if legacy:   # MISSION_ITEM: lat/lon as float degrees; stored as degE7 like MISSION_ITEM_INT
            if needs_position and not finite(msg.x):
                return None, mav.MAV_MISSION_INVALID_PARAM5_X
            if needs_position and not finite(msg.y):
                return None, mav.MAV_MISSION_INVALID_PARAM6_Y
            x_e7 = deg_to_e7(msg.x) if finite(msg.x) and abs(msg.x) < 1e3 else 0
            y_e7 = deg_to_e7(msg.y) if finite(msg.y) and abs(msg.y) < 1e3 else 0
        else:
            x_e7, y_e7 = int(msg.x), int(msg.y)
        north = east = 0.0
        if needs_position:
            if frame not in GLOBAL_FRAMES:
                return None, mav.MAV_MISSION_UNSUPPORTED_FRAME
            if abs(x_e7) > 900000000:
                return None, mav.MAV_MISSION_INVALID_PARAM5_X
            if abs(y_e7) > 1800000000:
                return None, mav.MAV_MISSION_INVALID_PARAM6_Y
            north, east = self.v.to_ned(e7_to_deg(x_e7), e7_to_deg(y_e7))
        z = float(msg.z) if finite(msg.z) else 0.0
        item = MissionItem(seq=int(msg.seq), command=cmd, north_m=north, east_m=east, frame=frame,
                           param1=float(msg.param1), param2=float(msg.param2), param3=float(msg.param3),
                           param4=float(msg.param4), x=x_e7, y=y_e7, z=z, autocontinue=int(msg.autocontinue))
        return item, None

    def timeouts(self, now: float, send: Callable[[Any, Any], None]) -> None:
        """Re-request the next item after 1 s of silence; cancel after 8 s (on the upload's link)."""
        up = self.upload
        if up is None:
            return
        if now - up.last_rx_s > MISSION_UPLOAD_TIMEOUT_S:
            self.upload = None
            self.v.reject("mission_upload_timeout")
            send(self._ack(up.src, mav.MAV_MISSION_OPERATION_CANCELLED), up.link)
        elif now - up.last_req_s > MISSION_REQUEST_RETRY_S:
            send(self._request(up, now), up.link)

    def on_request_list(self, msg: Any, link: Any) -> list[Any]:
        bad = self._other_type(msg)
        if bad is not None:
            return bad
        n = max(len(self.v.ap.mission), 1)   # ArduPilot always has HOME at seq 0
        s, c = _src(msg)
        return [self.v.mk.mission_count_encode(s, c, n, mav.MAV_MISSION_TYPE_MISSION)]

    def on_request(self, msg: Any, link: Any) -> list[Any]:
        bad = self._other_type(msg)
        if bad is not None:
            return bad
        legacy = msg.get_type() == "MISSION_REQUEST"
        items = self.v.ap.mission
        seq = int(msg.seq)
        if seq < 0 or seq >= max(len(items), 1):
            return [self._ack(_src(msg), mav.MAV_MISSION_INVALID_SEQUENCE)]
        s, c = _src(msg)
        current = 1 if seq == self.v.ap.current_seq else 0
        if items:
            it = items[seq]
            frame, cmd = int(it.frame), int(it.command)
            p1, p2, p3, p4 = it.param1, it.param2, it.param3, it.param4
            x, y, z, ac = int(it.x), int(it.y), float(it.z), int(it.autocontinue)
        else:   # no mission: HOME only
            lat, lon = self.v.latlon(*self.v.home_ned)
            frame, cmd = mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_WAYPOINT
            p1 = p2 = p3 = p4 = 0.0
            x, y, z, ac = deg_to_e7(lat), deg_to_e7(lon), 0.0, 1
        mt = mav.MAV_MISSION_TYPE_MISSION
        if legacy:
            return [self.v.mk.mission_item_encode(s, c, seq, frame, cmd, current, ac, p1, p2, p3, p4,
                                                  e7_to_deg(x), e7_to_deg(y), z, mt)]
        return [self.v.mk.mission_item_int_encode(s, c, seq, frame, cmd, current, ac, p1, p2, p3, p4,
                                                  x, y, z, mt)]

    def on_clear_all(self, msg: Any, link: Any) -> list[Any]:
        bad = self._other_type(msg, (mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_ALL))
        if bad is not None:
            return bad
        self.v.ap.clear_mission()
        self.upload = None
        return [self._ack(_src(msg), mav.MAV_MISSION_ACCEPTED, msg.mission_type)]

    def on_set_current(self, msg: Any, link: Any) -> list[Any]:
        if self.v.ap.set_current(int(msg.seq)):
            return [mav_telemetry.mission_current(self.v)]
        self.v.reject("bad_mission_seq")
        self.v.send_statustext(mav.MAV_SEVERITY_WARNING, f"Mission: set current {msg.seq} failed")
        return []

    def on_ack(self, msg: Any, link: Any) -> list[Any]:
        return []   # end of a download
