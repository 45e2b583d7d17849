"""The autopilot's tracking controller (pure): Fan et al. 2021 Sec 5.3, Eqs 26-33.

Input each step: the vessel state and a :class:`Setpoint` from :mod:`sim.autopilot` (a desired
course and speed over ground, or a stop).  Output: the surge force ``tau_u`` and the yaw moment
``tau_r`` actually applied (after saturation and slew limits).

Laws implemented
----------------
* Desired trajectory ``x_d(t)``: a point that advances at the commanded velocity
  ``x_d_dot = U_d (cos chi_d, sin chi_d)`` (NED).  In *tracking* mode (GUIDED velocity targets) it
  starts at the vessel's position when the command changes (``Setpoint.ref_id``) and is integrated
  thereafter, so the along-track lag is removed (and the cross-track offset too, in proportion to
  ``cross_track_weight``, see below); in *velocity* mode (AUTO/RTL line-of-sight guidance, which
  already closes the cross-track loop) ``x_d`` is reset to the vessel's position every step, so
  ``x_e = 0``.  The error is capped at ``max_track_error_m`` by dragging ``x_d`` (no unbounded lead
  after long manoeuvres).
* Position error ``x_e = x - x_d``, ``y_e = y - y_d`` (Eq 26, 27).
* Virtual control laws (Eq 28): ``[alpha_u, alpha_v] = R(psi)^-1 (x_d_dot - kappa e / Lambda)`` with
  ``Lambda = sqrt(x_e^2 + y_e^2 + nabla)``; the Lyapunov argument of Eqs 29-32 gives ``e -> 0``
  when ``(u, v) -> (alpha_u, alpha_v)``.
* PID of Eq 33 on ``Gamma = [u - alpha_u, v - alpha_v]`` with the paper's gains (Kp = diag(1e3, 1e3),
  Ki = diag(0.3e3, 0.3e3), Kd = diag(20, 20)).  The paper writes ``u = Kp Gamma + ...``; as a force
  that must *oppose* the velocity error we apply ``tau = -(Kp Gamma + Ki int Gamma + Kd dGamma/dt)``.

Mapping to the underactuated hull (documented design choice)
------------------------------------------------------------
Eq 33 yields a surge force and a sway "force", but the hull of Eq 25 has no sway actuator.

* ``tau_u`` is the surge channel of Eq 33, on ``alpha_u`` floored at 0 (the boat never tracks astern;
  with a large heading error it slows, turns, then speeds up again, as ArduPilot boats do).
  Integrator anti-windup: the integral is frozen while the output is saturated against it or while
  the surge error exceeds ``integral_band_mps`` (integral separation), and bounded to
  ``integral_limit_frac`` of the thrust limit; the model damping feed-forward
  ``(d11 + d11q |alpha_u|) alpha_u`` (an addition to Eq 33, ``damping_feedforward``) carries the
  steady-state force, so the integral only trims model error.
* The sway channel is *realised through heading*: the virtual velocity vector
  ``w = x_d_dot - kappa e / Lambda`` (the argument of Eq 28) defines the desired heading
  ``psi_d = atan2(w_E, w_N)``; steering it to ``psi_d`` rotates the sway error into surge.  The Eq 33
  sway output is still computed and reported (``ControlOutput.tau_v_virtual_n``) for logging.
* Heading loop: ``r_d = sat(k_psi * wrap(psi_d - psi), r_max)``, then a feedback-linearising yaw
  law on Eq 25 row 6: ``tau_r = m33 k_r (r_d - r) + (d33 + d33q|r|) r - (m11 - m22) u v``.
* ``cross_track_weight`` (default 0) scales the cross-track component of ``e`` inside Eq 28 (1 =
  the paper's law as printed).  With weight 1 and nabla = 1 the cross-track loop is as stiff as a
  5 m line-of-sight lookahead at 5 m/s; realised through the heading loop of this hull it limit-
  cycles at about +-8 deg of course around the line (measured), so by default GUIDED tracks the
  along-track position only and the commanded course is held (the service re-plans from where the
  boat is - the paper's own Fig 7 argument).
* During large heading errors the surge reference is ``|w| sat(cos(psi_e) + 0.5, 0.2, 1)`` instead
  of the projection ``alpha_u`` (the boat keeps way on through a turn instead of braking).
* Stop: ``U_d = 0`` with no course -> ``alpha = 0``, heading held (``r_d = 0``).
* Thrust disabled (disarmed / MANUAL): ``tau = 0`` (still slew limited), integrators reset.
* With an ocean current (``VesselState.current_*``) the velocities in ``Gamma`` are over ground
  (GNSS), and the heading loop still steers the hull to ``psi_d`` without crab compensation: in
  GUIDED a cross current then offsets the course over ground (as Rover's GUIDED heading steering
  does); AUTO's line-of-sight guidance removes it through the cross-track error.

Stated step-response performance (Telemetron proxy, h = 0.05 s; tested in
``tests/sim/test_sim_controller.py``): speed 0 -> 5 m/s within 0.25 m/s in 30 s; course change of
90 deg at 5 m/s within 3 deg of the new course in 30 s; reversal within 3 deg in 45 s.  Measured:
14 s / 11 s / 17 s respectively (see docs/plant.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from sim.dynamics import VesselParams, VesselState, apply_actuator_limits, wrap_pi


class Setpoint(NamedTuple):
    """What the autopilot asks of the controller (unpacks as ``(course_rad, speed_mps, ...)``)."""

    course_rad: float | None      # desired course over ground (compass); None = hold heading
    speed_mps: float              # desired speed over ground (>= 0)
    yaw_rate_rps: float | None = None   # GUIDED turn-rate target (overrides the course loop)
    thrust_enabled: bool = True   # False: no thrust (disarmed, MANUAL)
    track: bool = False           # True: integrate x_d and track position (GUIDED); False: velocity
    ref_id: int = 0               # changes whenever a new tracking reference starts


@dataclass(frozen=True, slots=True)
class ControllerGains:
    """Gains.  Defaults: the paper's (Sec 6.2) for Eq 28/33, plus the heading loop (our choice)."""

    kappa_mps: float = 1.0            # Eq 28 kappa
    nabla_m2: float = 1.0             # Eq 28 nabla
    kp_u: float = 1.0e3               # Eq 33 Kp = diag(kp_u, kp_v)
    kp_v: float = 1.0e3
    ki_u: float = 0.3e3               # Eq 33 Ki
    ki_v: float = 0.3e3
    kd_u: float = 20.0                # Eq 33 Kd
    kd_v: float = 20.0
    k_psi_per_s: float = 0.6          # heading error -> yaw rate reference
    k_r_per_s: float = 1.5            # yaw-rate loop bandwidth
    max_track_error_m: float = 25.0   # cap on |x - x_d| in tracking mode
    damping_feedforward: bool = True  # add (d11 + d11q|alpha_u|) alpha_u to tau_u (model feedforward)
    integral_band_mps: float = 0.5    # integrate the surge error only within this band (anti-windup)
    integral_limit_frac: float = 0.25 # |Ki int Gamma_u| <= this fraction of tau_u_max
    turn_speed_bias: float = 0.5      # surge ref = |w| sat(cos(psi_e) + bias, floor, 1)
    turn_speed_floor: float = 0.2
    sideslip_compensation: bool = False  # steer heading to atan2(w) - beta (off: feeds back on r)
    cross_track_weight: float = 0.0   # scale of the cross-track part of e inside Eq 28 (1 = paper)


