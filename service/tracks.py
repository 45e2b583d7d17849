"""The service's track table (pure; the clock is injected: the autopilot's time in seconds).

Sources feeding it:

* ``ais_vessel`` — MAVLink AIS_VESSEL (id 301) from the autopilot:
  :meth:`TrackTable.update_ais_vessel_msg` (duck-typed over the pymavlink message) or
  :meth:`TrackTable.update_ais_vessel` (plain values);
* ``nmea`` — :class:`protocols.nmea.AisPosition` / :class:`protocols.nmea.AisStatic` events
  from the NMEA 0183 UDP feed: :meth:`TrackTable.feed`;
* ``zenoh`` — external fused tracks (:class:`protocols.schemas.ExternalTrack`):
  :meth:`TrackTable.update_external`.

Policy (see docs/tracks.md):

* **one entry per vessel**: AIS reports are keyed ``mmsi:<MMSI>`` whatever the source; an
  external track carrying an ``mmsi`` joins that entry, otherwise it is ``ext:<id>``;
* **provenance and priority**: each entry keeps the latest kinematic report **per source**; the
  track used is the live report of the **highest-priority** source (``source_priority``, default
  ais_vessel > nmea > zenoh): a fresher report from a lower-priority source does not replace it.
  When a lower-priority live report disagrees with it by more than ``fusion_gate_m`` (position,
  both dead-reckoned to now) or ``fusion_gate_mps`` (velocity), it is kept as a **separate
  threat** ``<id>:<source>`` (conservative; counted ``disagreements``);
* static data (name, callsign, type, dimensions) merge by MMSI from AIS types 5/19/24 and
  AIS_VESSEL; a field that is not available never overwrites a known one.  length = bow + stern,
  beam = port + starboard (ITU-R M.1371 dimension fields); external length/beam are used only
  when AIS gives none.  Static data also live in a bounded cache, so an evicted vessel that comes
  back keeps its dimensions;
* positions go to local NED with ``protocols.geo.LocalFrame`` when the targets are asked for
  (the frame may be set after the first reports arrive); an AIS position is the GNSS antenna,
  so with known dimensions it is shifted to the hull centre along the heading (or course);
* ``targets(now_s)`` dead-reckons at constant velocity from the report time to ``now_s``:
  ``p(t) = p0 + v * (now_s - t0)`` with ``v = speed * (cos course, sin course)`` in NED; the
  target's safety region grows by ``uncertainty_growth_mps`` per second of age beyond
  ``uncertainty_grace_s`` (``TrackView.uncertainty_m``, passed to decide() as a larger hull);
* a report older than ``stale_after_s[source]`` is ignored (and pruned) - **except** a track
  that is a threat (:meth:`note_assessments`): it is held as **lost** (dead-reckoned, its
  uncertainty still growing) until decide() sees it past its CPA and clear, or
  ``lost_hold_max_s`` passes; :meth:`pop_notices` says when a threat is lost / released;
* **own ship**: the table is told the autopilot's own-ship state (:meth:`set_own_ship`).  A
  ``!xxVDO`` report is own-ship data only when it agrees with it (``own_ship_gate_m`` /
  ``_mps``): then its MMSI is learnt (``learn_own_mmsi``); otherwise it is rejected.  A report
  of an own MMSI that does not agree with the own ship is a vessel moving independently of us
  and stays a target (counted ``own_mmsi_elsewhere``); learning an MMSI never deletes such a track;
* **admission and capacity**: a report farther than ``admit_range_m`` from the own ship updates
  nothing (``out_of_range``; it removes that source's report of the vessel); the table holds
  ``max_tracks`` entries; when full, an entry without live kinematics goes first, then the
  farthest one - but only if it is farther than the newcomer and not a threat; otherwise the
  newcomer is refused (``table_full``).  Per source: at most ``new_tracks_per_s`` new
  identities per second (token bucket, burst ``rate_burst_s``) and one report per identity per
  ``min_report_interval_s`` (``rate_limited``);
* **plausibility**: a report above ``max_target_speed_mps`` is rejected (``implausible_speed``);
  an external stamp more than ``future_tolerance_s`` ahead of the wall clock is rejected
  (``future_stamp``);
* **navigational status** (types 1-3): at anchor (1) a stationary obstacle with its swing
  circle (``anchor_swing_m`` added to its region), moored (5) / aground (6) stationary; a vessel
  that leaves its swing circle is taken as moving (``status_contradicted``);
* not-available AIS values: no position -> the report is dropped (counted); no SOG, or no COG
  and no heading -> not extrapolated from an older value: the vessel is held where it was
  reported with its uncertainty growing from the report time (uncertain motion);
* shape (paper §3.1-3.2: circles, or ellipses for obstacles "with a large aspect ratio"; the
  paper gives no threshold, ours is ``ellipse_min_ratio``, default 3): ellipse (``length_m`` /
  ``beam_m`` passed to the decision core, which orients it along the target's course as the
  paper's elliptic frame does) when both are known and ``length / beam >= ellipse_min_ratio``;
  otherwise a circle (``length_m = beam_m = 0``, the decision core then uses its safety radius).
"""

