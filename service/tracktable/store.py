"""The table's store (:mod:`service.tracks`): configuration, entries, the frame and the own ship,
admission by range, capacity and eviction (far and stale first, never a threat), the per-source
rate limits and the own-ship check of a report.  Pure; the clock is injected."""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterable, Mapping, Sequence

from protocols.geo import LocalFrame
from service.tracktable.manoeuvre import DEFAULT_TURN_DEG
from service.tracktable.model import (
    DEFAULT_MIN_REPORT_INTERVAL_S, DEFAULT_NEW_TRACKS_PER_S, DEFAULT_STALE_AFTER_S, KNOTS_50_MPS,
    REJECT_KEYS, SOURCES, STAT_KEYS, _STATIC_FIELDS, _Bucket, _check_sources, _Entry, _Kin,
)


class TableStore:
    """Entries, frame, own ship, admission and eviction of :class:`service.tracks.TrackTable`
    (its parameters are documented there)."""

    MIN_SPEED_FOR_COG_MPS = 0.5
    """Below this the course over ground says nothing about the hull's orientation."""

    STATIC_CACHE = 8192
    """Static data kept by MMSI (LRU) beyond the entries' lifetime."""

    def __init__(self, frame: LocalFrame | None = None, *,
                 stale_after_s: float | Mapping[str, float] | None = None,
                 own_mmsi: Iterable[int] = (), learn_own_mmsi: bool = True,
                 ellipse_min_ratio: float = 3.0, max_tracks: int = 1024,
                 static_keep_s: float = 3600.0, max_range_m: float | None = 50_000.0,
                 antenna_offset: bool = True, future_tolerance_s: float = 2.0,
                 source_priority: Sequence[str] = SOURCES, fusion_gate_m: float = 150.0,
                 fusion_gate_mps: float = 3.0, own_ship_gate_m: float = 100.0,
                 own_ship_gate_mps: float = 2.0, admit_range_m: float | None = None,
                 new_tracks_per_s: Mapping[str, float] | None = None,
                 min_report_interval_s: Mapping[str, float] | None = None, rate_burst_s: float = 5.0,
                 max_target_speed_mps: float = KNOTS_50_MPS, anchor_swing_m: float = 50.0,
                 uncertainty_growth_mps: float = 1.0, uncertainty_grace_s: float = 12.0,
                 uncertainty_max_m: float = 500.0, lost_hold_max_s: float = 600.0,
                 stale_by_class: bool = True, manoeuvre_turn_deg: float = DEFAULT_TURN_DEG) -> None:
        self._frame = frame
        stale = dict(DEFAULT_STALE_AFTER_S)
        if isinstance(stale_after_s, Mapping):
            _check_sources(stale_after_s, "stale_after_s")
            stale.update({k: float(v) for k, v in stale_after_s.items()})
        elif stale_after_s is not None:
            stale = dict.fromkeys(SOURCES, float(stale_after_s))
        if any(not (v > 0.0) for v in stale.values()):
            raise ValueError("stale_after_s must be > 0")
        if not ellipse_min_ratio > 1.0:
            raise ValueError("ellipse_min_ratio must be > 1")
        if max_tracks < 1:
            raise ValueError("max_tracks must be >= 1")
        if sorted(source_priority) != sorted(SOURCES):
            raise ValueError(f"source_priority must order exactly {list(SOURCES)}")
        self.stale_after_s: dict[str, float] = stale
        self.own_mmsi: set[int] = {int(m) for m in own_mmsi}
        self.learn_own_mmsi = learn_own_mmsi
        self.ellipse_min_ratio = float(ellipse_min_ratio)
        self.max_tracks = int(max_tracks)
        self.static_keep_s = float(static_keep_s)
        self.max_range_m = max_range_m
        self.antenna_offset = antenna_offset
        self.future_tolerance_s = float(future_tolerance_s)
        self.priority: dict[str, int] = {s: i for i, s in enumerate(source_priority)}
        self.fusion_gate_m = float(fusion_gate_m)
        self.fusion_gate_mps = float(fusion_gate_mps)
        self.own_ship_gate_m = float(own_ship_gate_m)
        self.own_ship_gate_mps = float(own_ship_gate_mps)
        self.admit_range_m = admit_range_m
        rates = dict(DEFAULT_NEW_TRACKS_PER_S)
        if new_tracks_per_s:
            _check_sources(new_tracks_per_s, "new_tracks_per_s")
            rates.update({k: float(v) for k, v in new_tracks_per_s.items()})
        self._buckets = {s: _Bucket(r, max(1.0, r * rate_burst_s)) for s, r in rates.items()}
        self.min_report_interval_s = dict(DEFAULT_MIN_REPORT_INTERVAL_S)
        if min_report_interval_s:
            _check_sources(min_report_interval_s, "min_report_interval_s")
            self.min_report_interval_s.update({k: float(v) for k, v in min_report_interval_s.items()})
        self.max_target_speed_mps = float(max_target_speed_mps)
        self.anchor_swing_m = float(anchor_swing_m)
        self.uncertainty_growth_mps = float(uncertainty_growth_mps)
        self.uncertainty_grace_s = float(uncertainty_grace_s)
        self.uncertainty_max_m = float(uncertainty_max_m)
        self.lost_hold_max_s = float(lost_hold_max_s)
        self.stale_by_class = bool(stale_by_class)
        if not (0.0 <= manoeuvre_turn_deg <= 180.0):
            raise ValueError("manoeuvre_turn_deg must be in [0, 180]")
        self.manoeuvre_turn_rad = math.radians(manoeuvre_turn_deg)
        self.stats: dict[str, int] = dict.fromkeys(STAT_KEYS, 0)
        self._entries: dict[str, _Entry] = {}
        self._statics: OrderedDict[int, dict] = OrderedDict()
        self._own: tuple[float, float, float, float, float] | None = None   # t, n, e, vn, ve
        self._threats: set[str] = set()
        self._notices: list[tuple[str, str]] = []
        self._last_prune_s: float | None = None

    # -- frame, own ship and housekeeping ---------------------------------------------------

    @property
    def frame(self) -> LocalFrame | None:
        return self._frame

    def set_frame(self, frame: LocalFrame | None) -> None:
        """Set (or change) the local NED frame.  AIS tracks are stored geodetic, so they
        follow; NED-given external tracks are re-expressed through the old frame if any."""
        old = self._frame
        if old is not None and frame is not None and old != frame:
            for e in self._entries.values():
                for k in e.kin.values():
                    if k.north_m is not None and k.east_m is not None and k.lat_deg is None:
                        k.lat_deg, k.lon_deg = old.to_geodetic(k.north_m, k.east_m)
                        k.north_m = k.east_m = None
                e.anchor = None
            self._own = None
        self._frame = frame

    def set_own_ship(self, t_s: float, north_m: float, east_m: float, v_north_mps: float,
                     v_east_mps: float) -> None:
        """The autopilot's own-ship fix (NED of this table's frame) at autopilot time ``t_s``:
        the reference of own-ship agreement and of range admission and eviction."""
        vals = (float(t_s), float(north_m), float(east_m), float(v_north_mps), float(v_east_mps))
        if all(math.isfinite(v) for v in vals):
            self._own = vals

    def clear_own_ship(self) -> None:
        self._own = None

    def _own_at(self, t_s: float) -> tuple[float, float, float, float] | None:
        o = self._own
        if o is None:
            return None
        dt = min(max(t_s - o[0], -10.0), 10.0)   # no long extrapolation of the own ship
        return o[1] + o[3] * dt, o[2] + o[4] * dt, o[3], o[4]

    def reset(self) -> None:
        """Forget every track (e.g. the autopilot clock went backwards: reboot)."""
        self._entries.clear()
        self._threats.clear()

    def add_own_mmsi(self, mmsi: int) -> None:
        """Add an own MMSI.  An existing track of it is dropped only if it does not move
        independently of the own ship (no live report disagreeing with the own ship)."""
        self.own_mmsi.add(int(mmsi))
        e = self._entries.get(f"mmsi:{int(mmsi)}")
        if e is not None and not any(self._kin_elsewhere(k) for k in e.kin.values()):
            self._drop(e.target_id)

    def __len__(self) -> int:
        return len(self._entries)

    def _count(self, key: str) -> None:
        self.stats[key] = self.stats.get(key, 0) + 1

    def rejections(self) -> dict[str, int]:
        """Reports refused, by reason (non-zero counters of :data:`REJECT_KEYS`)."""
        return {k: self.stats[k] for k in REJECT_KEYS if self.stats.get(k)}

    def _drop(self, key: str) -> None:
        e = self._entries.pop(key, None)
        if e is not None and e.mmsi is not None:
            self._save_static(e)
        self._threats.discard(key)

    def _save_static(self, e: _Entry) -> None:
        d = {a: getattr(e, a) for a in _STATIC_FIELDS if getattr(e, a) is not None}
        if d:
            self._statics[e.mmsi] = d
            self._statics.move_to_end(e.mmsi)
            while len(self._statics) > self.STATIC_CACHE:
                self._statics.popitem(last=False)

    def _ned(self, lat: float | None, lon: float | None, n: float | None, e: float | None):
        if lat is not None and lon is not None:
            return self._frame.to_ned(lat, lon) if self._frame is not None else None
        return (n, e) if n is not None and e is not None else None

    def _range_from_own(self, ne: tuple[float, float] | None, t_s: float) -> float | None:
        if ne is None:
            return None
        own = self._own_at(t_s)
        if own is None:
            return math.hypot(ne[0], ne[1])     # the frame origin (first fix / home)
        return math.hypot(ne[0] - own[0], ne[1] - own[1])

    def admits(self, mmsi: int, lat_deg: float, lon_deg: float, now_s: float) -> bool:
        """Position gate of :class:`protocols.nmea.AisIngest` (``position_gate=table.admits``):
        ``False`` only for an AIS report of a vessel not in the table that range admission would
        refuse (counted ``out_of_range`` here, as :meth:`update_position` would), so the ingest
        need not decode it.  Own MMSIs and vessels in the table always go through."""
        if self.admit_range_m is None or self._frame is None or mmsi in self.own_mmsi \
                or f"mmsi:{mmsi}" in self._entries:
            return True
        rng = self._range_from_own(self._frame.to_ned(lat_deg, lon_deg), now_s)
        if rng is None or rng <= self.admit_range_m:
            return True
        self._count("out_of_range")
        return False

    def _entry(self, target_id: str, mmsi: int | None, now_s: float, source: str,
               range_m: float | None) -> _Entry | None:
        e = self._entries.get(target_id)
        if e is None:
            if not self._buckets[source].take(now_s):
                self._count("new_rate_limited")
                return None
            if len(self._entries) >= self.max_tracks and not self._make_room(now_s, range_m):
                self._count("table_full")
                return None
            e = _Entry(target_id=target_id, mmsi=mmsi)
            if mmsi is not None and mmsi in self._statics:
                for a, v in self._statics[mmsi].items():
                    setattr(e, a, v)
            self._entries[target_id] = e
        e.touched_s = max(e.touched_s, now_s)
        if range_m is not None:
            e.range_m = range_m
        return e

    def _range_now(self, e: _Entry, now_s: float) -> float:
        """Range of ``e`` from the own ship now: its live reports dead-reckoned (the nearest), so a
        vessel that reports every 3 min is not judged by where the own ship was then."""
        own = self._own_at(now_s)
        best = math.inf
        for k in e.kin.values():
            ne = self._ned(k.lat_deg, k.lon_deg, k.north_m, k.east_m)
            if ne is None or not self._live(k, now_s):
                continue
            dt = max(0.0, now_s - k.report_s)
            n = ne[0] + k.speed_mps * math.cos(k.course_rad) * dt - (own[0] if own else 0.0)
            ea = ne[1] + k.speed_mps * math.sin(k.course_rad) * dt - (own[1] if own else 0.0)
            best = min(best, math.hypot(n, ea))
        return best if best < math.inf else e.range_m

    def _make_room(self, now_s: float, range_m: float | None) -> bool:
        """Evict one entry for a newcomer at ``range_m``: one without live kinematics first
        (least recently touched), else the farthest non-threat entry (range now) farther than the
        newcomer."""
        dead = None
        far, far_m = None, -math.inf
        for e in self._entries.values():
            if e.target_id in self._threats:
                continue
            if not any(self._live(k, now_s) for k in e.kin.values()):
                if dead is None or e.touched_s < dead.touched_s:
                    dead = e
            else:
                r = self._range_now(e, now_s)
                if r > far_m:
                    far, far_m = e, r
        victim = dead
        if victim is None and far is not None and range_m is not None and far_m > range_m:
            victim = far
        if victim is None:
            return False
        self._drop(victim.target_id)
        self._count("evicted")
        self._count("evicted_dead" if victim is dead else "evicted_far")
        return True

    # -- own ship ---------------------------------------------------------------------------

    def _agrees_with_own(self, ne: tuple[float, float] | None, t_s: float,
                         vel: tuple[float, float] | None) -> bool | None:
        """True/False: the report is/is not where the own ship is (and moving as it does);
        None: cannot tell (no own-ship state or no frame)."""
        own = self._own_at(t_s)
        if own is None or ne is None:
            return None
        if math.hypot(ne[0] - own[0], ne[1] - own[1]) > self.own_ship_gate_m:
            return False
        if vel is not None and math.hypot(vel[0] - own[2], vel[1] - own[3]) > self.own_ship_gate_mps:
            return False
        return True

    def _kin_elsewhere(self, k: _Kin) -> bool:
        ne = self._ned(k.lat_deg, k.lon_deg, k.north_m, k.east_m)
        vel = (k.speed_mps * math.cos(k.course_rad), k.speed_mps * math.sin(k.course_rad)) \
            if k.course_known else None
        return self._agrees_with_own(ne, k.report_s, vel) is False

    def _own_check(self, mmsi: int, own_flag: bool, ne, t_s: float, vel) -> str:
        """'own' (ignore: own-ship data), 'reject' (claims to be us but is not), 'target'."""
        if own_flag:    # !xxVDO: our own transponder - if it is where we are
            agree = self._agrees_with_own(ne, t_s, vel)
            if agree is None:
                self._count("own_ship_unverified")
                return "reject"
            if not agree:
                self._count("own_ship_mismatch")
                return "reject"
            if self.learn_own_mmsi and mmsi not in self.own_mmsi:
                self.add_own_mmsi(mmsi)
                self._count("own_ship_learned")
            self._count("own_ship_ignored")
            return "own"
        if mmsi in self.own_mmsi:
            if self._agrees_with_own(ne, t_s, vel) is False:
                self._count("own_mmsi_elsewhere")   # a vessel with our MMSI, elsewhere: a target
                return "target"
            self._count("own_ship_ignored")
            return "own"
        return "target"
    def _store(self, key: str, mmsi: int | None, source: str, report_s: float, ne,
               ais_class: str | None, nav_status, make_kin) -> bool:
        prev = self._entries.get(key)
        cur = prev.kin.get(source) if prev is not None else None
        if cur is not None:
            if report_s < cur.report_s:
                self._count("stale_report")  # older than what we hold from this source
                return False
            if report_s - cur.report_s < self.min_report_interval_s[source]:
                self._count("rate_limited")
                return False
        rng = self._range_from_own(ne, report_s)
        if self.admit_range_m is not None and rng is not None and rng > self.admit_range_m:
            self._count("out_of_range")
            if cur is not None:      # it left the range: this source says nothing near any more
                del prev.kin[source]
            return False
        e = self._entry(key, mmsi, report_s, source, rng)
        if e is None:
            return False
        if ais_class is not None:
            e.ais_class = ais_class
        e.kin[source] = make_kin()
        if e.lost_since_s is not None:
            e.lost_since_s = None
            self._notices.append(("found", key))
        self._count("positions" if source != "zenoh" else "external")
        return True
    def _live(self, k: _Kin, now_s: float) -> bool:
        age = now_s - k.report_s
        return -self.future_tolerance_s <= age <= (k.stale_s or self.stale_after_s[k.source])

    def _holdable(self, k: _Kin, now_s: float) -> bool:
        """A stale report of a threat that :meth:`prune` will hold as lost."""
        age = now_s - k.report_s
        return -self.future_tolerance_s <= age <= self.lost_hold_max_s