class ControlOutput(NamedTuple):
    tau_u_n: float
    tau_r_nm: float
    tau_v_virtual_n: float
    alpha_u_mps: float
    alpha_v_mps: float
    heading_ref_rad: float
    yaw_rate_ref_rps: float
    x_d_north_m: float
    x_d_east_m: float


#: ``ControlOutput(*fields)`` without the generated ``__new__``'s frame (once per plant step)
_new_output = tuple.__new__


class TrackingController:
    """Stateful Eq 26-33 controller; call :meth:`update` once per integration step."""

    def __init__(self, params: VesselParams, gains: ControllerGains | None = None) -> None:
        self.p = params
        self.g = gains or ControllerGains()
        self.reset()

    def reset(self) -> None:
        self._int_u = 0.0
        self._int_v = 0.0
        self._prev_gu: float | None = None
        self._prev_gv: float | None = None
        self._ref_id: int | None = None
        self._xd_n = 0.0
        self._xd_e = 0.0
        self._hold_heading: float | None = None
        self.tau_u_n = 0.0
        self.tau_r_nm = 0.0
        self.last: ControlOutput | None = None

    def update(self, s: VesselState, sp: Setpoint, dt_s: float) -> ControlOutput:
        """One step.  (The hot path: the clamps are written as ``min`` / ``max`` compare, ``max(a, b)``
        = ``b if b > a else a``, ``min(a, b)`` = ``b if b < a else a`` - the same results, NaN and signed
        zeros included.)"""
        p, g = self.p, self.g
        psi = s.heading_rad
        c, sn = math.cos(psi), math.sin(psi)

        if not sp.thrust_enabled:
            self._int_u = self._int_v = 0.0
            self._prev_gu = self._prev_gv = None
            self._ref_id = None
            self._hold_heading = None
            tu, tr = apply_actuator_limits(p, 0.0, 0.0, self.tau_u_n, self.tau_r_nm, dt_s)
            self.tau_u_n, self.tau_r_nm = tu, tr
            out = ControlOutput(tu, tr, 0.0, 0.0, 0.0, psi, 0.0, s.north_m, s.east_m)
            self.last = out
            return out

        speed = sp.speed_mps if sp.speed_mps > 0.0 else 0.0          # max(0.0, speed)
        if sp.course_rad is not None and speed > 0.0:
            xdd_n = speed * math.cos(sp.course_rad)
            xdd_e = speed * math.sin(sp.course_rad)
        else:
            xdd_n = xdd_e = 0.0

        # --- desired trajectory x_d (Eq 26) ---
        if sp.track and sp.course_rad is not None:
            if self._ref_id != sp.ref_id:
                self._ref_id = sp.ref_id
                self._xd_n, self._xd_e = s.north_m, s.east_m
            else:
                self._xd_n += xdd_n * dt_s
                self._xd_e += xdd_e * dt_s
            xe = s.north_m - self._xd_n
            ye = s.east_m - self._xd_e
            emag = math.hypot(xe, ye)
            if emag > g.max_track_error_m:
                k = g.max_track_error_m / emag
                xe *= k
                ye *= k
                self._xd_n = s.north_m - xe
                self._xd_e = s.east_m - ye
            if g.cross_track_weight != 1.0 and speed > 0.0:
                # split e into along-track / cross-track of x_d_dot; scale the cross-track part
                cn, ce = xdd_n / speed, xdd_e / speed
                at = xe * cn + ye * ce
                ct = (-xe * ce + ye * cn) * g.cross_track_weight
                xe = at * cn - ct * ce
                ye = at * ce + ct * cn
        else:
            self._ref_id = None
            self._xd_n, self._xd_e = s.north_m, s.east_m
            xe = ye = 0.0

        # --- virtual control laws (Eq 28) ---
        lam = math.sqrt(xe * xe + ye * ye + g.nabla_m2)
        w_n = xdd_n - g.kappa_mps * xe / lam
        w_e = xdd_e - g.kappa_mps * ye / lam
        alpha_u = c * w_n + sn * w_e        # R(psi)^T w
        alpha_v = -sn * w_n + c * w_e
        wmag = math.hypot(w_n, w_e)
        # surge reference: alpha_u (Eq 28), but during large heading errors keep way on with
        # |w| * sat(cos(psi_e) + 0.5, surge_floor, 1) instead of braking to the projection
        if wmag > 0.0:
            cos_err = alpha_u / wmag
            sat = cos_err + g.turn_speed_bias                          # min(max(., floor), 1.0)
            sat = g.turn_speed_floor if g.turn_speed_floor > sat else sat
            alpha_u_t = wmag * (1.0 if 1.0 < sat else sat)
        else:
            alpha_u_t = 0.0

        # --- PID of Eq 33 on Gamma = [u - alpha_u, v - alpha_v] ---
        # (u, v) over ground in the body frame, as a GNSS-aided autopilot measures them: with a
        # current, the water-relative (u, v) of Eq 25 plus R(psi)^T V_c
        vcu = c * s.current_n_mps + sn * s.current_e_mps
        vcv = -sn * s.current_n_mps + c * s.current_e_mps
        gu = s.u_mps + vcu - alpha_u_t
        gv = s.v_mps + vcv - alpha_v
        dgu = 0.0 if self._prev_gu is None else (gu - self._prev_gu) / dt_s
        dgv = 0.0 if self._prev_gv is None else (gv - self._prev_gv) / dt_s
        self._prev_gu, self._prev_gv = gu, gv
        ff_u = 0.0
        if g.damping_feedforward:
            ur = alpha_u_t - vcu  # the water speed that gives alpha_u over ground
            ff_u = (p.d11_ns_per_m + p.d11q_ns2_per_m2 * abs(ur)) * ur
        tau_u_cmd = ff_u - (g.kp_u * gu + g.ki_u * self._int_u + g.kd_u * dgu)
        # conditional integration (anti-windup): integrate unless saturated in the same direction
        sat_hi = tau_u_cmd >= p.tau_u_max_n and gu < 0.0
        sat_lo = tau_u_cmd <= p.tau_u_min_n and gu > 0.0
        if not (sat_hi or sat_lo) and abs(gu) < g.integral_band_mps:
            lim = g.integral_limit_frac * p.tau_u_max_n / g.ki_u if g.ki_u > 0.0 else 0.0
            iu = self._int_u + gu * dt_s                                # min(max(., -lim), lim)
            iu = -lim if -lim > iu else iu
            self._int_u = lim if lim < iu else iu
        tau_v_virtual = -(g.kp_v * gv + g.ki_v * self._int_v + g.kd_v * dgv)
        iv = self._int_v + gv * dt_s                                    # min(max(., -10), 10)
        iv = -10.0 if -10.0 > iv else iv
        self._int_v = 10.0 if 10.0 < iv else iv

        # --- heading loop realising the sway channel ---
        rmax = p.yaw_rate_max_rps
        if sp.yaw_rate_rps is not None:
            self._hold_heading = None
            psi_d = psi
            r_d = sp.yaw_rate_rps                                        # min(max(., -rmax), rmax)
            r_d = -rmax if -rmax > r_d else r_d
            r_d = rmax if rmax < r_d else r_d
        else:
            if wmag > 0.05:
                psi_d = math.atan2(w_e, w_n)
                if g.sideslip_compensation and s.u_mps > 0.5:
                    psi_d -= math.atan2(s.v_mps + vcv, s.u_mps + vcu)
                self._hold_heading = None
            elif sp.course_rad is not None and speed > 0.0:
                psi_d = sp.course_rad
                self._hold_heading = None
            else:
                if self._hold_heading is None:
                    self._hold_heading = psi
                psi_d = self._hold_heading
            r_d = g.k_psi_per_s * wrap_pi(psi_d - psi)                    # min(max(., -rmax), rmax)
            r_d = -rmax if -rmax > r_d else r_d
            r_d = rmax if rmax < r_d else r_d
        r = s.r_rps
        tau_r_cmd = (
            p.m33_kgm2 * g.k_r_per_s * (r_d - r)
            + (p.d33_nms + p.d33q_nms2 * abs(r)) * r
            - (p.m11_kg - p.m22_kg) * s.u_mps * s.v_mps
        )
        tu, tr = apply_actuator_limits(p, tau_u_cmd, tau_r_cmd, self.tau_u_n, self.tau_r_nm, dt_s)
        self.tau_u_n, self.tau_r_nm = tu, tr
        out = _new_output(ControlOutput, (tu, tr, tau_v_virtual, alpha_u, alpha_v, psi_d % (2 * math.pi), r_d,
                                          self._xd_n, self._xd_e))
        self.last = out
        return out
