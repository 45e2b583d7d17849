"""Own-ship state from MAVLink telemetry, in the local NED frame, dead-reckoned to decision time.

Inputs (ArduPilot sends them when asked with MAV_CMD_SET_MESSAGE_INTERVAL):

* GLOBAL_POSITION_INT: ``lat``/``lon`` (degE7), ``vx``/``vy`` (cm/s, north/east = NED), ``hdg`` (cdeg,
  UINT16_MAX = unknown), ``time_boot_ms``.  Position and the velocity over ground.
* ATTITUDE: ``yaw`` (rad, NED: 0 = north, clockwise positive, in [-pi, pi]).  Hull heading.
* VFR_HUD: ``groundspeed`` (m/s), ``heading`` (deg).  Fallback for speed/heading.
* HOME_POSITION: ``latitude``/``longitude`` (degE7): the frame origin if nothing is configured.

Course over ground (from vx/vy) and heading (from ATTITUDE yaw, else ``hdg``, else VFR_HUD) are kept
apart: the decision core works on the velocity over ground (``OwnShip.course_rad``); the heading is
informational.  Below ``cog_min_speed_mps`` the COG of a GNSS velocity is noise, so the heading stands
in for the course (the velocity is then ~0 anyway).

Frame origin: configured (``vessel.origin_*``) > HOME_POSITION (if it arrives before the first fix)
> the first fix.  Once set it never moves (tracks live in the same frame).

Dead reckoning to decision time ``t_s`` (continuous autopilot time, :mod:`service.clock`):
``north(t) = north_fix + v_n * (t - t_fix)``, ``east(t) = east_fix + v_e * (t - t_fix)`` (constant
velocity over ground over the short interval since the fix - the same steady-motion assumption the
paper's velocity-obstacle model makes in §3.1 (Eq 1-2 relate constant velocities; ``dv_O = dβ = 0``
before Eq 6)), bounded by ``max_dr_s`` after which the fix is stale and no own ship is produced.

Plausibility gate (issue 10, finding 6): a fix faster than ``max_speed_mps``, or whose position or
velocity departs from the prediction of the last good fix by more than the hull can manage
(``|p - (p0 + v0 dt)| > noise_m + 0.5 max_accel dt^2 + vel_noise dt``, ``|v - v0| > max_accel dt +
vel_noise``) is rejected and counted by reason; the last good fix is held (dead-reckoned) for the
bounded coast ``max_dr_s``, after which there is no own ship (the service stops commanding and says
so).  ``reacquire_fixes`` consecutive rejected fixes that agree with one another are taken as the new
truth (a real GNSS re-acquisition), counted ``reacquired``; after the coast (or a gap in the fixes
longer than it) that is the only way back.

Pure: messages (or their fields) in, values out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from protocols.geo import LocalFrame, e7_to_deg
from service.decision._fastinit import fast_frozen_init
from service.decision.types import OwnShip

TWO_PI = 2.0 * math.pi
UINT16_MAX = 65535


def compass_from_ned_velocity(v_north_mps: float, v_east_mps: float) -> float:
    """Course over ground, compass radians in [0, 2 pi), of a NED velocity (clockwise from north)."""
    return math.atan2(v_east_mps, v_north_mps) % TWO_PI


def wrap_compass(angle_rad: float) -> float:
    return angle_rad % TWO_PI


@dataclass
class OwnShipStats:
    fixes: int = 0
    attitudes: int = 0
    vfr_huds: int = 0
    rejected: int = 0      # invalid positions / non-finite values
    resets: int = 0
    rejected_speed: int = 0        # faster than max_speed_mps
    rejected_innovation: int = 0   # a jump the hull cannot make (position or velocity)
    reacquired: int = 0            # consistent rejected fixes taken as the new truth

    def rejections(self) -> dict[str, int]:
        return {"invalid": self.rejected, "speed": self.rejected_speed,
                "innovation": self.rejected_innovation}


@fast_frozen_init          # (one per position report: service.decision._fastinit's __init__, the same objects)
@dataclass(frozen=True, slots=True)
class Fix:
    t_s: float
    lat_deg: float
    lon_deg: float
    north_m: float
    east_m: float
    v_north_mps: float
    v_east_mps: float


class OwnShipEstimator:
    """Keeps the latest own-ship telemetry and produces :class:`OwnShip` at decision time."""

    def __init__(self, length_m: float = 8.0, beam_m: float = 3.0, *,
                 origin: tuple[float, float] | None = None, cog_min_speed_mps: float = 0.3,
                 max_dr_s: float = 5.0, max_speed_mps: float = 20.0, max_accel_mps2: float = 2.0,
                 noise_m: float = 15.0, vel_noise_mps: float = 1.0, reacquire_fixes: int = 5) -> None:
        self.length_m = float(length_m)
        self.beam_m = float(beam_m)
        self.cog_min_speed_mps = float(cog_min_speed_mps)
        self.max_dr_s = float(max_dr_s)
        self.max_speed_mps = float(max_speed_mps)
        self.max_accel_mps2 = float(max_accel_mps2)
        self.noise_m = float(noise_m)
        self.vel_noise_mps = float(vel_noise_mps)
        self.reacquire_fixes = int(reacquire_fixes)
        self._candidates: list[Fix] = []
        self.frame: LocalFrame | None = LocalFrame(*origin) if origin is not None else None
        self.origin_source = "config" if origin is not None else ""
        self.fix: Fix | None = None
        self.yaw_rad: float | None = None         # compass heading from ATTITUDE
        self.hdg_rad: float | None = None         # compass heading from GLOBAL_POSITION_INT.hdg
        self.vfr_heading_rad: float | None = None
        self.vfr_groundspeed_mps: float | None = None
        self.stats = OwnShipStats()

    # -- inputs -----------------------------------------------------------------------------------
    def on_home(self, lat_e7: int, lon_e7: int) -> None:
        """HOME_POSITION: becomes the origin if none is set yet (before the first fix)."""
        if self.frame is not None:
            return
        lat, lon = e7_to_deg(lat_e7), e7_to_deg(lon_e7)
        if _valid_latlon(lat, lon):
            self.frame = LocalFrame(lat, lon)
            self.origin_source = "home"

    def on_global_position(self, t_s: float, lat_e7: int, lon_e7: int, vx_cms: int, vy_cms: int,
                           hdg_cdeg: int = UINT16_MAX) -> bool:
        """GLOBAL_POSITION_INT at continuous autopilot time ``t_s``.  Returns False if rejected."""
        lat, lon = e7_to_deg(lat_e7), e7_to_deg(lon_e7)
        v_n, v_e = vx_cms / 100.0, vy_cms / 100.0
        if not _valid_latlon(lat, lon) or (lat == 0.0 and lon == 0.0) or not (
                math.isfinite(v_n) and math.isfinite(v_e)):
            self.stats.rejected += 1
            return False
        if math.hypot(v_n, v_e) > self.max_speed_mps:
            self.stats.rejected_speed += 1
            return False
        if self.frame is None:
            self.frame = LocalFrame(lat, lon)
            self.origin_source = "first_fix"
        n, e = self.frame.to_ned(lat, lon)
        new = Fix(t_s, lat, lon, n, e, v_n, v_e)
        # after the bounded coast the last good fix predicts nothing: only consistent fixes re-acquire
        if self.fix is not None and (t_s - self.fix.t_s > self.max_dr_s or not self._consistent(self.fix, new)):
            self.stats.rejected_innovation += 1
            if self._candidates and not self._consistent(self._candidates[-1], new):
                self._candidates.clear()
            self._candidates.append(new)
            if len(self._candidates) < self.reacquire_fixes:
                return False
            self.stats.reacquired += 1     # they agree with one another: the new truth
        self._candidates.clear()
        self.fix = new
        if hdg_cdeg is not None and 0 <= hdg_cdeg < 36000:
            self.hdg_rad = math.radians(hdg_cdeg / 100.0)
        self.stats.fixes += 1
        return True

    def _consistent(self, a: Fix, b: Fix) -> bool:
        """Could the hull get from fix ``a`` to fix ``b``?  (position and velocity innovation)"""
        dt = abs(b.t_s - a.t_s)
        dn = b.north_m - (a.north_m + a.v_north_mps * (b.t_s - a.t_s))
        de = b.east_m - (a.east_m + a.v_east_mps * (b.t_s - a.t_s))
        if math.hypot(dn, de) > self.noise_m + 0.5 * self.max_accel_mps2 * dt * dt + self.vel_noise_mps * dt:
            return False
        dv = math.hypot(b.v_north_mps - a.v_north_mps, b.v_east_mps - a.v_east_mps)
        return dv <= self.max_accel_mps2 * dt + self.vel_noise_mps

    @property
    def coasting(self) -> bool:
        """The latest fixes were rejected: the state is the last good fix, dead-reckoned."""
        return bool(self._candidates)

    def on_attitude(self, yaw_rad: float) -> None:
        """ATTITUDE.yaw (NED, clockwise from north, [-pi, pi]) -> compass heading."""
        if yaw_rad is None or not math.isfinite(yaw_rad):
            self.stats.rejected += 1
            return
        self.yaw_rad = wrap_compass(yaw_rad)
        self.stats.attitudes += 1

    def on_vfr_hud(self, groundspeed_mps: float, heading_deg: float) -> None:
        if groundspeed_mps is not None and math.isfinite(groundspeed_mps):
            self.vfr_groundspeed_mps = float(groundspeed_mps)
        if heading_deg is not None and math.isfinite(heading_deg):
            self.vfr_heading_rad = math.radians(heading_deg) % TWO_PI
        self.stats.vfr_huds += 1

    def handle(self, msg, t_s: float | None) -> None:
        """Dispatch a pymavlink message (GLOBAL_POSITION_INT needs the continuous time ``t_s``)."""
        mtype = msg.get_type()
        if mtype == "GLOBAL_POSITION_INT":
            if t_s is not None:
                self.on_global_position(t_s, msg.lat, msg.lon, msg.vx, msg.vy, msg.hdg)
        elif mtype == "ATTITUDE":
            self.on_attitude(msg.yaw)
        elif mtype == "VFR_HUD":
            self.on_vfr_hud(msg.groundspeed, msg.heading)
        elif mtype == "HOME_POSITION":
            self.on_home(msg.latitude, msg.longitude)

    def reset(self) -> None:
        """Autopilot reboot: forget the fix (the frame origin stays)."""
        self.fix = None
        self._candidates.clear()
        self.stats.resets += 1

    # -- outputs ----------------------------------------------------------------------------------
    @property
    def heading_rad(self) -> float | None:
        for h in (self.yaw_rad, self.hdg_rad, self.vfr_heading_rad):
            if h is not None:
                return h
        return None

    def speed_course(self) -> tuple[float, float] | None:
        """(speed over ground m/s, compass course over ground rad) of the last fix."""
        if self.fix is None:
            return None
        sog = math.hypot(self.fix.v_north_mps, self.fix.v_east_mps)
        if sog >= self.cog_min_speed_mps:
            return sog, compass_from_ned_velocity(self.fix.v_north_mps, self.fix.v_east_mps)
        h = self.heading_rad
        return sog, (h if h is not None else 0.0)

    def state_at(self, t_s: float) -> OwnShip | None:
        """Own ship dead-reckoned to ``t_s``; None without a fix or when the fix is stale."""
        if self.fix is None:
            return None
        dt = t_s - self.fix.t_s
        if dt > self.max_dr_s:
            return None
        dt = max(dt, 0.0)
        sc = self.speed_course()
        assert sc is not None
        sog, cog = sc
        return OwnShip(
            north_m=self.fix.north_m + self.fix.v_north_mps * dt,
            east_m=self.fix.east_m + self.fix.v_east_mps * dt,
            course_rad=cog, speed_mps=sog, length_m=self.length_m, beam_m=self.beam_m,
            heading_rad=self.heading_rad,
        )

    def latlon_at(self, t_s: float) -> tuple[float, float] | None:
        s = self.state_at(t_s)
        if s is None or self.frame is None:
            return None
        return self.frame.to_geodetic(s.north_m, s.east_m)


def _valid_latlon(lat: float, lon: float) -> bool:
    return math.isfinite(lat) and math.isfinite(lon) and -90.0 < lat < 90.0 and -180.0 <= lon <= 180.0


__all__ = ["OwnShipEstimator", "Fix", "compass_from_ned_velocity", "wrap_compass"]
