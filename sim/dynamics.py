"""Generic 3-DOF surface-vessel dynamics with a fixed-step RK4 integrator (pure, no I/O).

Model (Fan et al. 2021, Eq 25, after Fossen), extended with quadratic damping::

    x_dot   = u cos(psi) - v sin(psi)                                  (Eq 25, row 1)
    y_dot   = u sin(psi) + v cos(psi)                                  (Eq 25, row 2)
    psi_dot = r                                                        (Eq 25, row 3)
    u_dot   = ( m22 v r - (d11 + d11q |u|) u + tau_u ) / m11           (Eq 25, row 4 + quad.)
    v_dot   = (-m11 u r - (d22 + d22q |v|) v + tau_v ) / m22           (Eq 25, row 5 + quad.)
    r_dot   = ((m11 - m22) u v - (d33 + d33q |r|) r + tau_r ) / m33    (Eq 25, row 6 + quad.)

Frame: ``x`` is **north** and ``y`` is **east** (metres from the scenario origin), ``psi`` is the
compass heading (clockwise from north, NED).  With that reading Eq 25's kinematic rows are exactly
Fossen's NED kinematics, so the equations are used unchanged; only the *paper's figures* use an
anticlockwise-from-X convention, which never enters the plant.  ``u`` surge (forward), ``v`` sway
(starboard positive), ``r`` yaw rate (clockwise/starboard positive).

Extensions to Eq 25 (documented, all optional through the parameters):

- quadratic damping ``d11q |u| u``, ``d22q |v| v``, ``d33q |r| r`` so that speed is bounded under the
  thrust limit (Fossen 2021, Sec 6.4 "nonlinear damping");
- a sway input ``tau_v`` (zero for the underactuated hull of Eq 25; kept for other vessels);
- actuator envelope: force/moment saturation and slew-rate limits (:func:`apply_actuator_limits`);
- a hard yaw-rate envelope ``|r| <= r_max`` applied after each RK4 step (the vessel's documented
  maximum turn rate; the controller already commands within it, the clamp only catches overshoot);
- an optional constant, irrotational ocean current ``V_c = (current_n_mps, current_e_mps)`` (NED).
  Then ``(u, v)`` are velocities *relative to the water* and the kinematics become
  ``[x_dot, y_dot] = R(psi) [u, v] + V_c`` (Fossen 2021, Sec 10.3: for a constant irrotational
  current the kinetic rows keep their form in the relative velocities).  Default: no current.

The integrator is a classic fixed-step 4th-order Runge-Kutta with the input held constant over the
step (zero-order hold).  Default step ``h = 0.05 s`` (20 Hz), well below the fastest time constant
of the Telemetron proxy (yaw ``m33/d33`` ~ 15 s, surge ~ 2.5 s at full speed with quadratic damping).
Written with plain floats: for a 6-state system that is several times faster than small numpy arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim import _dynamics_kernel as _dk

DEFAULT_STEP_S = 0.05


@dataclass(frozen=True, slots=True)
class VesselParams:
    """Parameters of the 3-DOF model of Eq 25 (SI units) plus the actuator envelope."""

    name: str
    length_m: float
    beam_m: float
    # inertia (rigid body + added mass, diagonal), Eq 25 m11, m22, m33
    m11_kg: float
    m22_kg: float
    m33_kgm2: float
    # linear damping, Eq 25 d11, d22, d33
    d11_ns_per_m: float
    d22_ns_per_m: float
    d33_nms: float
    # quadratic damping (extension)
    d11q_ns2_per_m2: float = 0.0
    d22q_ns2_per_m2: float = 0.0
    d33q_nms2: float = 0.0
    # actuator envelope
    tau_u_min_n: float = -1e9
    tau_u_max_n: float = 1e9
    tau_r_max_nm: float = 1e9
    tau_u_slew_n_per_s: float = math.inf
    tau_r_slew_nm_per_s: float = math.inf
    yaw_rate_max_rps: float = math.inf
    speed_max_mps: float = math.inf

    def __post_init__(self) -> None:
        for name in ("m11_kg", "m22_kg", "m33_kgm2"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0")
        if not self.tau_u_min_n <= 0.0 <= self.tau_u_max_n:
            raise ValueError("tau_u limits must bracket 0")


@dataclass(slots=True)
class VesselState:
    """Mutable 3-DOF state: pose (north_m, east_m, heading_rad) and body velocities (u, v, r)."""

    north_m: float = 0.0
    east_m: float = 0.0
    heading_rad: float = 0.0
    u_mps: float = 0.0          # surge, relative to the water
    v_mps: float = 0.0          # sway, relative to the water
    r_rps: float = 0.0
    current_n_mps: float = 0.0  # constant ocean current (NED, the direction it sets towards)
    current_e_mps: float = 0.0

    def copy(self) -> "VesselState":
        return VesselState(self.north_m, self.east_m, self.heading_rad, self.u_mps, self.v_mps, self.r_rps,
                           self.current_n_mps, self.current_e_mps)

    @property
    def velocity_ned_mps(self) -> tuple[float, float]:
        """Velocity over ground (NED): R(psi) (u, v) + V_c."""
        c = math.cos(self.heading_rad)
        s = math.sin(self.heading_rad)
        return (self.u_mps * c - self.v_mps * s + self.current_n_mps,
                self.u_mps * s + self.v_mps * c + self.current_e_mps)

    @property
    def sog_mps(self) -> float:
        """Speed over ground: |(u, v)| without current, |R(psi)(u, v) + V_c| with it."""
        if self.current_n_mps == 0.0 and self.current_e_mps == 0.0:
            return math.hypot(self.u_mps, self.v_mps)
        vn, ve = self.velocity_ned_mps
        return math.hypot(vn, ve)

    @property
    def cog_rad(self) -> float:
        """Course over ground, compass radians in [0, 2 pi): heading + sideslip atan2(v, u) without
        current; the direction of the ground velocity with it; the heading when at rest."""
        if self.current_n_mps == 0.0 and self.current_e_mps == 0.0:
            if self.u_mps == 0.0 and self.v_mps == 0.0:
                return self.heading_rad % (2.0 * math.pi)
            return (self.heading_rad + math.atan2(self.v_mps, self.u_mps)) % (2.0 * math.pi)
        vn, ve = self.velocity_ned_mps
        if vn == 0.0 and ve == 0.0:
            return self.heading_rad % (2.0 * math.pi)
        return math.atan2(ve, vn) % (2.0 * math.pi)


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def derivatives(
    p: VesselParams, psi: float, u: float, v: float, r: float, tau_u: float, tau_v: float, tau_r: float
) -> tuple[float, float, float, float, float, float]:
    """Right-hand side of Eq 25 (+ quadratic damping), NED frame.  Returns (xd, yd, psid, ud, vd, rd)."""
    c = math.cos(psi)
    s = math.sin(psi)
    xd = u * c - v * s
    yd = u * s + v * c
    ud = (p.m22_kg * v * r - (p.d11_ns_per_m + p.d11q_ns2_per_m2 * abs(u)) * u + tau_u) / p.m11_kg
    vd = (-p.m11_kg * u * r - (p.d22_ns_per_m + p.d22q_ns2_per_m2 * abs(v)) * v + tau_v) / p.m22_kg
    rd = ((p.m11_kg - p.m22_kg) * u * v - (p.d33_nms + p.d33q_nms2 * abs(r)) * r + tau_r) / p.m33_kgm2
    return xd, yd, r, ud, vd, rd


def rk4_step(p: VesselParams, s: VesselState, tau_u: float, tau_r: float, h: float, tau_v: float = 0.0) -> None:
    """Advance ``s`` in place by one RK4 step of ``h`` seconds with the input held (Eq 25); a constant
    current in ``s`` adds ``h V_c`` to the position (exact for a constant current).

    Compiled (``sim._dynamics_kernel.rk4``: :func:`rk4_step_py`'s arithmetic, the same bits) when
    numba is there, else :func:`rk4_step_py`."""
    k = _dk.rk4
    if k is None:
        rk4_step_py(p, s, tau_u, tau_r, h, tau_v)
        return
    out = k(s.north_m, s.east_m, s.heading_rad, s.u_mps, s.v_mps, s.r_rps, s.current_n_mps, s.current_e_mps,
            tau_u, tau_r, h, tau_v, _dk.params(p))
    if out[0] - out[0] != 0.0:
        # a NaN / infinite position (every stage's cos and sin feed it): the Python step, whose
        # math.cos raises ValueError for an infinite angle where the compiled one gives NaN
        rk4_step_py(p, s, tau_u, tau_r, h, tau_v)
        return
    s.north_m, s.east_m, s.heading_rad, s.u_mps, s.v_mps, s.r_rps = out


def rk4_step_py(p: VesselParams, s: VesselState, tau_u: float, tau_r: float, h: float, tau_v: float = 0.0) -> None:
    """:func:`rk4_step` in Python (the reference of the compiled step, and the step without numba).

    The four stages are :func:`derivatives` written out (its expressions, in its order: the same
    floating-point results, ``tests/sim/test_sim_dynamics.py``) - the plant's hottest call, ~20 per
    simulated second of a 20 Hz step: four function calls and their parameter look-ups per step."""
    m11, m22, m33 = p.m11_kg, p.m22_kg, p.m33_kgm2
    d11, d11q, d22, d22q = p.d11_ns_per_m, p.d11q_ns2_per_m2, p.d22_ns_per_m, p.d22q_ns2_per_m2
    d33, d33q = p.d33_nms, p.d33q_nms2
    nm11, m11m22 = -m11, m11 - m22
    cos, sin = math.cos, math.sin
    x0, y0, p0, u0, v0, r0 = s.north_m, s.east_m, s.heading_rad, s.u_mps, s.v_mps, s.r_rps
    h2 = 0.5 * h
    # k1 = derivatives(p0, u0, v0, r0)
    c, sn = cos(p0), sin(p0)
    k1x, k1y = u0 * c - v0 * sn, u0 * sn + v0 * c
    k1u = (m22 * v0 * r0 - (d11 + d11q * abs(u0)) * u0 + tau_u) / m11
    k1v = (nm11 * u0 * r0 - (d22 + d22q * abs(v0)) * v0 + tau_v) / m22
    k1r = (m11m22 * u0 * v0 - (d33 + d33q * abs(r0)) * r0 + tau_r) / m33
    # k2 at the midpoint along k1
    ps, u, v, r = p0 + h2 * r0, u0 + h2 * k1u, v0 + h2 * k1v, r0 + h2 * k1r
    c, sn = cos(ps), sin(ps)
    k2x, k2y, k2p = u * c - v * sn, u * sn + v * c, r
    k2u = (m22 * v * r - (d11 + d11q * abs(u)) * u + tau_u) / m11
    k2v = (nm11 * u * r - (d22 + d22q * abs(v)) * v + tau_v) / m22
    k2r = (m11m22 * u * v - (d33 + d33q * abs(r)) * r + tau_r) / m33
    # k3 at the midpoint along k2
    ps, u, v, r = p0 + h2 * k2p, u0 + h2 * k2u, v0 + h2 * k2v, r0 + h2 * k2r
    c, sn = cos(ps), sin(ps)
    k3x, k3y, k3p = u * c - v * sn, u * sn + v * c, r
    k3u = (m22 * v * r - (d11 + d11q * abs(u)) * u + tau_u) / m11
    k3v = (nm11 * u * r - (d22 + d22q * abs(v)) * v + tau_v) / m22
    k3r = (m11m22 * u * v - (d33 + d33q * abs(r)) * r + tau_r) / m33
    # k4 at the end along k3
    ps, u, v, r = p0 + h * k3p, u0 + h * k3u, v0 + h * k3v, r0 + h * k3r
    c, sn = cos(ps), sin(ps)
    k4x, k4y, k4p = u * c - v * sn, u * sn + v * c, r
    k4u = (m22 * v * r - (d11 + d11q * abs(u)) * u + tau_u) / m11
    k4v = (nm11 * u * r - (d22 + d22q * abs(v)) * v + tau_v) / m22
    k4r = (m11m22 * u * v - (d33 + d33q * abs(r)) * r + tau_r) / m33
    h6 = h / 6.0
    s.north_m = x0 + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x) + h * s.current_n_mps
    s.east_m = y0 + h6 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y) + h * s.current_e_mps
    s.heading_rad = (p0 + h6 * (r0 + 2.0 * k2p + 2.0 * k3p + k4p)) % (2.0 * math.pi)
    s.u_mps = u0 + h6 * (k1u + 2.0 * k2u + 2.0 * k3u + k4u)
    s.v_mps = v0 + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    r1 = r0 + h6 * (k1r + 2.0 * k2r + 2.0 * k3r + k4r)
    rmax = p.yaw_rate_max_rps
    s.r_rps = rmax if r1 > rmax else (-rmax if r1 < -rmax else r1)


def apply_actuator_limits(
    p: VesselParams, tau_u_cmd: float, tau_r_cmd: float, tau_u_prev: float, tau_r_prev: float, dt_s: float
) -> tuple[float, float]:
    """Saturate the commanded surge force / yaw moment and limit their slew rate over ``dt_s``.

    Returns the (tau_u, tau_r) actually applied.  Saturation: ``tau_u in [tau_u_min, tau_u_max]``,
    ``|tau_r| <= tau_r_max``.  Slew: ``|d tau / dt| <= tau_*_slew``.

    Each clamp ``min(max(x, lo), hi)`` is written as the builtins' own rule (``max(a, b)`` is
    ``b if b > a else a``, ``min(a, b)`` is ``b if b < a else a``: the same NaN and signed-zero
    results, ``tests/sim/test_sim_dynamics.py``) without their call overhead (once per plant step).
    """
    x, lo, hi = tau_u_cmd, p.tau_u_min_n, p.tau_u_max_n
    x = lo if lo > x else x
    tu = hi if hi < x else x
    x, lo, hi = tau_r_cmd, -p.tau_r_max_nm, p.tau_r_max_nm
    x = lo if lo > x else x
    tr = hi if hi < x else x
    du = p.tau_u_slew_n_per_s * dt_s
    dr = p.tau_r_slew_nm_per_s * dt_s
    lo, hi = tau_u_prev - du, tau_u_prev + du
    x = lo if lo > tu else tu
    tu = hi if hi < x else x
    lo, hi = tau_r_prev - dr, tau_r_prev + dr
    x = lo if lo > tr else tr
    tr = hi if hi < x else x
    return tu, tr
