"""Target vessels of the plant (pure, kinematic).

Targets are *kinematic* (no hull dynamics): each has a commanded course and speed and moves towards
them with a bounded turn rate (``turn_rate_max_dps``, default 3 deg/s) and a bounded acceleration
(``accel_mps2``, default 0.2 m/s^2), then advances its position with its velocity over ground.
That is enough for AIS-visible traffic and keeps 20 targets cheap.

Behaviours (``TargetConfig.behaviour``):

* ``"constant"`` - constant course and speed (straight line).
* ``"route"`` - steers to its waypoints in order (acceptance radius ``max(2 L, 10 m)``); after the last
  one it keeps its last course (or starts again at the first if ``loop = true``).
* ``manoeuvres`` (any target without a route): at ``at_s`` of sim time the base course turns by
  ``course_change_deg`` and/or the commanded speed becomes ``speed_mps`` - a target that gives way by
  itself, turns the wrong way or stops mid-encounter.
* ``"colregs"`` - a constant-velocity or route vessel that *itself* keeps clear of the own ship with
  a simple give-way logic (own implementation, the plant never imports the service): when the CPA
  with the own ship is closer than ``give_way_dcpa_m`` within ``give_way_tcpa_s`` it classifies the
  encounter from its own point of view and, when the rules make it the give-way vessel -
  head-on (COLREGS Rule 14), own ship crossing from its starboard side (Rule 15), or it is overtaking
  (Rule 13) - alters ``give_way_turn_deg`` (35 deg) to starboard (Rule 16: early and substantial).
  It stands on (Rule 17) when the own ship crosses from its port side or overtakes it.  It resumes
  its base course / route once the CPA has passed and the range opens.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.dynamics import wrap_pi
from sim.scenario import TargetConfig

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, slots=True)
class TargetState:
    """Ground truth of one target vessel (compass course, local NED metres)."""

    name: str
    mmsi: int
    north_m: float
    east_m: float
    course_rad: float
    speed_mps: float
    heading_rad: float
    length_m: float
    beam_m: float
    ais_class: str
    callsign: str = ""
    ship_type: int = 70
    nav_status: int = 0
    turn_rate_rps: float = 0.0
    giving_way: bool = False

    @property
    def velocity_ned_mps(self) -> tuple[float, float]:
        return (self.speed_mps * math.cos(self.course_rad), self.speed_mps * math.sin(self.course_rad))


def cpa(pn: float, pe: float, vn: float, ve: float) -> tuple[float, float]:
    """(tcpa_s, dcpa_m) for relative position p (other minus self) and relative velocity v."""
    v2 = vn * vn + ve * ve
    if v2 < 1e-12:
        return 0.0, math.hypot(pn, pe)
    t = -(pn * vn + pe * ve) / v2
    return t, math.hypot(pn + vn * t, pe + ve * t)


class TrafficVessel:
    """One kinematic target (mutable); :meth:`state` gives a frozen snapshot."""

    give_way_dcpa_m = 150.0
    give_way_tcpa_s = 240.0
    give_way_turn_deg = 35.0
    colregs_period_s = 1.0

    def __init__(self, cfg: TargetConfig) -> None:
        self.cfg = cfg
        self.north_m = cfg.north_m
        self.east_m = cfg.east_m
        self.course_rad = math.radians(cfg.course_deg)
        self.speed_mps = cfg.speed_mps
        self.base_course_rad = self.course_rad
        self.cmd_course_rad = self.course_rad
        self.cmd_speed_mps = cfg.speed_mps
        self.turn_rate_rps = 0.0
        self.wp_index = 0
        self.route_done = False
        self.giving_way = False
        self._rmax = math.radians(cfg.turn_rate_max_dps)
        self._acc = cfg.accel_mps2
        self._accept_m = max(2.0 * cfg.length_m, 10.0)
        self._has_route = bool(cfg.waypoints)
        self._is_colregs = cfg.behaviour == "colregs"
        self._colregs_clock_s = 0.0
        self._vn: float | None = None
        self._ve = 0.0
        self._t_s = 0.0
        self._manoeuvres = sorted(cfg.manoeuvres, key=lambda m: m.at_s)

    # -- guidance
    def _route_course(self) -> float | None:
        wps = self.cfg.waypoints
        if not wps or self.route_done:
            return None
        for _ in range(len(wps) + 1):
            wp = wps[self.wp_index]
            d = math.hypot(wp.north_m - self.north_m, wp.east_m - self.east_m)
            if d > self._accept_m:
                return math.atan2(wp.east_m - self.east_m, wp.north_m - self.north_m) % TWO_PI
            if self.wp_index + 1 < len(wps):
                self.wp_index += 1
            elif self.cfg.loop:
                self.wp_index = 0
            else:
                self.route_done = True
                return None
        return None

    def _colregs(self, own: tuple[float, float, float, float] | None) -> None:
        if own is None:
            self.giving_way = False
            return
        on, oe, ocourse, ospeed = own
        pn, pe = on - self.north_m, oe - self.east_m
        vn = ospeed * math.cos(ocourse) - self.speed_mps * math.cos(self.course_rad)
        ve = ospeed * math.sin(ocourse) - self.speed_mps * math.sin(self.course_rad)
        tcpa, dcpa = cpa(pn, pe, vn, ve)
        if self.giving_way:
            # resume once past CPA with the range opening
            if tcpa <= 0.0:
                self.giving_way = False
            return
        if not (0.0 < tcpa < self.give_way_tcpa_s and dcpa < self.give_way_dcpa_m):
            return
        rel_brg = wrap_pi(math.atan2(pe, pn) - self.base_course_rad)       # own ship seen from here
        aspect = wrap_pi(math.atan2(-pe, -pn) - ocourse)                     # this vessel seen from own
        heading_diff = abs(wrap_pi(ocourse - self.base_course_rad))
        head_on = abs(rel_brg) < math.radians(10.0) and heading_diff > math.radians(165.0)   # Rule 14
        overtaking = abs(aspect) > math.radians(112.5) and self.speed_mps > ospeed           # Rule 13
        crossing_stbd = 0.0 < rel_brg < math.radians(112.5)                                  # Rule 15
        if head_on or overtaking or crossing_stbd:
            self.giving_way = True

    def step(self, dt_s: float, own: tuple[float, float, float, float] | None = None) -> None:
        """Advance by ``dt_s``; ``own`` = (north_m, east_m, course_rad, speed_mps) of the own ship.

        The give-way logic is evaluated once per ``colregs_period_s`` (1 s) of sim time."""
        self._t_s += dt_s
        while self._manoeuvres and self._manoeuvres[0].at_s <= self._t_s + 1e-9:
            m = self._manoeuvres.pop(0)
            self.base_course_rad = (self.base_course_rad + math.radians(m.course_change_deg)) % TWO_PI
            if m.speed_mps is not None:
                self.cmd_speed_mps = m.speed_mps
        if self._has_route and not self.route_done:
            rc = self._route_course()
            if rc is not None:
                self.base_course_rad = rc
        if self._is_colregs:
            self._colregs_clock_s -= dt_s
            if self._colregs_clock_s <= 0.0:
                self._colregs_clock_s += self.colregs_period_s
                self._colregs(own)
        cmd = self.base_course_rad
        if self.giving_way:
            cmd = (cmd + math.radians(self.give_way_turn_deg)) % TWO_PI
        self.cmd_course_rad = cmd
        if cmd != self.course_rad or self.cmd_speed_mps != self.speed_mps or self._vn is None:
            err = wrap_pi(cmd - self.course_rad)
            lim = self._rmax * dt_s
            dpsi = -lim if err < -lim else (lim if err > lim else err)
            self.turn_rate_rps = dpsi / dt_s if dt_s > 0 else 0.0
            self.course_rad = cmd if dpsi == err else (self.course_rad + dpsi) % TWO_PI
            dv = self.cmd_speed_mps - self.speed_mps
            alim = self._acc * dt_s
            self.speed_mps = self.cmd_speed_mps if abs(dv) <= alim else self.speed_mps + math.copysign(alim, dv)
            self._vn = self.speed_mps * math.cos(self.course_rad)
            self._ve = self.speed_mps * math.sin(self.course_rad)
        else:
            self.turn_rate_rps = 0.0
        self.north_m += self._vn * dt_s
        self.east_m += self._ve * dt_s

    def state(self) -> TargetState:
        c = self.cfg
        return TargetState(c.name, c.mmsi, self.north_m, self.east_m, self.course_rad, self.speed_mps,
                           self.course_rad, c.length_m, c.beam_m, c.ais_class, c.callsign, c.ship_type,
                           c.nav_status, self.turn_rate_rps, self.giving_way)


class Traffic:
    """All targets of a scenario."""

    def __init__(self, targets: list[TargetConfig] | tuple[TargetConfig, ...]) -> None:
        self.vessels = [TrafficVessel(t) for t in targets]

    def step(self, dt_s: float, own: tuple[float, float, float, float] | None = None) -> None:
        for v in self.vessels:
            v.step(dt_s, own)

    def states(self) -> list[TargetState]:
        return [v.state() for v in self.vessels]
