"""The SITL plant's pure core: own ship (autopilot + controller + dynamics) and traffic, stepped.

No clocks, sockets or tasks: the runner (``sim/runner.py``) calls :meth:`Plant.step` in real time or
sped up, and the MAVLink vehicle reads :attr:`Plant.own`, :attr:`Plant.targets`,
:attr:`Plant.autopilot` and :meth:`Plant.ais_due`.

``Plant(scenario, *, step_s=0.05, rng=None, vessel=None, gains=None, autopilot_params=None,
ais_noise_m=0.0, ais_drop_prob=0.0)``

* ``scenario`` is a :class:`sim.scenario.Scenario` or a path / bare name for ``load_scenario``.
* ``step(dt_s)`` advances by ``dt_s`` in fixed RK4 steps of ``step_s`` (a remainder smaller than a
  step is carried to the next call, so time never drifts).  Per step: ``Autopilot.update`` ->
  ``TrackingController.update`` -> actuator limits -> ``rk4_step`` (Eq 25) -> traffic.
* ``t_s`` sim time (s, from 0);  ``frame`` the scenario's :class:`protocols.geo.LocalFrame`.
* ``own`` -> :class:`OwnState` (north_m, east_m, heading_rad, cog_rad, sog_mps, u, v, r, lat_deg,
  lon_deg, tau_u_n, tau_r_nm, ...).  ``targets`` -> list of :class:`sim.traffic.TargetState`.
* ``throttle_pct`` throttle magnitude 0..100 % (for VFR_HUD); ``throttle_signed_pct`` -100..100.
* ``ais_due(now_s=None)`` -> :class:`sim.ais_encode.AisReport` list due now (ITU-R intervals).
* ``mission_items()`` builds the scenario's mission (seq 0 = HOME at the start position).

The scenario's own-ship block sets the start pose and speed (surge ``u = speed_mps``), the autopilot's
``CRUISE_SPEED`` (= ``cruise_speed_mps``) and ``WP_RADIUS``, the mission, the arming state and the
mode; ``[environment]`` an optional constant current (``speed_mps`` is then through the water).
The hull is the Telemetron proxy (:mod:`sim.vessel_telemetron`) unless ``vessel`` is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from protocols.geo import LocalFrame, deg_to_e7
from sim.ais_encode import AisReport, AisSchedule
from sim.autopilot import MAV_CMD_NAV_WAYPOINT, Autopilot, MissionItem
from sim.controller import ControllerGains, TrackingController
from sim.dynamics import DEFAULT_STEP_S, VesselParams, VesselState, rk4_step
from sim.scenario import Scenario, load_scenario
from sim.traffic import TargetState, Traffic
from sim.vessel_telemetron import TELEMETRON


@dataclass(frozen=True, slots=True)
class OwnState:
    """Snapshot of the own ship (ground truth)."""

    t_s: float
    north_m: float
    east_m: float
    heading_rad: float
    cog_rad: float
    sog_mps: float
    u_mps: float
    v_mps: float
    r_rps: float
    lat_deg: float
    lon_deg: float
    tau_u_n: float
    tau_r_nm: float
    length_m: float
    beam_m: float

    # short aliases (u, v, r as in Eq 25)
    @property
    def u(self) -> float:
        return self.u_mps

    @property
    def v(self) -> float:
        return self.v_mps

    @property
    def r(self) -> float:
        return self.r_rps

    @property
    def velocity_ned_mps(self) -> tuple[float, float]:
        return (self.sog_mps * math.cos(self.cog_rad), self.sog_mps * math.sin(self.cog_rad))


class Plant:
    """Deterministic in-process plant.  See the module docstring."""

    def __init__(self, scenario: Scenario | str | Path, *, step_s: float = DEFAULT_STEP_S,
                 rng: np.random.Generator | None = None, vessel: VesselParams | None = None,
                 gains: ControllerGains | None = None, autopilot_params: dict[str, float] | None = None,
                 ais_noise_m: float = 0.0, ais_drop_prob: float = 0.0) -> None:
        if isinstance(scenario, (str, Path)):
            scenario = load_scenario(scenario)
        if not (0.0 < step_s <= 0.5):
            raise ValueError("step_s must be in (0, 0.5] s")
        self.scenario = scenario
        self.frame: LocalFrame = scenario.frame
        self.step_s = float(step_s)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.vessel = vessel or TELEMETRON
        own = scenario.own_ship
        self.length_m = own.length_m
        self.beam_m = own.beam_m
        cn, ce = scenario.environment.current_ned_mps
        self.state = VesselState(own.north_m, own.east_m, math.radians(own.course_deg) % (2 * math.pi),
                                 min(own.speed_mps, self.vessel.speed_max_mps), 0.0, 0.0, cn, ce)
        self.controller = TrackingController(self.vessel, gains)
        # keep the initial speed: start the surge force at the level that holds it
        u0 = self.state.u_mps
        self.controller.tau_u_n = min(self.vessel.tau_u_max_n,
                                      (self.vessel.d11_ns_per_m + self.vessel.d11q_ns2_per_m2 * u0) * u0)
        params = {"CRUISE_SPEED": own.cruise_speed_mps, "WP_RADIUS": own.wp_radius_m,
                  "SPEED_MAX": self.vessel.speed_max_mps}
        if autopilot_params:
            params.update(autopilot_params)
        self.autopilot = Autopilot(params)
        self.t_s = 0.0
        self._carry_s = 0.0
        self.autopilot.update(0.0, self.state)
        self.autopilot.set_home(own.north_m, own.east_m)
        if own.waypoints:
            self.autopilot.set_mission(self.mission_items())
        if own.armed:
            self.autopilot.arm(True)
        self.autopilot.set_mode(own.mode)
        self.traffic = Traffic(scenario.targets)
        self.ais = AisSchedule(self.frame, rng=self.rng, noise_m=ais_noise_m, drop_prob=ais_drop_prob)
        self.steps = 0

    # ---------------------------------------------------------------- mission
    def mission_items(self) -> list[MissionItem]:
        """HOME (seq 0, the start position) + the scenario's waypoints as NAV_WAYPOINT items."""
        own = self.scenario.own_ship
        pts = [(own.north_m, own.east_m)] + [(w.north_m, w.east_m) for w in own.waypoints]
        items = []
        for seq, (n, e) in enumerate(pts):
            lat, lon = self.frame.to_geodetic(n, e)
            items.append(MissionItem(seq=seq, command=MAV_CMD_NAV_WAYPOINT, north_m=n, east_m=e, frame=0 if seq == 0 else 3,
                                     x=deg_to_e7(lat), y=deg_to_e7(lon), z=0.0, autocontinue=1,
                                     current=1 if seq == 0 else 0))
        return items

    # ---------------------------------------------------------------- stepping
    def _one_step(self, h: float) -> None:
        s = self.state
        sp = self.autopilot.update(self.t_s, s)
        out = self.controller.update(s, sp, h)
        rk4_step(self.vessel, s, out.tau_u_n, out.tau_r_nm, h)
        self.traffic.step(h, (s.north_m, s.east_m, s.cog_rad, s.sog_mps))
        self.steps += 1
        self.t_s = self.steps * self.step_s

    def step(self, dt_s: float) -> None:
        """Advance the plant by ``dt_s`` seconds (in whole steps of ``step_s``; the rest is carried)."""
        if dt_s == self.step_s and self._carry_s == 0.0:
            # one whole step and nothing carried (every lockstep step): what the general path computes
            # (carry dt_s, n = floor(1.0 + 1e-9) = 1, carry dt_s - dt_s = 0.0), without its arithmetic
            self._one_step(self.step_s)
            return
        if not (dt_s >= 0.0) or not math.isfinite(dt_s):
            raise ValueError("dt_s must be a finite, non-negative number of seconds")
        self._carry_s += dt_s
        n = int(math.floor(self._carry_s / self.step_s + 1e-9))
        self._carry_s -= n * self.step_s
        if self._carry_s < 0.0:
            self._carry_s = 0.0
        for _ in range(n):
            self._one_step(self.step_s)

    def run_until(self, t_s: float) -> None:
        """Step until ``t_s`` (convenience for tests and batch runs)."""
        if t_s > self.t_s:
            self.step(t_s - self.t_s)

    # ---------------------------------------------------------------- views
    @property
    def own(self) -> OwnState:
        s = self.state
        lat, lon = self.frame.to_geodetic(s.north_m, s.east_m)
        return OwnState(self.t_s, s.north_m, s.east_m, s.heading_rad, s.cog_rad, s.sog_mps, s.u_mps,
                        s.v_mps, s.r_rps, lat, lon, self.controller.tau_u_n, self.controller.tau_r_nm,
                        self.length_m, self.beam_m)

    @property
    def targets(self) -> list[TargetState]:
        return self.traffic.states()

    @property
    def throttle_signed_pct(self) -> float:
        """Applied surge force in percent of its limit: +100 = full ahead, -100 = full astern."""
        tu = self.controller.tau_u_n
        if tu >= 0.0:
            return 100.0 * tu / self.vessel.tau_u_max_n
        return -100.0 * tu / self.vessel.tau_u_min_n

    @property
    def throttle_pct(self) -> float:
        """Throttle magnitude 0..100 % (as Rover reports it in VFR_HUD: ahead or astern)."""
        return abs(self.throttle_signed_pct)

    def geodetic(self, north_m: float, east_m: float) -> tuple[float, float]:
        return self.frame.to_geodetic(north_m, east_m)

    def ais_due(self, now_s: float | None = None) -> list[AisReport]:
        """AIS reports due at ``now_s`` (default: the plant's time) for the current target states."""
        t = self.t_s if now_s is None else now_s
        if t + 1e-9 < self.ais.next_due_s and self.ais.station_count == len(self.traffic.vessels):
            return []  # nothing due: skip building the target snapshots
        return self.ais.due(t, self.targets)