from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from protocols.geo import LocalFrame, e7_to_deg
from protocols.nmea import KNOT_MPS, AisPosition, AisStatic
from protocols.schemas import TrackMsg, TrackTableMsg
from service.decision.types import Target

TWO_PI = 2.0 * math.pi

SOURCES = ("ais_vessel", "nmea", "zenoh")

DEFAULT_STALE_AFTER_S: Mapping[str, float] = {"ais_vessel": 60.0, "nmea": 60.0, "zenoh": 10.0}
"""Class A reports every 2-10 s underway (3 min at anchor), class B every 30 s (ITU-R M.1371):
60 s tolerates several lost AIS reports; fused tracks are expected at >= 1 Hz."""

DEFAULT_NEW_TRACKS_PER_S: Mapping[str, float] = {"ais_vessel": 50.0, "nmea": 200.0, "zenoh": 50.0}
"""New identities admitted per second and source (a national feed brings ~70 new MMSIs/s at start,
most of them out of range; a flood of invented identities is cut here)."""

DEFAULT_MIN_REPORT_INTERVAL_S: Mapping[str, float] = {"ais_vessel": 0.5, "nmea": 0.5, "zenoh": 0.1}
"""AIS reports at most every 2 s (ITU-R M.1371 Table 1); two receivers may relay one twice."""

KNOTS_50_MPS = 50.0 * 1852.0 / 3600.0

# AIS navigational status (ITU-R M.1371 Table 45)
NAV_AT_ANCHOR, NAV_MOORED, NAV_AGROUND = 1, 5, 6
_STATIONARY_STATUS = frozenset({NAV_AT_ANCHOR, NAV_MOORED, NAV_AGROUND})
STATUS_DRIFT_M = 50.0
"""A vessel reporting a stationary status that moves more than this beyond its swing circle from
where it first said so is taken as moving (the status was not updated)."""

# MAVLink AIS_FLAGS (common.xml)
_F_VALID_COG = 2
_F_VALID_VELOCITY = 4
_F_HIGH_VELOCITY = 8
_F_VALID_DIMENSIONS = 64
_F_VALID_CALLSIGN = 2048
_F_VALID_NAME = 4096

STAT_KEYS = (
    "positions", "statics", "external", "ais_vessel",
    "own_ship_ignored", "position_not_available", "invalid", "stale_report", "evicted", "pruned",
    "no_frame",
    # provenance, capacity and plausibility (issue 10)
    "own_ship_learned", "own_ship_mismatch", "own_ship_unverified", "own_mmsi_elsewhere",
    "disagreements", "future_stamp", "implausible_speed", "out_of_range", "table_full",
    "rate_limited", "new_rate_limited", "status_stationary", "status_contradicted",
    "uncertain_motion", "lost", "lost_released", "lost_expired", "duplicate",
)

REJECT_KEYS = ("position_not_available", "invalid", "stale_report", "own_ship_mismatch",
               "own_ship_unverified", "future_stamp", "implausible_speed", "out_of_range",
               "table_full", "rate_limited", "new_rate_limited")
"""The counters of reports the table refused (each one a reason)."""

_STATIC_FIELDS = ("name", "callsign", "ship_type", "ais_class", "to_bow_m", "to_stern_m", "to_port_m",
                  "to_starboard_m", "ext_length_m", "ext_beam_m")


@dataclass(slots=True)
class _Kin:
    source: str
    report_s: float
    lat_deg: float | None
    lon_deg: float | None
    north_m: float | None           # set for NED-given external tracks
    east_m: float | None
    course_rad: float
    speed_mps: float
    heading_rad: float | None
    antenna_ref: bool               # position is the AIS antenna (offset to centre applies)
    course_known: bool = True       # False: no usable course (uncertain motion)
    cache: tuple | None = None      # (frame, dims, north0_m, east0_m): hull centre in NED
    extra_m: float = 0.0            # fixed growth of the safety region (anchor swing circle)
    uncertain: bool = False         # motion unknown: uncertainty grows from the report time
    raw: tuple | None = None        # the AIS fields as received (duplicate detection)


@dataclass(slots=True)
class _Entry:
    target_id: str
    mmsi: int | None
    kin: dict[str, _Kin] = field(default_factory=dict)
    name: str | None = None
    callsign: str | None = None
    ship_type: int | None = None
    ais_class: str | None = None
    to_bow_m: float | None = None
    to_stern_m: float | None = None
    to_port_m: float | None = None
    to_starboard_m: float | None = None
    ext_length_m: float | None = None
    ext_beam_m: float | None = None
    static_s: float = -math.inf
    touched_s: float = -math.inf
    range_m: float = 0.0            # from the own ship at the last accepted report (eviction order)
    anchor: tuple[float, float] | None = None    # NED where it reported itself stationary
    lost_since_s: float | None = None            # a threat whose reports went stale
    disagree: set = field(default_factory=set)   # sources kept apart (counted once per episode)


