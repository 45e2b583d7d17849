"""Views of the track table (:mod:`service.tracks`): constant-velocity dead reckoning to the
decision time, the antenna-to-hull-centre offset, the shape (circle / ellipse), the uncertainty
growing with age, disagreeing sources as separate threats, the decision targets and the published
:class:`protocols.schemas.TrackTableMsg`."""

from __future__ import annotations

import math

from protocols.geo import LocalFrame
from protocols.schemas import TrackMsg, TrackTableMsg
from service.decision.types import Target
from service.tracktable.model import TrackView, _deg360, _Entry, _Kin


def within_range(v: TrackView, north_m: float, east_m: float, range_m: float, margin_m: float = 0.0) -> bool:
    """The decision set's range test: ``v``'s region (half its length, its uncertainty and
    ``margin_m``, e.g. the safety radius) reaches within ``range_m`` of ``(north_m, east_m)``,
    so a vessel at the edge is not lost to its report's resolution."""
    return math.hypot(v.north_m - north_m, v.east_m - east_m) - v.length_m / 2.0 - v.uncertainty_m - margin_m \
        <= range_m


class ViewsMixin:
    """Output side of :class:`service.tracks.TrackTable`."""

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
            live = [k for k in kins.values() if self._live(k, now_s)]
            live.sort(key=lambda k: prio[k.source])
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
                # the other source's place first: its whole view only when it disagrees (one more threat)
                n, ea, dt, unc = self._place(e, k, now_s, frame)
                if self._disagree_at(main, n, ea, unc, k.speed_mps, k.course_rad):
                    if k.source not in e.disagree:
                        e.disagree.add(k.source)
                        self._count("disagreements")
                    out.append(self._view(e, k, now_s, frame, geodetic, srcs, place=(n, ea, dt, unc),
                                          target_id=f"{e.target_id}:{k.source}"))
                else:
                    e.disagree.discard(k.source)
        out.sort(key=lambda v: v.target_id)
        return out

    def _disagree_at(self, a: TrackView, north_m: float, east_m: float, uncertainty_m: float, speed_mps: float,
                     course_rad: float) -> bool:
        """Does a view at these values disagree with ``a`` beyond the fusion gates?"""
        if math.hypot(a.north_m - north_m, a.east_m - east_m) > self.fusion_gate_m + \
                a.uncertainty_m + uncertainty_m:
            return True
        dvn = a.speed_mps * math.cos(a.course_rad) - speed_mps * math.cos(course_rad)
        dve = a.speed_mps * math.sin(a.course_rad) - speed_mps * math.sin(course_rad)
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
        """(length, beam) from the AIS dimensions (0, i.e. None here, is "not available"), else the
        external track's.  ITU-R M.1371: A = C = 0 with B and D given is a ship of known size whose
        reference point is not available - B long and D wide."""
        if e.to_bow_m is None and e.to_port_m is None and e.to_stern_m and e.to_starboard_m:
            return float(e.to_stern_m), float(e.to_starboard_m)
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

    def _grace_s(self, k: _Kin) -> float:
        """The age up to which ``k``'s region does not grow: its own (a class B vessel's reporting
        interval), else the table's (a manoeuvring vessel's own growth starts at 0 regardless:
        ``_grow``)."""
        return self.uncertainty_grace_s if k.grace_s is None else k.grace_s

    def _grow(self, k: _Kin, now_s: float, age_s: float) -> float:
        """Growth of the safety region: the fixed part (swing circle) plus the larger of the age
        beyond the grace (from the report time when the motion is uncertain; at least as fast as
        the vessel may move when it is held for want of a course or speed) and, for a manoeuvring
        vessel, her own rate from the report time; capped."""
        grace = 0.0 if k.uncertain else self._grace_s(k)
        overdue = max(self.uncertainty_growth_mps, k.growth_mps) * max(0.0, age_s - grace)
        # a manoeuvring vessel (service.tracktable.manoeuvre): from the report time, at her own rate
        return min(self.uncertainty_max_m, k.extra_m + max(k.manoeuvre_mps * age_s, overdue))

    def _place(self, e: _Entry, k: _Kin, now_s: float, frame: LocalFrame) -> tuple[float, float, float, float]:
        """Where ``k`` puts the hull centre at ``now_s`` (north_m, east_m), its age and its uncertainty."""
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
        unc = (0.0 if (k.extra_m == 0.0 and not k.uncertain and k.manoeuvre_mps == 0.0 and dt <= self._grace_s(k))
               else self._grow(k, now_s, dt))
        return n, ea, dt, unc

    def _view(self, e: _Entry, k: _Kin, now_s: float, frame: LocalFrame, geodetic: bool,
              sources: tuple[str, ...], lost: bool = False, place: tuple | None = None,
              target_id: str | None = None) -> TrackView:
        n, ea, dt, unc = self._place(e, k, now_s, frame) if place is None else place
        length, beam = self._dims(e)
        ellipse = length > 0.0 and beam > 0.0 and length / beam >= self.ellipse_min_ratio
        lat, lon = frame.to_geodetic(n, ea) if geodetic else (None, None)
        return TrackView(
            target_id=e.target_id if target_id is None else target_id, source=k.source, mmsi=e.mmsi, name=e.name,
            callsign=e.callsign, ship_type=e.ship_type, lat_deg=lat, lon_deg=lon,
            north_m=n, east_m=ea, course_rad=k.course_rad, speed_mps=k.speed_mps,
            length_m=length, beam_m=beam, shape="ellipse" if ellipse else "circle", age_s=dt,
            uncertainty_m=unc, lost=lost, sources=sources, report_s=k.report_s)
