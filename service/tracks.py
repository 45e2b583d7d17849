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
* each entry keeps the latest kinematic report **per source**; ``targets()`` uses the
  **freshest** non-stale one (largest report time; ties: ais_vessel, nmea, zenoh);
* static data (name, callsign, type, dimensions) merge by MMSI from AIS types 5/19/24 and
  AIS_VESSEL; a field that is not available never overwrites a known one.  length = bow + stern,
  beam = port + starboard (ITU-R M.1371 dimension fields); external length/beam are used only
  when AIS gives none;
* positions go to local NED with ``protocols.geo.LocalFrame`` when the targets are asked for
  (the frame may be set after the first reports arrive); an AIS position is the GNSS antenna,
  so with known dimensions it is shifted to the hull centre along the heading (or course);
* ``targets(now_s)`` dead-reckons at constant velocity from the report time to ``now_s``:
  ``p(t) = p0 + v * (now_s - t0)`` with ``v = speed * (cos course, sin course)`` in NED;
* a report older than ``stale_after_s[source]`` is ignored (and pruned);
* own ship excluded: MMSIs in ``own_mmsi`` and every ``!xxVDO`` report (its MMSI is learnt
  and added to ``own_mmsi`` when ``learn_own_mmsi`` is on);
* not-available AIS values: no position -> the report is dropped (counted); no SOG -> the
  previous speed of that vessel, else 0; no COG -> heading, else the previous course, else
  speed is taken as 0 (direction unknown); see docs/tracks.md;
* shape (paper §3.1-3.2: circles, or ellipses for obstacles "with a large aspect ratio"; the
  paper gives no threshold, ours is ``ellipse_min_ratio``, default 3): ellipse (``length_m`` /
  ``beam_m`` passed to the decision core, which orients it along the target's course as the
  paper's elliptic frame does) when both are known and ``length / beam >= ellipse_min_ratio``;
  otherwise a circle (``length_m = beam_m = 0``, the decision core then uses its safety radius).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from protocols.geo import LocalFrame, e7_to_deg
from protocols.nmea import KNOT_MPS, AisPosition, AisStatic
from protocols.schemas import TrackMsg, TrackTableMsg
from service.decision.types import Target

TWO_PI = 2.0 * math.pi

SOURCES = ("ais_vessel", "nmea", "zenoh")
_PRIORITY = {s: i for i, s in enumerate(SOURCES)}

DEFAULT_STALE_AFTER_S: Mapping[str, float] = {"ais_vessel": 60.0, "nmea": 60.0, "zenoh": 10.0}
"""Class A reports every 2-10 s underway (3 min at anchor), class B every 30 s (ITU-R M.1371):
60 s tolerates several lost AIS reports; fused tracks are expected at >= 1 Hz."""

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
)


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
    course_known: bool = True       # False: course filled in (see _fill_velocity)
    cache: tuple | None = None      # (frame, dims, north0_m, east0_m): hull centre in NED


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


