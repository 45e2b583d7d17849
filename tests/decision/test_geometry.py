"""Collision models: circle (§3.1, Eqs 1-12) and ellipse (§3.2, Eqs 13-17), exact clearance."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from service.decision.frames import compass_to_paper, velocity_xy, wrap_pi
from service.decision.geometry import (cone_angles_circle, cone_angles_ellipse, ellipse_scale_matrix,
                                       ellipse_semi_axes, ellipse_tangent_points, escape_margin_eq12,
                                       exact_min_clearance, from_ellipse_frame, gamma_angle, in_cone,
                                       linearised_delta_gamma, phi_angle, relative_cpa, to_ellipse_frame)

fin = dict(allow_nan=False, allow_infinity=False)


def test_head_on_1000m_5mps_each():
    # own at origin heading north 5 m/s, target 1000 m north heading south 5 m/s
    ux, uy = velocity_xy(0.0, 5.0)
    vx, vy = velocity_xy(math.pi, 5.0)
    dcpa, tcpa = relative_cpa(0.0, 1000.0, ux - vx, uy - vy)
    assert tcpa == pytest.approx(100.0)
    assert dcpa == pytest.approx(0.0, abs=1e-9)


def test_crossing_cpa_by_hand():
    # target 1000 m east heading west at 10 m/s, own north at 10 m/s: w = (10, 10), CPA at t = 50 s,
    # relative position then (1000, 0) - 50 (10, 10) = (500, -500): DCPA = 707.1 m
    dcpa, tcpa = relative_cpa(1000.0, 0.0, 10.0, 10.0)
    assert tcpa == pytest.approx(50.0)
    assert dcpa == pytest.approx(500.0 * math.sqrt(2.0))


def test_zero_relative_velocity_cpa():
    dcpa, tcpa = relative_cpa(300.0, 400.0, 0.0, 0.0)
    assert tcpa == 0.0 and dcpa == pytest.approx(500.0)


def test_circle_tangent_angle():
    theta, mu = cone_angles_circle(0.0, 1000.0, 500.0)
    assert theta == pytest.approx(math.pi / 2)
    assert mu == pytest.approx(math.radians(30.0))
    _, mu_in = cone_angles_circle(10.0, 0.0, 50.0)
    assert mu_in == pytest.approx(math.pi / 2)      # inside: half-plane


def test_gamma_and_cone_membership():
    # target due north, relative velocity 20 deg east of north (compass): gamma = -20 deg (clockwise)
    wx, wy = velocity_xy(math.radians(20.0), 10.0)
    g = gamma_angle(0.0, 1000.0, wx, wy)
    assert math.degrees(g) == pytest.approx(-20.0)
    assert bool(in_cone(g, math.radians(30.0)))
    assert not bool(in_cone(g, math.radians(10.0)))


@settings(max_examples=150, deadline=None)
@given(st.floats(0, 2 * math.pi), st.floats(0.5, 10), st.floats(0, 2 * math.pi), st.floats(0, 10),
       st.floats(0, 2 * math.pi))
def test_eq10_identities(c_own, v_own, c_t, v_t, bearing):
    ux, uy = velocity_xy(c_own, v_own)
    vx, vy = velocity_xy(c_t, v_t)
    wx, wy = ux - vx, uy - vy
    v_uo = math.hypot(wx, wy)
    assume(v_uo > 1e-3)
    phi = phi_angle(ux, uy, wx, wy)
    a, b = compass_to_paper(c_own), compass_to_paper(c_t)
    assert v_t * math.sin(b - a) == pytest.approx(v_uo * math.sin(phi), abs=1e-9)
    assert v_own - v_t * math.cos(a - b) == pytest.approx(v_uo * math.cos(phi), abs=1e-9)


@settings(max_examples=150, deadline=None)
@given(st.floats(0, 2 * math.pi), st.floats(1, 10), st.floats(0, 2 * math.pi), st.floats(0, 10),
       st.floats(100, 3000), st.floats(0, 2 * math.pi))
def test_eq11_matches_numerical_derivative(c_own, v_own, c_t, v_t, rng, brg):
    Lx, Ly = velocity_xy(brg, rng)
    vx, vy = velocity_xy(c_t, v_t)

    def gamma(dv, dc):
        ux, uy = velocity_xy(c_own + dc, v_own + dv)
        return gamma_angle(Lx, Ly, ux - vx, uy - vy)

    ux, uy = velocity_xy(c_own, v_own)
    wx, wy = ux - vx, uy - vy
    v_uo = math.hypot(wx, wy)
    assume(v_uo > 0.2)
    phi = phi_angle(ux, uy, wx, wy)
    h = 1e-6
    num_v = wrap_pi(gamma(h, 0.0) - gamma(-h, 0.0)) / (2 * h)
    num_c = wrap_pi(gamma(0.0, h) - gamma(0.0, -h)) / (2 * h)
    # paper Eq 11 with d_alpha = -d_course
    assert linearised_delta_gamma(v_own, phi, v_uo, 1.0, 0.0) == pytest.approx(num_v, rel=1e-4, abs=1e-6)
    assert linearised_delta_gamma(v_own, phi, v_uo, 0.0, -1.0) == pytest.approx(num_c, rel=1e-4, abs=1e-6)


def test_eq12_branches():
    mu = math.radians(10)
    # gamma >= 0 -> need gamma + dg >= mu
    assert escape_margin_eq12(0.05, 0.2, mu, mu) == pytest.approx(0.25 - mu)
    # gamma < 0 -> need gamma + dg <= -mu
    assert escape_margin_eq12(-0.05, -0.2, mu, mu) == pytest.approx(-mu + 0.25)
    # side override: force the clockwise branch even for gamma >= 0
    assert escape_margin_eq12(0.05, -0.3, mu, mu, -1) == pytest.approx(-mu - (0.05 - 0.3))


def test_ellipse_semi_axes_and_circle_fallback():
    a, b = ellipse_semi_axes(100.0, 20.0, 50.0)
    assert (a, b) == (60.0, 100.0)
    a, b = ellipse_semi_axes(0.0, 0.0, 50.0)
    assert (a, b) == (50.0, 50.0)
    a, b = ellipse_semi_axes(100.0, 0.0, 50.0)      # missing beam -> proxy
    assert a == pytest.approx(58.0) and b == 100.0


@settings(max_examples=200, deadline=None)
@given(st.floats(-3000, 3000), st.floats(-3000, 3000), st.floats(5, 300), st.floats(5, 300))
def test_tangent_points_lie_on_ellipse_and_lines_pass_through_own_ship(x0, y0, a, b):
    assume((x0 / a) ** 2 + (y0 / b) ** 2 > 1.01)
    x1, y1, x2, y2 = ellipse_tangent_points(x0, y0, a, b)
    for x, y in ((x1, y1), (x2, y2)):
        assert (x / a) ** 2 + (y / b) ** 2 == pytest.approx(1.0, abs=1e-9)
        # Eq 15 polar line through (x0, y0)
        assert x * x0 / a ** 2 + y * y0 / b ** 2 == pytest.approx(1.0, abs=1e-7)
        # the ellipse normal at T is perpendicular to (own - T): the line from the own ship is tangent
        nx, ny = x / a ** 2, y / b ** 2
        dx, dy = x0 - x, y0 - y
        assert abs(nx * dx + ny * dy) / (math.hypot(nx, ny) * math.hypot(dx, dy)) < 1e-7


@settings(max_examples=100, deadline=None)
@given(st.floats(-2000, 2000), st.floats(-2000, 2000), st.floats(0, 2 * math.pi), st.floats(1, 500))
def test_eq13_eq16_round_trip(px, py, beta, r):
    xe, ye = to_ellipse_frame(px, py, 10.0, -20.0, beta)
    bx, by = from_ellipse_frame(xe, ye, 10.0, -20.0, beta)
    assert (bx, by) == pytest.approx((px, py), abs=1e-6)


def test_ellipse_frame_y_axis_along_target_course():
    # target heading north (compass 0 -> paper 90 deg): a point 100 m ahead of it is (0, 100) in its frame
    xe, ye = to_ellipse_frame(0.0, 100.0, 0.0, 0.0, compass_to_paper(0.0))
    assert (xe, ye) == pytest.approx((0.0, 100.0), abs=1e-9)
    # a point on its starboard side (east) is +x
    xe, ye = to_ellipse_frame(100.0, 0.0, 0.0, 0.0, compass_to_paper(0.0))
    assert (xe, ye) == pytest.approx((100.0, 0.0), abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.floats(60, 3000), st.floats(0, 2 * math.pi), st.floats(0, 2 * math.pi), st.floats(10, 55))
def test_ellipse_cone_with_equal_axes_is_the_circle(rng, brg, beta, R):
    Lx, Ly = velocity_xy(brg, rng)
    _, mu = cone_angles_circle(Lx, Ly, R)
    _, mu1, mu2, inside = cone_angles_ellipse(Lx, Ly, beta, R, R)
    assert not inside
    assert mu1 == pytest.approx(mu, abs=1e-9) and mu2 == pytest.approx(mu, abs=1e-9)


def test_ellipse_cone_wider_broadside_than_end_on():
    # 200 m x 40 m ship + 50 m margin, 1000 m north of own: seen broadside (heading east) vs end-on
    a, b = ellipse_semi_axes(200.0, 40.0, 50.0)
    _, m1b, m2b, _ = cone_angles_ellipse(0.0, 1000.0, compass_to_paper(math.pi / 2), a, b)
    _, m1e, m2e, _ = cone_angles_ellipse(0.0, 1000.0, compass_to_paper(0.0), a, b)
    assert m1b == pytest.approx(m2b) and m1e == pytest.approx(m2e)       # symmetric views
    assert m1b > m1e
    assert math.tan(m1e) == pytest.approx(a / math.sqrt(1000.0 ** 2 - b ** 2), rel=1e-2)


@settings(max_examples=300, deadline=None)
@given(st.floats(-1500, 1500), st.floats(-1500, 1500), st.floats(-15, 15), st.floats(-15, 15),
       st.floats(0, 2 * math.pi), st.floats(0, 250), st.floats(0, 60), st.floats(10, 80), st.floats(10, 600))
def test_exact_clearance_by_sampling(Lx, Ly, wx, wy, beta, length, beam, margin, horizon):
    """A velocity the core calls clear keeps the own ship outside the safety ellipse over the horizon."""
    a, b = ellipse_semi_axes(length, beam, margin)
    m00, m01, m10, m11 = ellipse_scale_matrix(beta, a, b)
    q0x, q0y = -(m00 * Lx + m01 * Ly), -(m10 * Lx + m11 * Ly)
    qwx, qwy = m00 * wx + m01 * wy, m10 * wx + m11 * wy
    dmin, tstar = exact_min_clearance(q0x, q0y, qwx, qwy, horizon)
    t = np.linspace(0.0, horizon, 2001)
    rx, ry = -Lx + wx * t, -Ly + wy * t                    # own ship relative to the target
    xe, ye = to_ellipse_frame(rx, ry, 0.0, 0.0, beta)
    level = np.sqrt((xe / a) ** 2 + (ye / b) ** 2)         # 1 on the ellipse
    assert level.min() >= dmin - 1e-9                      # exact minimum is a lower bound ...
    assert level.min() <= dmin + math.hypot(qwx, qwy) * horizon / 2000 + 1e-9  # ... and attained
    if dmin >= 1.0:
        assert level.min() >= 1.0 - 1e-9
        if a == b:  # circle: exact DCPA over the horizon >= the safety radius
            assert np.hypot(rx, ry).min() >= margin - 1e-6
