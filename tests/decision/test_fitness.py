"""Fitness (§4.3, Eqs 23-24): cost, penalty ordering, exact and linearised constraints, vectorisation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from service.decision import DecisionSettings, OwnShip, Target, build_problem
from service.decision import _kernels
from service.decision.frames import velocity_xy
from service.decision.geometry import ellipse_semi_axes, to_ellipse_frame

D = math.radians


def random_problem(seed, n_targets=5, **kw):
    rng = np.random.default_rng(seed)
    own = OwnShip(0.0, 0.0, rng.uniform(0, 2 * math.pi), rng.uniform(0.5, 8.0))
    ts = []
    for i in range(n_targets):
        tc, vt, ct = rng.uniform(20, 250), rng.uniform(0, 8), rng.uniform(0, 2 * math.pi)
        ux, uy = velocity_xy(own.course_rad, own.speed_mps)
        vx, vy = velocity_xy(ct, vt)
        off = rng.normal(0, 60, 2)
        L = 0.0 if rng.random() < 0.5 else rng.uniform(10, 200)
        ts.append(Target(f"t{i}", (uy - vy) * tc + off[1], (ux - vx) * tc + off[0], ct, vt, L, L / 5))
    return build_problem(own, ts, DecisionSettings(**kw))


def random_x(p, n, seed):
    rng = np.random.default_rng(seed)
    B = p.bounds
    return np.column_stack([rng.uniform(B[0, 0], B[0, 1], n), rng.uniform(B[1, 0], B[1, 1], n)])


def test_cost_eq23():
    p = random_problem(0, k1=1.5, k2=3.0)
    X = np.array([[0.0, 0.0], [-1.0, 0.2], [2.0, -0.5]])
    assert np.allclose(p.fitness.cost(X), 1.5 * np.abs(X[:, 0]) + 3.0 * np.abs(X[:, 1]))


def test_cost_of_one_manoeuvre_is_cost_bit_for_bit():
    """``cost_of`` (``_result``'s price of the decision) against ``cost`` on random and edge manoeuvres."""
    rng = np.random.default_rng(8)
    for k1, k2 in ((1.0, 2.0), (1.5, 3.0), (0.0, 0.7), (1e-3, 1e3)):
        f = random_problem(1, k1=k1, k2=k2).fitness
        X = np.vstack([rng.uniform(-8.0, 8.0, (500, 2)) * rng.choice([1e-9, 1e-3, 1.0, 1e3], (500, 1)),
                       [[0.0, 0.0], [-0.0, -0.0], [-0.0, 0.3], [5e-324, -5e-324], [1e300, -1e300], [-2.5, math.pi]]])
        want = f.cost(X)
        for x, w in zip(X.tolist(), want.tolist()):
            got = f.cost_of(x[0], x[1])
            assert type(got) is float and got.hex() == w.hex()


@pytest.mark.parametrize("seed", range(6))
def test_every_feasible_point_costs_less_than_every_infeasible_one(seed):
    p = random_problem(seed, 8)
    X = random_x(p, 4000, seed)
    f = p.fitness(X)
    v = p.fitness.violation(X)
    feas = v <= 0.0
    assert f.shape == (4000,)
    if feas.any() and (~feas).any():
        assert f[feas].max() < f[~feas].min()
    assert np.allclose(f[feas], p.fitness.cost(X[feas]))


@pytest.mark.parametrize("seed", range(6))
def test_vectorised_equals_row_by_row(seed):
    p = random_problem(seed, 6)
    X = random_x(p, 50, seed + 100)
    f = p.fitness(X)
    rows = np.array([p.fitness(X[i:i + 1])[0] for i in range(50)])
    assert np.array_equal(f, rows)


@pytest.mark.skipif(not _kernels.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("seed", range(8))
def test_compiled_kernel_matches_numpy_reference(seed):
    p = random_problem(seed, 10, rule8_min_course_change_rad=D(20) if seed % 2 else 0.0)
    X = random_x(p, 3000, seed)
    v_kernel = p.fitness.violation(X)
    v_numpy = p.fitness.violation_numpy(X)
    assert np.allclose(v_kernel, v_numpy, rtol=1e-9, atol=1e-9)
    assert np.array_equal(v_kernel > 0, v_numpy > 0)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000))
def test_points_called_feasible_are_clear_by_sampling(seed):
    """Exact model: a manoeuvre with zero violation keeps every target's safety ellipse clear over
    the horizon (checked by sampling the relative trajectories)."""
    p = random_problem(seed, 4)
    s = p.settings
    X = random_x(p, 300, seed)
    ok = X[p.fitness.violation(X) <= 0.0][:20]
    t = np.linspace(0.0, s.horizon_s, 3001)
    for dv, dc in ok:
        ux, uy = velocity_xy(p.c0 + dc, p.v0 + dv)
        for i, tg in enumerate(p.targets):
            a, b = ellipse_semi_axes(tg.length_m, tg.beam_m, s.safety_radius_m)
            vx, vy = velocity_xy(tg.course_rad, tg.speed_mps)
            Lx, Ly = p.arrays.Lx[i], p.arrays.Ly[i]
            if p.arrays.inside[i]:
                continue
            rx, ry = -Lx + (ux - vx) * t, -Ly + (uy - vy) * t
            from service.decision.frames import compass_to_paper
            xe, ye = to_ellipse_frame(rx, ry, 0.0, 0.0, compass_to_paper(tg.course_rad))
            assert np.min((xe / a) ** 2 + (ye / b) ** 2) >= 1.0 - 1e-6


