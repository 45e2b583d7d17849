"""Eq 26-33 tracking controller on the Telemetron proxy: step responses, limits."""

import math

import pytest

from sim.controller import ControllerGains, Setpoint, TrackingController
from sim.dynamics import VesselState, rk4_step, wrap_pi
from sim.vessel_telemetron import TELEMETRON as P

H = 0.05


def simulate(s, sp, t_s, ctrl=None):
    ctrl = ctrl or TrackingController(P)
    log = []
    prev_tu, prev_tr = ctrl.tau_u_n, ctrl.tau_r_nm
    for i in range(int(round(t_s / H))):
        o = ctrl.update(s, sp, H)
        log.append((i * H, s.sog_mps, s.cog_rad, s.r_rps, o.tau_u_n, o.tau_r_nm, o.tau_u_n - prev_tu, o.tau_r_nm - prev_tr))
        prev_tu, prev_tr = o.tau_u_n, o.tau_r_nm
        rk4_step(P, s, o.tau_u_n, o.tau_r_nm, H)
    return log, ctrl


def test_paper_gains_are_defaults():
    g = ControllerGains()
    assert (g.kappa_mps, g.nabla_m2) == (1.0, 1.0)
    assert (g.kp_u, g.kp_v, g.ki_u, g.ki_v, g.kd_u, g.kd_v) == (1e3, 1e3, 0.3e3, 0.3e3, 20.0, 20.0)


def test_speed_step_converges_within_30s():
    """Stated: speed 0 -> 5 m/s (GUIDED tracking) within 0.25 m/s after 30 s, and stays."""
    log, _ = simulate(VesselState(), Setpoint(0.0, 5.0, track=True, ref_id=1), 80.0)
    after = [sog for t, sog, *_ in log if t >= 30.0]
    assert all(abs(v - 5.0) < 0.25 for v in after)
    assert abs(log[-1][1] - 5.0) < 0.02


@pytest.mark.parametrize("track", [True, False])
def test_course_step_90deg_converges_within_30s(track):
    """Stated: 90 deg course change at 5 m/s within 3 deg after 30 s (both x_d modes)."""
    log, _ = simulate(VesselState(u_mps=5.0), Setpoint(math.pi / 2, 5.0, track=track, ref_id=2), 90.0)
    after = [cog for t, _, cog, *_ in log if t >= 30.0]
    assert all(abs(math.degrees(wrap_pi(c - math.pi / 2))) < 3.0 for c in after)
    assert abs(log[-1][1] - 5.0) < 0.25


def test_course_reversal_converges_within_45s():
    log, _ = simulate(VesselState(u_mps=5.0), Setpoint(math.pi, 5.0, track=False), 90.0)
    after = [cog for t, _, cog, *_ in log if t >= 45.0]
    assert all(abs(math.degrees(wrap_pi(c - math.pi))) < 3.0 for c in after)


def test_limits_hold_during_aggressive_manoeuvres():
    s = VesselState()
    ctrl = TrackingController(P)
    logs = []
    for k, (course, speed) in enumerate([(0.0, 9.5), (math.pi, 9.5), (math.pi / 2, 0.0), (4.0, 7.0)]):
        log, ctrl = simulate(s, Setpoint(course, speed, track=True, ref_id=k), 40.0, ctrl)
        logs += log
    for _, sog, _, r, tu, tr, dtu, dtr in logs:
        assert P.tau_u_min_n - 1e-9 <= tu <= P.tau_u_max_n + 1e-9
        assert abs(tr) <= P.tau_r_max_nm + 1e-9
        assert abs(dtu) <= P.tau_u_slew_n_per_s * H + 1e-6
        assert abs(dtr) <= P.tau_r_slew_nm_per_s * H + 1e-6
        assert abs(r) <= P.yaw_rate_max_rps + 1e-12
        assert sog < P.speed_max_mps


def test_stop_brakes_to_rest():
    log, _ = simulate(VesselState(u_mps=8.0), Setpoint(None, 0.0), 30.0)
    assert log[-1][1] < 0.05
    assert min(tu for *_, tu, _tr, _a, _b in log) < 0.0  # used astern thrust to brake


def test_thrust_disabled_gives_zero_force():
    s = VesselState(u_mps=3.0)
    log, ctrl = simulate(s, Setpoint(0.0, 5.0, thrust_enabled=False), 5.0)
    assert ctrl.tau_u_n == 0.0 and ctrl.tau_r_nm == 0.0
    assert s.u_mps < 3.0


def test_tracking_mode_removes_along_track_lag():
    """x_d advances at the commanded velocity: after the acceleration phase the boat catches up."""
    s = VesselState()
    log, ctrl = simulate(s, Setpoint(0.0, 4.0, track=True, ref_id=7), 90.0)
    assert ctrl.last.x_d_north_m == pytest.approx(4.0 * (90.0 - H), abs=0.5)
    assert abs(s.north_m - ctrl.last.x_d_north_m) < 1.0


def test_yaw_rate_target():
    s = VesselState(u_mps=4.0)
    log, _ = simulate(s, Setpoint(0.0, 4.0, yaw_rate_rps=math.radians(5.0)), 30.0)
    assert math.degrees(log[-1][3]) == pytest.approx(5.0, abs=0.3)
