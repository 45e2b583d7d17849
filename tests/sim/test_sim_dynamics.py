"""Eq 25 dynamics, RK4 integrator, actuator envelope of the Telemetron proxy."""

import math

import pytest

from sim.dynamics import VesselState, apply_actuator_limits, derivatives, rk4_step, wrap_pi
from sim.vessel_telemetron import TELEMETRON as P


def run(s, tau_u, tau_r, t_s, h=0.05):
    for _ in range(int(round(t_s / h))):
        rk4_step(P, s, tau_u, tau_r, h)
    return s


def test_derivatives_match_eq25_by_hand():
    psi, u, v, r = 0.3, 4.0, -0.5, 0.1
    xd, yd, psid, ud, vd, rd = derivatives(P, psi, u, v, r, 2000.0, 0.0, 500.0)
    assert xd == pytest.approx(u * math.cos(psi) - v * math.sin(psi))
    assert yd == pytest.approx(u * math.sin(psi) + v * math.cos(psi))
    assert psid == r
    assert ud == pytest.approx((3980 * v * r - (50 + 135 * 4.0) * u + 2000.0) / 3980)
    assert vd == pytest.approx((-3980 * u * r - (200 + 2000 * 0.5) * v) / 3980)
    assert rd == pytest.approx((0.0 - 1281 * r + 500.0) / 19703)


def test_straight_line_north_and_east():
    s = VesselState(u_mps=5.0)
    run(s, (50 + 135 * 5) * 5, 0.0, 10.0)  # the force that holds 5 m/s
    assert s.north_m == pytest.approx(50.0, abs=1e-6)
    assert s.east_m == pytest.approx(0.0, abs=1e-9)
    s = VesselState(heading_rad=math.pi / 2, u_mps=5.0)
    run(s, (50 + 135 * 5) * 5, 0.0, 10.0)
    assert s.east_m == pytest.approx(50.0, abs=1e-6) and abs(s.north_m) < 1e-6
    assert s.cog_rad == pytest.approx(math.pi / 2)


def test_speed_bounded_at_full_thrust():
    s = run(VesselState(), P.tau_u_max_n, 0.0, 120.0)
    u_terminal = (-50 + math.sqrt(50**2 + 4 * 135 * 13100)) / (2 * 135)
    assert s.u_mps == pytest.approx(u_terminal, abs=0.01)
    assert s.u_mps <= P.speed_max_mps


def test_yaw_rate_envelope_under_max_moment():
    s = VesselState(u_mps=5.0)
    peak = 0.0
    for _ in range(int(60 / 0.05)):
        rk4_step(P, s, 3000.0, P.tau_r_max_nm, 0.05)
        peak = max(peak, abs(s.r_rps))
    assert peak <= math.radians(15.0) + 1e-12
    assert s.sog_mps < 10.0


def test_rk4_converges_with_step():
    coarse = run(VesselState(u_mps=3.0), 8000.0, 250.0, 20.0, h=0.05)
    fine = run(VesselState(u_mps=3.0), 8000.0, 250.0, 20.0, h=0.005)
    assert math.hypot(coarse.north_m - fine.north_m, coarse.east_m - fine.east_m) < 0.02
    assert abs(wrap_pi(coarse.heading_rad - fine.heading_rad)) < 1e-3


def test_turning_hull_skids_outward():
    s = VesselState(u_mps=5.0, r_rps=0.2)
    rk4_step(P, s, 3000.0, 1000.0, 0.05)
    assert s.v_mps < 0.0  # starboard turn -> sway to port (Eq 25 row 5: -m11 u r)


def test_actuator_saturation_and_slew():
    tu, tr = apply_actuator_limits(P, 1e6, -1e6, 13100.0, -8000.0, 0.05)
    assert (tu, tr) == (13100.0, -8000.0)
    tu, tr = apply_actuator_limits(P, -1e6, 1e6, 13100.0, -8000.0, 0.05)
    assert tu == pytest.approx(13100.0 - 13100.0 * 0.05)
    assert tr == pytest.approx(-8000.0 + 16000.0 * 0.05)
    tu, _ = apply_actuator_limits(P, -1e6, 0.0, -6500.0, 0.0, 1.0)
    assert tu == -6550.0