@dataclass(slots=True, eq=True)
class TrackView:
    """One track as seen at ``now_s`` (dead-reckoned), for publishing and logs.  Read-only by
    convention (not ``frozen``: a frozen dataclass's ``__init__`` costs ~2x, and one view per
    track per cycle is on the per-cycle path)."""

    target_id: str
    source: str
    mmsi: int | None
    name: str | None
    callsign: str | None
    ship_type: int | None
    lat_deg: float | None
    lon_deg: float | None
    north_m: float
    east_m: float
    course_rad: float
    speed_mps: float
    length_m: float          # as known (0 = unknown), whatever the shape
    beam_m: float
    shape: str               # "circle" | "ellipse"
    age_s: float
    uncertainty_m: float = 0.0   # the safety region grows by this on every side (age, swing circle)
    lost: bool = False           # a threat whose reports stopped: held, dead-reckoned
    sources: tuple[str, ...] = ()  # every live source of this vessel (provenance)

    def to_target(self) -> Target:
        u2 = 2.0 * self.uncertainty_m
        if self.shape == "ellipse":
            return Target(self.target_id, self.north_m, self.east_m, self.course_rad,
                          self.speed_mps, self.length_m + u2, self.beam_m + u2)
        if u2 > 0.0:   # a circle grown by the uncertainty: equal length and beam (geometry.ellipse_semi_axes)
            return Target(self.target_id, self.north_m, self.east_m, self.course_rad, self.speed_mps, u2, u2)
        return Target(self.target_id, self.north_m, self.east_m, self.course_rad, self.speed_mps)


class _Bucket:
    """Token bucket: ``rate`` per second, ``burst`` tokens (time injected)."""

    __slots__ = ("rate", "burst", "tokens", "t")

    def __init__(self, rate: float, burst: float) -> None:
        self.rate, self.burst, self.tokens, self.t = float(rate), float(burst), float(burst), None

    def take(self, t_s: float) -> bool:
        if self.t is not None and t_s > self.t:
            self.tokens = min(self.burst, self.tokens + (t_s - self.t) * self.rate)
        if self.t is None or t_s > self.t:
            self.t = t_s
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