@dataclass(frozen=True, slots=True)
class TrackView:
    """One track as seen at ``now_s`` (dead-reckoned), for publishing and logs."""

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

    def to_target(self) -> Target:
        if self.shape == "ellipse":
            return Target(self.target_id, self.north_m, self.east_m, self.course_rad,
                          self.speed_mps, self.length_m, self.beam_m)
        return Target(self.target_id, self.north_m, self.east_m, self.course_rad, self.speed_mps)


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
        MMSIs of the own ship (never targets).
    learn_own_mmsi:
        Add the MMSI of every ``!xxVDO`` report to ``own_mmsi``.
    ellipse_min_ratio:
        ``length / beam`` from which a target is an ellipse.
    max_tracks:
        Bound on entries; the least recently updated entry is evicted.
    static_keep_s:
        How long static data of a vessel with no current kinematics are kept.
    max_range_m:
        Tracks farther than this from the frame origin are not targets (flat-earth frame);
        ``None`` = no limit.
    antenna_offset:
        Shift AIS positions from the antenna to the hull centre when dimensions are known.
    future_tolerance_s:
        A report dated more than this after ``now_s`` is ignored (the clock went backwards,
        e.g. an autopilot reboot: call :meth:`reset`); it is pruned like a stale one.
    """

    MIN_SPEED_FOR_COG_MPS = 0.5
    """Below this the course over ground says nothing about the hull's orientation."""

    def __init__(self, frame: LocalFrame | None = None, *,
                 stale_after_s: float | Mapping[str, float] | None = None,
                 own_mmsi: Iterable[int] = (), learn_own_mmsi: bool = True,
                 ellipse_min_ratio: float = 3.0, max_tracks: int = 512,
                 static_keep_s: float = 3600.0, max_range_m: float | None = 50_000.0,
                 antenna_offset: bool = True, future_tolerance_s: float = 2.0) -> None:
        self._frame = frame
        stale = dict(DEFAULT_STALE_AFTER_S)
        if isinstance(stale_after_s, Mapping):
            unknown = set(stale_after_s) - set(SOURCES)
            if unknown:
                raise ValueError(f"unknown track sources in stale_after_s: {sorted(unknown)}")
            stale.update({k: float(v) for k, v in stale_after_s.items()})
        elif stale_after_s is not None:
            stale = dict.fromkeys(SOURCES, float(stale_after_s))
        if any(not (v > 0.0) for v in stale.values()):
            raise ValueError("stale_after_s must be > 0")
        if not ellipse_min_ratio > 1.0:
            raise ValueError("ellipse_min_ratio must be > 1")
        if max_tracks < 1:
            raise ValueError("max_tracks must be >= 1")
        self.stale_after_s: dict[str, float] = stale
        self.own_mmsi: set[int] = {int(m) for m in own_mmsi}
        self.learn_own_mmsi = learn_own_mmsi
        self.ellipse_min_ratio = float(ellipse_min_ratio)
        self.max_tracks = int(max_tracks)
        self.static_keep_s = float(static_keep_s)
        self.max_range_m = max_range_m
        self.antenna_offset = antenna_offset
        self.future_tolerance_s = float(future_tolerance_s)
        self.stats: dict[str, int] = dict.fromkeys(STAT_KEYS, 0)
        self._entries: dict[str, _Entry] = {}

    # -- frame and housekeeping ---------------------------------------------------------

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
        self._frame = frame

    def reset(self) -> None:
        """Forget every track (e.g. the autopilot clock went backwards: reboot)."""
        self._entries.clear()

    def add_own_mmsi(self, mmsi: int) -> None:
        self.own_mmsi.add(int(mmsi))
        self._entries.pop(f"mmsi:{int(mmsi)}", None)

    def __len__(self) -> int:
        return len(self._entries)

    def _count(self, key: str) -> None:
        self.stats[key] = self.stats.get(key, 0) + 1

    def _entry(self, target_id: str, mmsi: int | None, now_s: float) -> _Entry:
        e = self._entries.get(target_id)
        if e is None:
            if len(self._entries) >= self.max_tracks:
                oldest = min(self._entries.values(), key=lambda x: x.touched_s)
                del self._entries[oldest.target_id]
                self._count("evicted")
            e = _Entry(target_id=target_id, mmsi=mmsi)
            self._entries[target_id] = e
        e.touched_s = max(e.touched_s, now_s)
        return e

    def _is_own(self, mmsi: int, own_ship_flag: bool) -> bool:
        if own_ship_flag:
            if self.learn_own_mmsi and mmsi not in self.own_mmsi:
                self.add_own_mmsi(mmsi)
            return True
        return mmsi in self.own_mmsi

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
        if self._is_own(ev.mmsi, ev.own_ship):
            self._count("own_ship_ignored")
            return False
        return self._ais_kin(ev.mmsi, ev.lat_deg, ev.lon_deg, ev.sog_mps, ev.cog_rad,
                             ev.heading_rad, ev.received_s, source, ev.ais_class)

    def update_static(self, ev: AisStatic) -> bool:
        """AIS static data (types 5, 19, 24A, 24B): merged into the vessel's entry."""
        if self._is_own(ev.mmsi, ev.own_ship):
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
        if self._is_own(int(mmsi), False):
            self._count("own_ship_ignored")
            return False
        self._count("ais_vessel")
        if any(v is not None for v in (name, callsign, ship_type, to_bow_m, to_stern_m,
                                       to_port_m, to_starboard_m)):
            self._static(int(mmsi), report_s, name=name, callsign=callsign, ship_type=ship_type,
                         ais_class=None, to_bow_m=to_bow_m, to_stern_m=to_stern_m,
                         to_port_m=to_port_m, to_starboard_m=to_starboard_m)
        return self._ais_kin(int(mmsi), lat_deg, lon_deg, sog_mps, cog_rad, heading_rad, report_s,
                             "ais_vessel", None)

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
        e = self._entry(f"mmsi:{mmsi}", mmsi, now_s)
        for attr, val in (("name", name), ("callsign", callsign), ("ship_type", ship_type),
                          ("ais_class", ais_class), ("to_bow_m", to_bow_m),
                          ("to_stern_m", to_stern_m), ("to_port_m", to_port_m),
                          ("to_starboard_m", to_starboard_m)):
            if val is not None:
                setattr(e, attr, val)
        e.static_s = max(e.static_s, now_s)

    def _ais_kin(self, mmsi: int, lat, lon, sog, cog, hdg, report_s: float, source: str,
                 ais_class: str | None) -> bool:
        if lat is None or lon is None or not (math.isfinite(lat) and math.isfinite(lon)):
            self._count("position_not_available")
            return False
        if not all(x is None or math.isfinite(x) for x in (sog, cog, hdg)) or not math.isfinite(report_s):
            self._count("invalid")
            return False
        key = f"mmsi:{mmsi}"
        prev = self._entries.get(key)
        prev_kin = _freshest(prev.kin.values()) if prev is not None else None
        speed, course, course_known = _fill_velocity(sog, cog, hdg, prev_kin)
        cur = prev.kin.get(source) if prev is not None else None
        if cur is not None and report_s < cur.report_s:
            self._count("stale_report")  # older than what we hold from this source
            return False
        e = self._entry(key, mmsi, report_s)
        if ais_class is not None:
            e.ais_class = ais_class
        e.kin[source] = _Kin(source, float(report_s), float(lat), float(lon), None, None,
                             course, speed, hdg, True, course_known)
        self._count("positions")
        return True

    # -- external tracks ----------------------------------------------------------------

    def update_external_stamped(self, track: Any, now_s: float, wall_now_unix_s: float) -> bool:
        """:meth:`update_external` with the track's UNIX ``stamp_unix_s`` mapped onto the
        autopilot clock: ``report_s = now_s - max(0, wall_now_unix_s - stamp_unix_s)``."""
        try:
            age_s = max(0.0, float(wall_now_unix_s) - float(track.stamp_unix_s))
        except (AttributeError, TypeError, ValueError):
            self._count("invalid")
            return False
        return self.update_external(track, float(now_s) - age_s)

    def update_external(self, track: Any, report_s: float) -> bool:
        """An external (Zenoh) track (:class:`protocols.schemas.ExternalTrack`), measured at
        ``report_s`` on the autopilot clock (the daemon converts its UNIX stamp to an age)."""
        try:
            course, speed = track.course_speed()
            mmsi = getattr(track, "mmsi", None)
            if mmsi is not None and self._is_own(int(mmsi), False):
                self._count("own_ship_ignored")
                return False
            key = f"mmsi:{int(mmsi)}" if mmsi is not None else f"ext:{track.id}"
            if track.lat_deg is not None:
                lat, lon, n, e_ = float(track.lat_deg), float(track.lon_deg), None, None
            else:
                lat, lon, n, e_ = None, None, float(track.north_m), float(track.east_m)
            if not all(math.isfinite(x) for x in (course, speed, report_s)):
                raise ValueError("non-finite")
        except (AttributeError, TypeError, ValueError):
            self._count("invalid")
            return False
        prev = self._entries.get(key)
        cur = prev.kin.get("zenoh") if prev is not None else None
        if cur is not None and report_s < cur.report_s:
            self._count("stale_report")
            return False
        entry = self._entry(key, int(mmsi) if mmsi is not None else None, report_s)
        if getattr(track, "length_m", None):
            entry.ext_length_m = float(track.length_m)
        if getattr(track, "beam_m", None):
            entry.ext_beam_m = float(track.beam_m)
        entry.kin["zenoh"] = _Kin("zenoh", float(report_s), lat, lon, n, e_, course, speed,
                                  None, False)
        self._count("external")
        return True

    # -- output -------------------------------------------------------------------------

    def _live(self, k: _Kin, now_s: float) -> bool:
        age = now_s - k.report_s
        return -self.future_tolerance_s <= age <= self.stale_after_s[k.source]

    def prune(self, now_s: float) -> int:
        """Drop stale kinematic reports, and entries with neither current kinematics nor
        recent static data.  Returns the number of entries removed."""
        dead = []
        for key, e in self._entries.items():
            for src in [s for s, k in e.kin.items() if not self._live(k, now_s)]:
                del e.kin[src]
            if not e.kin and now_s - e.static_s > self.static_keep_s:
                dead.append(key)
        for key in dead:
            del self._entries[key]
            self._count("pruned")
        return len(dead)

    def tracks(self, now_s: float, *, geodetic: bool = True) -> list[TrackView]:
        """Current tracks, dead-reckoned to ``now_s``, sorted by id.  Needs a frame.
        ``geodetic=False`` skips lat/lon (``None``) for speed."""
        frame = self._frame
        if frame is None:
            if self._entries:
                self._count("no_frame")
            return []
        out = []
        for e in self._entries.values():
            live = [k for k in e.kin.values() if self._live(k, now_s)]
            k = _freshest(live)
            if k is None:
                continue
            out.append(self._view(e, k, now_s, frame, geodetic))
        out.sort(key=lambda v: v.target_id)
        return out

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

    def _view(self, e: _Entry, k: _Kin, now_s: float, frame: LocalFrame, geodetic: bool) -> TrackView:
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
            length_m=length, beam_m=beam, shape="ellipse" if ellipse else "circle", age_s=dt)


def _freshest(kins: Iterable[_Kin]) -> _Kin | None:
    best = None
    for k in kins:
        if best is None or (k.report_s, -_PRIORITY[k.source]) > (best.report_s, -_PRIORITY[best.source]):
            best = k
    return best


def _fill_velocity(sog: float | None, cog: float | None, hdg: float | None,
                   prev: _Kin | None) -> tuple[float, float, bool]:
    """(speed, course, course_known) with not-available values filled (see the module doc)."""
    speed = sog if sog is not None else (prev.speed_mps if prev is not None else 0.0)
    known = True
    if cog is not None:
        course = cog
    elif hdg is not None:
        course = hdg
    elif prev is not None:
        course, known = prev.course_rad, prev.course_known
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


__all__ = ["TrackTable", "TrackView", "DEFAULT_STALE_AFTER_S", "SOURCES", "KNOT_MPS"]