def test_wrap_pi():
    assert wrap_pi(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_pi(-3 * math.pi / 2) == pytest.approx(math.pi / 2)


def test_constant_current_drifts_the_hull():
    s = VesselState(current_n_mps=0.0, current_e_mps=1.0)
    run(s, 0.0, 0.0, 20.0)
    assert s.east_m == pytest.approx(20.0, abs=1e-9) and s.north_m == pytest.approx(0.0, abs=1e-12)
    assert s.sog_mps == pytest.approx(1.0) and s.cog_rad == pytest.approx(math.pi / 2)
    assert s.u_mps == 0.0  # no motion through the water
    s = VesselState(u_mps=5.0, current_n_mps=-1.0)
    run(s, (50 + 135 * 5) * 5, 0.0, 10.0)
    assert s.north_m == pytest.approx(40.0, abs=1e-6) and s.sog_mps == pytest.approx(4.0)
    c = s.copy()
    assert (c.current_n_mps, c.current_e_mps) == (-1.0, 0.0)


def _rk4_reference(p, s, tau_u, tau_r, h, tau_v=0.0):
    """rk4_step as it was written before its stages were inlined: through derivatives()."""
    x0, y0, p0, u0, v0, r0 = s.north_m, s.east_m, s.heading_rad, s.u_mps, s.v_mps, s.r_rps
    k1 = derivatives(p, p0, u0, v0, r0, tau_u, tau_v, tau_r)
    h2 = 0.5 * h
    k2 = derivatives(p, p0 + h2 * k1[2], u0 + h2 * k1[3], v0 + h2 * k1[4], r0 + h2 * k1[5], tau_u, tau_v, tau_r)
    k3 = derivatives(p, p0 + h2 * k2[2], u0 + h2 * k2[3], v0 + h2 * k2[4], r0 + h2 * k2[5], tau_u, tau_v, tau_r)
    k4 = derivatives(p, p0 + h * k3[2], u0 + h * k3[3], v0 + h * k3[4], r0 + h * k3[5], tau_u, tau_v, tau_r)
    h6 = h / 6.0
    r1 = r0 + h6 * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
    rmax = p.yaw_rate_max_rps
    return (x0 + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]) + h * s.current_n_mps,
            y0 + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]) + h * s.current_e_mps,
            (p0 + h6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])) % (2.0 * math.pi),
            u0 + h6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            v0 + h6 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            rmax if r1 > rmax else (-rmax if r1 < -rmax else r1))


def test_rk4_step_is_derivatives_bit_for_bit():
    """The inlined stages give exactly the four derivatives() calls' result (random states, inputs,
    currents, sway input, steps; signed zeros)."""
    import random

    rnd = random.Random(7)
    for i in range(3000):
        s = VesselState(rnd.uniform(-5e3, 5e3), rnd.uniform(-5e3, 5e3), rnd.uniform(0.0, 2 * math.pi),
                        rnd.uniform(-3.0, 9.0), rnd.uniform(-1.5, 1.5), rnd.uniform(-0.4, 0.4),
                        rnd.choice([0.0, -0.0, rnd.uniform(-1.0, 1.0)]), rnd.choice([0.0, rnd.uniform(-1.0, 1.0)]))
        if i % 50 == 0:
            s.u_mps, s.v_mps, s.r_rps = -0.0, 0.0, -0.0
        tu, tr = rnd.uniform(-5e3, 8e3), rnd.uniform(-3e3, 3e3)
        h, tv = rnd.choice([0.05, 0.1, 0.02, rnd.uniform(0.001, 0.5)]), rnd.choice([0.0, rnd.uniform(-500, 500)])
        want = _rk4_reference(P, s, tu, tr, h, tv)
        rk4_step(P, s, tu, tr, h, tv)
        got = (s.north_m, s.east_m, s.heading_rad, s.u_mps, s.v_mps, s.r_rps)
        assert [x.hex() for x in got] == [x.hex() for x in want]


def test_actuator_limits_are_the_min_max_clamps():
    """``apply_actuator_limits``' compares are ``min(max(x, lo), hi)`` exactly: by repr (NaN, signed
    zeros, infinities) on random and edge commands, previous values and steps."""
    import dataclasses as _dc

    import numpy as _np

    def ref(p, tu_cmd, tr_cmd, tu_prev, tr_prev, dt):
        tu = min(max(tu_cmd, p.tau_u_min_n), p.tau_u_max_n)
        tr = min(max(tr_cmd, -p.tau_r_max_nm), p.tau_r_max_nm)
        du, dr = p.tau_u_slew_n_per_s * dt, p.tau_r_slew_nm_per_s * dt
        return min(max(tu, tu_prev - du), tu_prev + du), min(max(tr, tr_prev - dr), tr_prev + dr)

    rng = _np.random.default_rng(31)
    edge = (0.0, -0.0, math.nan, math.inf, -math.inf, 1e-320)
    params = [P, _dc.replace(P, tau_u_min_n=-0.0, tau_r_max_nm=0.0),
              _dc.replace(P, tau_u_min_n=0.0, tau_r_slew_nm_per_s=0.0)]
    for i in range(30_000):
        a = [float(rng.choice(edge)) if rng.random() < 0.15 else float(rng.normal(0.0, 4000.0)) for _ in range(4)]
        dt = (0.05, 0.0, -0.0, math.nan, float(rng.random()))[i % 5]
        p = params[i % 3]
        assert repr(apply_actuator_limits(p, *a, dt)) == repr(ref(p, *a, dt)), (a, dt)
