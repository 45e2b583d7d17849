"""AIS ingest of the track table (:mod:`service.tracks`): NMEA events
(:class:`protocols.nmea.AisPosition` / :class:`~protocols.nmea.AisStatic`, source ``nmea``) and
MAVLink AIS_VESSEL (source ``ais_vessel``): not-available values, plausibility, own-ship check,
navigational status, static data merged by MMSI."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from protocols.geo import e7_to_deg
from protocols.nmea import AisPosition, AisStatic
from service.tracktable.model import (
    _F_VALID_CALLSIGN, _F_VALID_COG, _F_VALID_DIMENSIONS, _F_VALID_NAME, _F_VALID_VELOCITY,
    _STATIONARY_STATUS, KNOT_MPS, NAV_AT_ANCHOR, STATUS_DRIFT_M, TWO_PI, _fill_velocity, _Kin, _text,
    ais_timing,
)
from service.tracktable.manoeuvre import manoeuvre_growth_mps, updated_history


class AisIngestMixin:
    """AIS (NMEA and AIS_VESSEL) reports into :class:`service.tracks.TrackTable`."""

    MOTION_DT_S = (2.0, 60.0)
    """Two positions this far apart (s) give the motion of a vessel that reports no SOG/COG: at
    least the shortest AIS reporting interval (ITU-R M.1371 Table 1, 2 s), at most the AIS
    ``max_age_s`` default (60 s)."""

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
        if sog_mps is not None and math.isfinite(sog_mps) and sog_mps > self.max_target_speed_mps:
            # refused whole: an implausible report's names and dimensions are not believed either
            self._count("implausible_speed")
            return False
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
        extra = growth = 0.0
        stationary = at_rest = False
        e = self._entries[key]
        if nav_status in _STATIONARY_STATUS and ne is not None:
            swing = self.anchor_swing_m if nav_status == NAV_AT_ANCHOR else 0.0
            if e.anchor is None:
                e.anchor = ne
            moved = math.hypot(ne[0] - e.anchor[0], ne[1] - e.anchor[1])
            if moved <= swing + STATUS_DRIFT_M:
                self._count("status_stationary")
                speed, extra, at_rest = 0.0, swing, True     # a stationary obstacle with its swing circle
                stationary = sog is None or sog <= 3.0 * KNOT_MPS
            else:
                self._count("status_contradicted")   # it left its swing circle: it is moving
                e.anchor = ne
        else:
            e.anchor = None
        uncertain = not known or sog is None
        if uncertain:
            self._count("uncertain_motion")
            # not extrapolated from a stale value: moving as its last two positions say, else held;
            # either way its region grows from the report time
            speed = 0.0
            if not at_rest:
                est = self._motion_from_positions(e.kin.get(source), ne, report_s)
                if est is not None:
                    speed, course, known = est[0], est[1], True
                else:   # held: it may be anywhere it can reach, at its SOG or else the speed ceiling
                    growth = self.max_target_speed_mps if sog is None else sog
        stale_s = grace_s = None
        if self.stale_by_class and not uncertain:
            # a vessel that reports every 30 s / 3 min (class B, at anchor) is not lost after 60 s
            lost_s, interval_s = ais_timing(e.ais_class, stationary, sog)
            if lost_s > self.stale_after_s[source]:
                stale_s, grace_s = lost_s, max(self.uncertainty_grace_s, interval_s)
        # a vessel altering course or speed (her recent reports say so) may go on: her region grows
        # from the report time (service.tracktable.manoeuvre)
        pk = e.kin.get(source)
        history: tuple = ()
        if pk is not None:
            history = pk.history if (pk.uncertain or not pk.course_known) else updated_history(
                pk.history, pk.report_s, pk.course_rad, pk.speed_mps, float(report_s))
        manoeuvre = 0.0
        if not uncertain and not at_rest:
            manoeuvre = manoeuvre_growth_mps(history, float(report_s), course, speed, self.manoeuvre_turn_rad)
            if manoeuvre > 0.0:
                self._count("manoeuvring")
        return _Kin(source, float(report_s), float(lat), float(lon), None, None, course, speed, hdg,
                    True, known, None, extra, uncertain, (lat, lon, sog, cog, hdg, nav_status), stale_s, grace_s,
                    growth, history, manoeuvre)

    def _motion_from_positions(self, prev: _Kin | None, ne, report_s: float) -> tuple[float, float] | None:
        """(speed, course) of a vessel whose report gives no usable SOG/COG, from its previous
        report of the same source (``MOTION_DT_S`` apart): the mean velocity between the two
        positions (antenna to antenna), as a radar or chart plotter tracks a target from its
        plots.  ``None`` (held where reported) without such a report, or when that speed is above
        ``max_target_speed_mps`` (counted ``motion_implausible``)."""
        if prev is None or ne is None or prev.lat_deg is None or prev.lon_deg is None:
            return None
        dt = report_s - prev.report_s
        if not (self.MOTION_DT_S[0] <= dt <= self.MOTION_DT_S[1]):
            return None
        n0, e0 = self._frame.to_ned(prev.lat_deg, prev.lon_deg)
        vn, ve = (ne[0] - n0) / dt, (ne[1] - e0) / dt
        speed = math.hypot(vn, ve)
        if speed > self.max_target_speed_mps:
            self._count("motion_implausible")
            return None
        self._count("motion_from_positions")
        return speed, math.atan2(ve, vn) % TWO_PI