class TrackTable:
    """Track table merging AIS (MAVLink and NMEA) and external tracks; see the module doc.

    Parameters
    ----------
    frame:
        Local NED frame; may be set later with :meth:`set_frame` (no targets without one).
    stale_after_s:
        One value for all sources or a mapping per source (``ais_vessel``, ``nmea``,
        ``zenoh``); missing sources take the defaults of :data:`DEFAULT_STALE_AFTER_S`.
    own_mmsi:
        MMSIs of the own ship (never targets while they agree with the own ship).
    learn_own_mmsi:
        Add the MMSI of a ``!xxVDO`` report that agrees with the own ship to ``own_mmsi``.
    ellipse_min_ratio:
        ``length / beam`` from which a target is an ellipse.
    max_tracks:
        Bound on entries; eviction far and stale first (see the module doc).
    static_keep_s:
        How long static data of a vessel with no current kinematics are kept in its entry.
    max_range_m:
        Tracks farther than this from the frame origin are not targets (flat-earth frame);
        ``None`` = no limit.
    antenna_offset:
        Shift AIS positions from the antenna to the hull centre when dimensions are known.
    future_tolerance_s:
        A report dated more than this after ``now_s`` is ignored (the clock went backwards,
        e.g. an autopilot reboot: call :meth:`reset`); an external stamp more than this ahead
        of the wall clock is rejected.
    source_priority:
        The sources, highest priority first.
    fusion_gate_m, fusion_gate_mps:
        Disagreement gates between two sources of one identity.
    own_ship_gate_m, own_ship_gate_mps:
        Agreement gates of an own-ship report with the autopilot's own-ship state.
    admit_range_m:
        Reports farther than this from the own ship (else the frame origin) are not admitted;
        ``None`` = no limit.
    new_tracks_per_s, min_report_interval_s, rate_burst_s:
        Per-source rate limits (mappings per source, defaults in this module).
    max_target_speed_mps:
        Reports faster than this are implausible (default 50 kn).
    anchor_swing_m:
        Radius added to a vessel at anchor (its swing circle).
    uncertainty_growth_mps, uncertainty_grace_s, uncertainty_max_m:
        Growth of a track's safety region with its age.
    lost_hold_max_s:
        A lost threat is held at most this long after its last report.
    """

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
                 uncertainty_max_m: float = 500.0, lost_hold_max_s: float = 600.0) -> None:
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

    def pop_notices(self) -> list[tuple[str, str]]:
        """``(event, target_id)`` since the last call; event in lost / released / expired."""
        out, self._notices = self._notices, []
        return out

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

    def _make_room(self, now_s: float, range_m: float | None) -> bool:
        """Evict one entry for a newcomer at ``range_m``: one without live kinematics first
        (least recently touched), else the farthest non-threat entry farther than the newcomer."""
        dead = None
        far = None
        for e in self._entries.values():
            if e.target_id in self._threats:
                continue
            if not any(self._live(k, now_s) for k in e.kin.values()):
                if dead is None or e.touched_s < dead.touched_s:
                    dead = e
            elif far is None or e.range_m > far.range_m:
                far = e
        victim = dead
        if victim is None and far is not None and range_m is not None and far.range_m > range_m:
            victim = far
        if victim is None:
            return False
        self._drop(victim.target_id)
        self._count("evicted")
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

    # -- AIS ----------------------------------------------------------------------------

    def feed(self, events: Iterable[Any], source: str = "nmea") -> int:
        """Apply ``protocols.nmea`` events; returns how many were accepted."""
        n = 0
        for ev in events:
            if isinstance(ev, AisPosition):
                n += self.update_position(ev, source)
            elif isinstance(ev, AisStatic):
                n += self.update_static(ev)
        return n

    def update_position(self, ev: AisPosition, source: str = "nmea") -> bool:
        """An AIS position report (from NMEA or converted from AIS_VESSEL)."""
        return self._ais_kin(ev.mmsi, ev.lat_deg, ev.lon_deg, ev.sog_mps, ev.cog_rad,
                             ev.heading_rad, ev.received_s, source, ev.ais_class,
                             own_flag=ev.own_ship, nav_status=ev.nav_status)

    def update_static(self, ev: AisStatic) -> bool:
        """AIS static data (types 5, 19, 24A, 24B): merged into the vessel's entry (static data
        of an own MMSI only into a track of it that moves independently of the own ship)."""
        if ev.own_ship or ev.mmsi in self.own_mmsi:
            e = self._entries.get(f"mmsi:{ev.mmsi}")
            if ev.own_ship or e is None or not e.kin:
                self._count("own_ship_ignored")
                return False
        self._static(ev.mmsi, ev.received_s, name=ev.name, callsign=ev.callsign,
                     ship_type=ev.ship_type, ais_class=ev.ais_class, to_bow_m=ev.to_bow_m,
                     to_stern_m=ev.to_stern_m, to_port_m=ev.to_port_m,
                     to_starboard_m=ev.to_starboard_m)
        return True

    def update_ais_vessel(self, *, mmsi: int, lat_deg: float | None, lon_deg: float | None,
                          cog_rad: float | None, sog_mps: float | None,
                          heading_rad: float | None, report_s: float,
                          name: str | None = None, callsign: str | None = None,
                          ship_type: int | None = None, to_bow_m: float | None = None,
                          to_stern_m: float | None = None, to_port_m: float | None = None,
                          to_starboard_m: float | None = None) -> bool:
        """A MAVLink AIS_VESSEL report in SI values (``None`` = not available)."""
        self._count("ais_vessel")
        ok = self._ais_kin(int(mmsi), lat_deg, lon_deg, sog_mps, cog_rad, heading_rad, report_s,
                           "ais_vessel", None)
        own = int(mmsi) in self.own_mmsi and f"mmsi:{int(mmsi)}" not in self._entries
        if (ok or not own) and any(v is not None for v in (name, callsign, ship_type, to_bow_m, to_stern_m,
                                              to_port_m, to_starboard_m)):
            self._static(int(mmsi), report_s, name=name, callsign=callsign, ship_type=ship_type,
                         ais_class=None, to_bow_m=to_bow_m, to_stern_m=to_stern_m,
                         to_port_m=to_port_m, to_starboard_m=to_starboard_m)
        return ok

    def update_ais_vessel_msg(self, msg: Any, now_s: float) -> bool:
        """Duck-typed MAVLink AIS_VESSEL (pymavlink message or anything with its fields).

        lat/lon degE7; COG and heading cdeg (>= 36000 = unknown); velocity cm/s (65535 =
        unknown); ``flags`` AIS_FLAGS_* say which fields are valid; ``tslc`` (s since the last
        communication) dates the report: ``report_s = now_s - tslc``.
        """
        try:
            flags = int(getattr(msg, "flags", 0))
            lat = e7_to_deg(int(msg.lat))
            lon = e7_to_deg(int(msg.lon))
            lat_ok = -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0 and not (lat == 0.0 and lon == 0.0)
            cog_c = int(msg.COG)
            cog = math.radians(cog_c / 100.0) % TWO_PI if (flags & _F_VALID_COG and 0 <= cog_c < 36000) else None
            hdg_c = int(msg.heading)
            hdg = math.radians(hdg_c / 100.0) % TWO_PI if 0 <= hdg_c < 36000 else None
            vel = int(msg.velocity)
            sog = vel / 100.0 if (flags & _F_VALID_VELOCITY and vel != 65535) else None
            dims_ok = bool(flags & _F_VALID_DIMENSIONS)
            def dim(x: Any) -> float | None:
                v = int(x)
                return float(v) if (dims_ok and v > 0) else None
            tslc = max(0, int(getattr(msg, "tslc", 0)))
            name = _text(msg.name) if flags & _F_VALID_NAME else None
            callsign = _text(msg.callsign) if flags & _F_VALID_CALLSIGN else None
            ship_type = int(getattr(msg, "type", 0)) or None
            return self.update_ais_vessel(
                mmsi=int(msg.MMSI), lat_deg=lat if lat_ok else None, lon_deg=lon if lat_ok else None,
                cog_rad=cog, sog_mps=sog, heading_rad=hdg, report_s=float(now_s) - tslc,
                name=name, callsign=callsign, ship_type=ship_type,
                to_bow_m=dim(msg.dimension_bow), to_stern_m=dim(msg.dimension_stern),
                to_port_m=dim(msg.dimension_port), to_starboard_m=dim(msg.dimension_starboard))
        except (AttributeError, TypeError, ValueError, OverflowError):
            self._count("invalid")
            return False

    def _static(self, mmsi: int, now_s: float, *, name, callsign, ship_type, ais_class,
                to_bow_m, to_stern_m, to_port_m, to_starboard_m) -> None:
        self._count("statics")
        vals = {"name": name, "callsign": callsign, "ship_type": ship_type, "ais_class": ais_class,
                "to_bow_m": to_bow_m, "to_stern_m": to_stern_m, "to_port_m": to_port_m,
                "to_starboard_m": to_starboard_m}
        vals = {k: v for k, v in vals.items() if v is not None}
        cached = self._statics.get(mmsi)
        if cached is None:
            cached = self._statics[mmsi] = {}
        cached.update(vals)
        self._statics.move_to_end(mmsi)
        while len(self._statics) > self.STATIC_CACHE:
            self._statics.popitem(last=False)
        e = self._entries.get(f"mmsi:{mmsi}")
        if e is None:
            return    # kept in the static cache; an entry takes it when the vessel is in range
        for attr, val in vals.items():
            setattr(e, attr, val)
        e.static_s = max(e.static_s, now_s)

    def _ais_kin(self, mmsi: int, lat, lon, sog, cog, hdg, report_s: float, source: str,
                 ais_class: str | None, *, own_flag: bool = False, nav_status: int | None = None) -> bool:
        if lat is None or lon is None or not (math.isfinite(lat) and math.isfinite(lon)):
            if own_flag or mmsi in self.own_mmsi:
                self._count("own_ship_ignored")
                return False
            self._count("position_not_available")
            return False
        if not all(x is None or math.isfinite(x) for x in (sog, cog, hdg)) or not math.isfinite(report_s):
            self._count("invalid")
            return False
        if sog is not None and sog > self.max_target_speed_mps:
            self._count("implausible_speed")
            return False
        ne = self._ned(lat, lon, None, None)
        vel = (sog * math.cos(cog), sog * math.sin(cog)) if (sog is not None and cog is not None) else None
        who = self._own_check(mmsi, own_flag, ne, report_s, vel)
        if who != "target":
            return False
        key = f"mmsi:{mmsi}"
        prev = self._entries.get(key)
        cur = prev.kin.get(source) if prev is not None else None
        if cur is not None and cur.raw == (lat, lon, sog, cog, hdg, nav_status) and \
                0.0 <= report_s - cur.report_s <= 2.0:
            # the same report again (AIS_VESSEL repeats the last one with a whole-second tslc): keep
            # the first, better-dated copy; not a rejection
            self._count("duplicate")
            return False
        return self._store(key, mmsi, source, report_s, ne, ais_class, nav_status,
                           lambda: self._ais_kin_obj(source, report_s, lat, lon, sog, cog, hdg, nav_status, ne, key))

    def _ais_kin_obj(self, source, report_s, lat, lon, sog, cog, hdg, nav_status, ne, key) -> _Kin:
        speed, course, known = _fill_velocity(sog, cog, hdg)
        extra = 0.0
        e = self._entries[key]
        if nav_status in _STATIONARY_STATUS and ne is not None:
            swing = self.anchor_swing_m if nav_status == NAV_AT_ANCHOR else 0.0
            if e.anchor is None:
                e.anchor = ne
            moved = math.hypot(ne[0] - e.anchor[0], ne[1] - e.anchor[1])
            if moved <= swing + STATUS_DRIFT_M:
                self._count("status_stationary")
                speed, extra = 0.0, swing        # a stationary obstacle with its swing circle
            else:
                self._count("status_contradicted")   # it left its swing circle: it is moving
                e.anchor = ne
        else:
            e.anchor = None
        uncertain = not known or sog is None
        if uncertain:
            self._count("uncertain_motion")
            speed = 0.0      # not extrapolated from a stale value: held, uncertainty growing
        return _Kin(source, float(report_s), float(lat), float(lon), None, None, course, speed, hdg,
                    True, known, None, extra, uncertain, (lat, lon, sog, cog, hdg, nav_status))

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

    # -- external tracks ----------------------------------------------------------------

    def update_external_stamped(self, track: Any, now_s: float, wall_now_unix_s: float) -> bool:
        """:meth:`update_external` with the track's UNIX ``stamp_unix_s`` mapped onto the
        autopilot clock: ``report_s = now_s - (wall_now_unix_s - stamp_unix_s)``; a stamp more
        than ``future_tolerance_s`` in the future is rejected (``future_stamp``)."""
        try:
            age_s = float(wall_now_unix_s) - float(track.stamp_unix_s)
            if not math.isfinite(age_s):
                raise ValueError("non-finite stamp")
        except (AttributeError, TypeError, ValueError):
            self._count("invalid")
            return False
        if age_s < -self.future_tolerance_s:
            self._count("future_stamp")
            return False
        return self.update_external(track, float(now_s) - max(0.0, age_s))

    def update_external(self, track: Any, report_s: float) -> bool:
        """An external (Zenoh) track (:class:`protocols.schemas.ExternalTrack`), measured at
        ``report_s`` on the autopilot clock (the daemon converts its UNIX stamp to an age)."""
        try:
            course, speed = track.course_speed()
            mmsi = getattr(track, "mmsi", None)
            mmsi = int(mmsi) if mmsi is not None else None
            key = f"mmsi:{mmsi}" if mmsi is not None else f"ext:{track.id}"
            if track.lat_deg is not None:
                lat, lon, n, e_ = float(track.lat_deg), float(track.lon_deg), None, None
            else:
                lat, lon, n, e_ = None, None, float(track.north_m), float(track.east_m)
            if not all(math.isfinite(x) for x in (course, speed, report_s)):
                raise ValueError("non-finite")
            length = float(track.length_m) if getattr(track, "length_m", None) else None
            beam = float(track.beam_m) if getattr(track, "beam_m", None) else None
        except (AttributeError, TypeError, ValueError):
            self._count("invalid")
            return False
        if speed > self.max_target_speed_mps:
            self._count("implausible_speed")
            return False
        ne = self._ned(lat, lon, n, e_)
        if mmsi is not None:
            vel = (speed * math.cos(course), speed * math.sin(course))
            if self._own_check(mmsi, False, ne, report_s, vel) != "target":
                return False

        def make() -> _Kin:
            entry = self._entries[key]
            if length:
                entry.ext_length_m = length
            if beam:
                entry.ext_beam_m = beam
            return _Kin("zenoh", float(report_s), lat, lon, n, e_, course, speed, None, False)

        return self._store(key, mmsi, "zenoh", report_s, ne, None, None, make)

    # -- threats and lost tracks --------------------------------------------------------

    def note_assessments(self, assessments: Iterable[Any], clear_range_m: float, now_s: float) -> None:
        """Remember decide()'s threats (``risk``): a threat is never evicted and, if its reports
        stop, is held as lost.  It stops being one once past its CPA (TCPA < 0), out of the risk
        gate and farther than ``clear_range_m`` plus its uncertainty - COLREGS Rule 8(d)
        "until the other vessel is finally past and clear"."""
        for a in assessments:
            tid = self.base_id(a.target_id)
            if a.risk:
                if tid in self._entries:
                    self._threats.add(tid)
            elif tid in self._threats and a.tcpa_s < 0.0 and a.range_m > clear_range_m + \
                    self._uncertainty_of(tid, now_s):
                self._threats.discard(tid)
                e = self._entries.get(tid)
                if e is not None and e.lost_since_s is not None:
                    self._notices.append(("released", tid))
                    self._count("lost_released")
                    e.kin.clear()            # its reports are all stale: gone now, not at the next prune
                    e.lost_since_s = None

    def base_id(self, target_id: str) -> str:
        """The vessel's id of a view id (``<id>:<source>`` of a disagreeing source -> ``<id>``)."""
        if target_id not in self._entries:
            base, sep, src = target_id.rpartition(":")
            if sep and src in self.priority and base in self._entries:
                return base
        return target_id

    @property
    def threat_ids(self) -> frozenset[str]:
        return frozenset(self._threats)

    def _uncertainty_of(self, tid: str, now_s: float) -> float:
        e = self._entries.get(tid)
        if e is None or not e.kin:
            return 0.0
        return max(self._grow(k, now_s, max(0.0, now_s - k.report_s)) for k in e.kin.values())

    # -- output -------------------------------------------------------------------------

    def _live(self, k: _Kin, now_s: float) -> bool:
        age = now_s - k.report_s
        return -self.future_tolerance_s <= age <= self.stale_after_s[k.source]

    def _holdable(self, k: _Kin, now_s: float) -> bool:
        """A stale report of a threat that :meth:`prune` will hold as lost."""
        age = now_s - k.report_s
        return -self.future_tolerance_s <= age <= self.lost_hold_max_s

    def maybe_prune(self, now_s: float, every_s: float = 1.0) -> int:
        """:meth:`prune` at most every ``every_s`` of table time (the per-cycle call is cheap;
        :meth:`tracks` skips stale reports by itself)."""
        last = self._last_prune_s
        if last is not None and 0.0 <= now_s - last < every_s:
            return 0
        self._last_prune_s = now_s
        return self.prune(now_s)

    def prune(self, now_s: float) -> int:
        """Drop stale kinematic reports (a threat's are held: it is *lost*, see the module doc),
        and entries with neither current kinematics nor recent static data.  Returns the number
        of entries removed."""
        dead = []
        for key, e in self._entries.items():
            stale = [s for s, k in e.kin.items() if not self._live(k, now_s)]
            if stale and key in self._threats:
                if len(stale) == len(e.kin):
                    last = max(k.report_s for k in e.kin.values())
                    if now_s - last > self.lost_hold_max_s or now_s < last - self.future_tolerance_s:
                        self._threats.discard(key)
                        self._count("lost_expired")
                        self._notices.append(("expired", key))
                    else:
                        if e.lost_since_s is None:
                            e.lost_since_s = now_s
                            self._count("lost")
                            self._notices.append(("lost", key))
                        continue    # held: its reports stay, dead-reckoned
                else:
                    stale = stale  # another source is live: the stale ones go
            for src in stale:
                del e.kin[src]
            if not e.kin:
                e.lost_since_s = None
                if now_s - e.static_s > self.static_keep_s:
                    dead.append(key)
        for key in dead:
            self._drop(key)
            self._count("pruned")
        return len(dead)

    def tracks(self, now_s: float, *, geodetic: bool = True) -> list[TrackView]:
        """Current tracks, dead-reckoned to ``now_s``, sorted by id.  Needs a frame.
        ``geodetic=False`` skips lat/lon (``None``) for speed.  A source that disagrees with
        the track beyond the fusion gates is one more view ``<id>:<source>``."""
        frame = self._frame
        if frame is None:
            if self._entries:
                self._count("no_frame")
            return []
        out = []
        prio = self.priority
        threats = self._threats
        for e in self._entries.values():
            kins = e.kin
            if not kins:
                continue
            if len(kins) == 1:
                (k,) = kins.values()
                if self._live(k, now_s):
                    out.append(self._view(e, k, now_s, frame, geodetic, (k.source,)))
                elif e.lost_since_s is not None or (e.target_id in threats and self._holdable(k, now_s)):
                    out.append(self._view(e, k, now_s, frame, geodetic, (), lost=True))
                continue
            live = sorted((k for k in kins.values() if self._live(k, now_s)), key=lambda k: prio[k.source])
            if not live:
                if e.lost_since_s is not None or (e.target_id in threats and any(
                        self._holdable(k, now_s) for k in kins.values())):
                    k = min(kins.values(), key=lambda k: (prio[k.source], -k.report_s))
                    out.append(self._view(e, k, now_s, frame, geodetic, (), lost=True))
                continue
            srcs = tuple(k.source for k in live)
            main = self._view(e, live[0], now_s, frame, geodetic, srcs)
            out.append(main)
            for k in live[1:]:
                v = self._view(e, k, now_s, frame, geodetic, srcs)
                if self._disagree(main, v):
                    if k.source not in e.disagree:
                        e.disagree.add(k.source)
                        self._count("disagreements")
                    out.append(dataclasses.replace(v, target_id=f"{e.target_id}:{k.source}"))
                else:
                    e.disagree.discard(k.source)
        out.sort(key=lambda v: v.target_id)
        return out

    def _disagree(self, a: TrackView, b: TrackView) -> bool:
        if math.hypot(a.north_m - b.north_m, a.east_m - b.east_m) > self.fusion_gate_m + \
                a.uncertainty_m + b.uncertainty_m:
            return True
        dvn = a.speed_mps * math.cos(a.course_rad) - b.speed_mps * math.cos(b.course_rad)
        dve = a.speed_mps * math.sin(a.course_rad) - b.speed_mps * math.sin(b.course_rad)
        return math.hypot(dvn, dve) > self.fusion_gate_mps

    def targets(self, now_s: float) -> list[Target]:
        """``service.decision.types.Target`` list for ``decide()`` at ``now_s``."""
        views = self.tracks(now_s, geodetic=False)
        if self.max_range_m is not None:
            views = [v for v in views if math.hypot(v.north_m, v.east_m) <= self.max_range_m]
        return [v.to_target() for v in views]

    def to_msg(self, now_s: float, vessel: str, utc_iso: str | None = None) -> TrackTableMsg:
        """:class:`protocols.schemas.TrackTableMsg` of the current table."""
        frame = self._frame
        return TrackTableMsg(
            vessel=vessel, autopilot_time_s=float(now_s), utc_iso=utc_iso,
            origin_lat_deg=frame.origin_lat_deg if frame else None,
            origin_lon_deg=frame.origin_lon_deg if frame else None,
            tracks=[TrackMsg(
                target_id=v.target_id, source=v.source, mmsi=v.mmsi, name=v.name,
                lat_deg=v.lat_deg, lon_deg=v.lon_deg, north_m=v.north_m, east_m=v.east_m,
                course_deg=_deg360(v.course_rad), speed_mps=v.speed_mps,
                length_m=v.length_m, beam_m=v.beam_m, shape=v.shape, age_s=v.age_s)
                for v in self.tracks(now_s)])

    def _dims(self, e: _Entry) -> tuple[float, float]:
        length = (e.to_bow_m + e.to_stern_m) if (e.to_bow_m and e.to_stern_m) else (e.ext_length_m or 0.0)
        beam = (e.to_port_m + e.to_starboard_m) if (e.to_port_m and e.to_starboard_m) else (e.ext_beam_m or 0.0)
        return float(length), float(beam)

    def _centre_ned(self, e: _Entry, k: _Kin, frame: LocalFrame) -> tuple[float, float]:
        """Report position in NED, moved from the AIS antenna to the hull centre when possible."""
        if k.lat_deg is not None and k.lon_deg is not None:
            n0, e0 = frame.to_ned(k.lat_deg, k.lon_deg)
        else:
            n0, e0 = float(k.north_m), float(k.east_m)  # type: ignore[arg-type]
        h = k.heading_rad if k.heading_rad is not None else (
            k.course_rad if (k.course_known and k.speed_mps >= self.MIN_SPEED_FOR_COG_MPS) else None)
        if k.antenna_ref and self.antenna_offset and h is not None and None not in (
                e.to_bow_m, e.to_stern_m, e.to_port_m, e.to_starboard_m):
            # antenna -> hull centre: forward (bow - stern)/2, to starboard (stbd - port)/2,
            # along the heading (or the course over ground when moving and no heading is known)
            fwd = (e.to_bow_m - e.to_stern_m) / 2.0  # type: ignore[operator]
            stb = (e.to_starboard_m - e.to_port_m) / 2.0  # type: ignore[operator]
            n0 += fwd * math.cos(h) - stb * math.sin(h)
            e0 += fwd * math.sin(h) + stb * math.cos(h)
        return n0, e0

    def _grow(self, k: _Kin, now_s: float, age_s: float) -> float:
        """Growth of the safety region: the fixed part (swing circle) plus the age beyond the
        grace (from the report time when the motion is uncertain), capped."""
        grace = 0.0 if k.uncertain else self.uncertainty_grace_s
        return min(self.uncertainty_max_m,
                   k.extra_m + self.uncertainty_growth_mps * max(0.0, age_s - grace))

    def _view(self, e: _Entry, k: _Kin, now_s: float, frame: LocalFrame, geodetic: bool,
              sources: tuple[str, ...], lost: bool = False) -> TrackView:
        dims = (e.to_bow_m, e.to_stern_m, e.to_port_m, e.to_starboard_m)
        c = k.cache
        if c is not None and c[0] is frame and c[1] == dims:
            n0, e0 = c[2], c[3]
        else:
            n0, e0 = self._centre_ned(e, k, frame)
            k.cache = (frame, dims, n0, e0)
        dt = max(0.0, now_s - k.report_s)
        # constant-velocity dead reckoning from the report time (NED, compass course)
        n = n0 + k.speed_mps * math.cos(k.course_rad) * dt
        ea = e0 + k.speed_mps * math.sin(k.course_rad) * dt
        length, beam = self._dims(e)
        ellipse = length > 0.0 and beam > 0.0 and length / beam >= self.ellipse_min_ratio
        lat, lon = frame.to_geodetic(n, ea) if geodetic else (None, None)
        return TrackView(
            target_id=e.target_id, source=k.source, mmsi=e.mmsi, name=e.name,
            callsign=e.callsign, ship_type=e.ship_type, lat_deg=lat, lon_deg=lon,
            north_m=n, east_m=ea, course_rad=k.course_rad, speed_mps=k.speed_mps,
            length_m=length, beam_m=beam, shape="ellipse" if ellipse else "circle", age_s=dt,
            uncertainty_m=(0.0 if (k.extra_m == 0.0 and not k.uncertain and dt <= self.uncertainty_grace_s)
                           else self._grow(k, now_s, dt)), lost=lost, sources=sources)