def head_on():
    return build_problem(OwnShip(0.0, 0.0, 0.0, 5.0), [Target("t", 1000.0, 0.0, math.pi, 5.0)], DecisionSettings())


def test_side_constraint_head_on_forbids_port_pass():
    p = head_on()
    f = p.fitness
    # 30 deg to port is clear of the circle but passes starboard-to-starboard, and turns to port
    assert f.violation(np.array([[0.0, -D(30)]]))[0] > 0.0
    assert f.violation(np.array([[0.0, D(30)]]))[0] == 0.0
    assert f.violation(np.array([[0.0, 0.0]]))[0] > 0.0
    # with the side rule alone (no turn rule), a clear port pass inside the risk gate is still a violation
    assert f.clearance(np.array([[0.0, -D(10)]]), f.tc)[0][0, 0] >= 1.0
    f.turn_min = False
    if f.use_kernel:
        f._pack()
    assert f.target_violations(np.array([[0.0, -D(10)]]), f.tc)[0, 0] > 0.0   # DCPA 87 m: clear but inside the gate
    assert f.violation(np.array([[0.0, -D(10)]]))[0] > 0.0


def test_linearised_model_eq24():
    p = build_problem(OwnShip(0.0, 0.0, 0.0, 5.0), [Target("t", 1000.0, 0.0, math.pi, 5.0)],
                      DecisionSettings(constraint_model="linearised"))
    f = p.fitness
    assert p.arrays.lin[0]
    mu = math.asin(50.0 / 1000.0)
    # head-on: gamma = 0, v_UO = 10, phi = 0 -> d_gamma = v_U d_alpha / v_UO = -0.5 dc; need <= -mu
    need = mu / 0.5
    assert f.violation(np.array([[0.0, need * 1.01]]))[0] == 0.0
    assert f.violation(np.array([[0.0, need * 0.99]]))[0] > 0.0
    assert f.violation(np.array([[0.0, -need * 1.5]]))[0] > 0.0     # wrong side (and a port turn)


def test_rule8_minimum_alteration():
    s = DecisionSettings(rule8_min_course_change_rad=D(30))
    p = build_problem(OwnShip(0.0, 0.0, 0.0, 5.0), [Target("t", 1000.0, 0.0, math.pi, 5.0)], s)
    assert p.fitness.violation(np.array([[0.0, D(10)]]))[0] > 0.0
    assert p.fitness.violation(np.array([[0.0, D(31)]]))[0] == 0.0


def test_inside_ellipse_requires_opening():
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    p = build_problem(own, [Target("t", 20.0, 0.0, 0.0, 0.0)], DecisionSettings())   # 20 m ahead, inside
    assert p.arrays.inside[0] and p.in_cone[0] and p.risk[0]
    f = p.fitness
    assert f.violation(np.array([[0.0, 0.0]]))[0] > 0.0           # heading at it
    assert f.violation(np.array([[0.0, D(90)]]))[0] > 0.0          # tangential: not opening
    p2 = build_problem(OwnShip(0.0, 0.0, math.pi, 5.0), [Target("t", 20.0, 0.0, 0.0, 0.0)], DecisionSettings())
    assert p2.fitness.violation(np.array([[0.0, 0.0]]))[0] == 0.0  # heading away: opening


@pytest.mark.skipif(not _kernels.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("seed", range(5))
def test_compiled_assessment_matches_numpy_reference(seed):
    from service.decision.decide import _assess_numpy, _target_matrix
    p = random_problem(seed, 30)
    ref = _assess_numpy(_target_matrix(p.targets), p.own, p.settings)
    got = p.matrix.copy()
    got[12] = 0.0       # the side row is filled in after classification
    assert np.allclose(got, ref, rtol=1e-9, atol=1e-9)


@pytest.mark.skipif(not _kernels.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("seed", range(5))
def test_compiled_safety_score_matches_numpy_reference(seed):
    p = random_problem(seed, 12)
    X = random_x(p, 500, seed)
    assert np.allclose(p.fitness.safety_score(X), p.fitness.safety_score_numpy(X), rtol=1e-9, atol=1e-12)


def test_rule8_minimum_course_alteration_alone_binds_on_either_side():
    """Overtaking (either side allowed: no turn restriction) with only Rule 8's readily apparent
    course alteration on: 10 deg either way is too small, 35 deg and no alteration at all are fine
    (the numpy path and the compiled one alike)."""
    s = DecisionSettings(rule8_min_course_change_rad=D(30), rule8_min_speed_change_frac=0.0)
    p = build_problem(OwnShip(0.0, 0.0, 0.0, 5.0), [Target("o", 300.0, 0.0, 0.0, 2.5)], s)
    f = p.fitness
    assert not (f.turn_min or f.turn_max)                       # the premise: no side of turn imposed
    X = np.array([[0.0, D(10)], [0.0, -D(10)], [0.0, D(35)], [0.0, -D(35)], [-1.0, 0.0]])
    g = f.global_violations(X)
    assert list(g[:2] > 0.0) == [True, True] and list(g[2:]) == [0.0, 0.0, 0.0]
    assert g[0] == pytest.approx(1e-3 + D(20))
    assert np.array_equal(f.violation_numpy(X) > 0.0, f.violation(X) > 0.0)


def test_with_no_vessel_around_every_manoeuvre_is_infinitely_safe():
    p = build_problem(OwnShip(0.0, 0.0, 0.0, 5.0), [], DecisionSettings())
    X = np.array([[0.0, 0.0], [-1.0, D(30)]])
    assert list(p.fitness.safety_score(X)) == [np.inf, np.inf]
    assert list(p.fitness.safety_score_numpy(X)) == [np.inf, np.inf]