def _check_sources(m: Mapping[str, Any], what: str) -> None:
    unknown = set(m) - set(SOURCES)
    if unknown:
        raise ValueError(f"unknown track sources in {what}: {sorted(unknown)}")


def _fill_velocity(sog: float | None, cog: float | None, hdg: float | None) -> tuple[float, float, bool]:
    """(speed, course, course_known) with not-available values: no SOG -> 0; no COG -> the
    heading; neither -> course unknown (never an older report's value; see the module doc)."""
    speed = sog if sog is not None else 0.0
    known = True
    if cog is not None:
        course = cog
    elif hdg is not None:
        course = hdg
    else:
        course, speed, known = 0.0, 0.0, False
    return max(0.0, float(speed)), float(course) % TWO_PI, known


def _deg360(rad: float) -> float:
    d = math.degrees(rad) % 360.0
    return 0.0 if d >= 360.0 else d


def _text(value: Any) -> str | None:
    if value is None:
        return None
    if isinstance(value, (bytes, bytearray)):
        value = bytes(value).split(b"\0", 1)[0].decode("ascii", "replace")
    s = str(value).split("\0", 1)[0].replace("@", " ").strip()
    return s or None


__all__ = ["TrackTable", "TrackView", "DEFAULT_STALE_AFTER_S", "SOURCES", "KNOT_MPS", "REJECT_KEYS"]
