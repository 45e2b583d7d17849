"""Tests of service.decision.optimize (ICS, CS, PSO) and service.decision.testfunctions."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from service.decision import testfunctions as tf
from service.decision.optimize import (
    DEFAULTS,
    METHODS,
    OptimizeResult,
    ics_step_size,
    levy_mantegna,
    minimize,
    mutation_indices,
)

SPHERE_BOUNDS = [(-5.12, 5.12)] * 2


class CountingFun:
    """Vectorised objective that records every call's row count and every point it saw."""

    def __init__(self, f):
        self.f = f
        self.rows = 0
        self.calls = 0
        self.points: list[np.ndarray] = []

    def __call__(self, x):
        assert x.ndim == 2
        self.rows += x.shape[0]
        self.calls += 1
        self.points.append(x.copy())
        return self.f(x)


# ----------------------------------------------------------------------------- test functions


@pytest.mark.parametrize("key", sorted(tf.TEST_FUNCTIONS))
@pytest.mark.parametrize("d", [1, 2, 5])
def test_testfunctions_zero_at_origin(key, d):
    F = tf.get(key)
    v = F.fun(np.zeros((3, d)))
    assert v.shape == (3,)
    np.testing.assert_allclose(v, 0.0, atol=1e-15)
    # strictly positive away from the optimum
    rng = np.random.default_rng(0)
    x = rng.uniform(F.low, F.high, size=(200, d))
    x = x[np.linalg.norm(x, axis=1) > 1e-3]
    assert np.all(F.fun(x) > 0.0)


def test_testfunctions_known_values_and_bounds():
    assert tf.sphere(np.array([[1.0, 2.0]]))[0] == pytest.approx(5.0)
    # standard Ackley at (1, 0): -20 exp(-0.2 sqrt(1/2)) - exp((cos 2pi + 1)/2) + 20 + e
    expect = -20 * np.exp(-0.2 * np.sqrt(0.5)) - np.exp(1.0) + 20 + np.e
    assert tf.ackley(np.array([[1.0, 0.0]]))[0] == pytest.approx(expect)
    # the paper variant uses cos(2 pi x / D): at x = (1, 0), D = 2 -> cos(pi) = -1
    expect_p = -20 * np.exp(-0.2 * np.sqrt(0.5)) - np.exp((-1.0 + 1.0) / 2) + 20 + np.e
    assert tf.ackley(np.array([[1.0, 0.0]]), variant="paper")[0] == pytest.approx(expect_p)
    assert tf.ackley_paper(np.zeros((1, 2)))[0] == pytest.approx(0.0, abs=1e-15)
    assert tf.griewank(np.array([[0.0, 0.0]]))[0] == 0.0
    # Schaffer F6 first ring of local minima is ~0.0097 near r ~ pi
    r = np.linspace(2.5, 3.5, 2001)
    ring = tf.schaffer_f6(np.c_[r, np.zeros_like(r)]).min()
    assert 0.009 < ring < 0.0100
    # 1-D input -> scalar
    assert np.ndim(tf.sphere(np.array([3.0, 4.0]))) == 0
    assert tf.get("Sphere").bounds(3) == [(-5.12, 5.12)] * 3
    assert tf.get("ackley").bounds() == [(-32.0, 32.0)] * 2
    assert tf.get("griewank").bounds()[0] == (-600.0, 600.0)
    assert tf.get("schaffer").bounds()[0] == (-10.0, 10.0)
    with pytest.raises(ValueError, match="unknown test function"):
        tf.get("rastrigin")
    with pytest.raises(ValueError, match="variant"):
        tf.ackley(np.zeros((1, 2)), variant="bogus")


# ----------------------------------------------------------------------------- result / API


def test_result_is_frozen_dataclass():
    r = minimize(tf.sphere, SPHERE_BOUNDS, iterations=5, rng=0)
    assert isinstance(r, OptimizeResult)
    assert dataclasses.is_dataclass(r)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.fun = 1.0  # type: ignore[misc]
    assert r.method == "ics" and r.success and r.nit == 5
    assert r.x.shape == (2,) and r.history.shape == (5,)
    assert r.fun == tf.sphere(r.x[None, :])[0]


def test_reexport_from_package():
    import service.decision as dec

    assert dec.minimize is minimize


@pytest.mark.parametrize("method", METHODS)
def test_seed_repeatability(method):
    F = tf.get("ackley")
    a = minimize(F.fun, F.bounds(), method=method, iterations=40, rng=123)
    b = minimize(F.fun, F.bounds(), method=method, iterations=40, rng=np.random.default_rng(123))
    c = minimize(F.fun, F.bounds(), method=method, iterations=40, rng=124)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.fun == b.fun and a.nfev == b.nfev
    np.testing.assert_array_equal(a.history, b.history)
    assert not (np.array_equal(a.x, c.x) and np.array_equal(a.history, c.history))


@pytest.mark.parametrize("method,opts", [("ics", {}), ("ics", {"ext_restart": 2}), ("cs", {}),
                                         ("ics", {"discovery": "worst"})])
def test_int_seed_reuses_its_draws_and_gives_the_fresh_generator_result(method, opts):
    """An int seed's random numbers are drawn once per (seed, shape, options) and reused (decide()
    calls minimize() every cycle with the same seed); every call equals a run on a new
    default_rng(seed), also with ext_restart draws after the cached ones, and in a nested call."""
    from service.decision import optimize as O
    F = tf.get("griewank")
    O._DRAWS.clear()
    ref = minimize(F.fun, F.bounds(), method=method, population=6, iterations=12, rng=np.random.default_rng(5), **opts)
    assert not O._DRAWS                                  # a Generator is never cached
    for _ in range(3):
        r = minimize(F.fun, F.bounds(), method=method, population=6, iterations=12, rng=5, **opts)
        np.testing.assert_array_equal(r.x, ref.x)
        np.testing.assert_array_equal(r.history, ref.history)
        assert r.nfev == ref.nfev
    assert len(O._DRAWS) == 1
    inner = []

    def nested(X):      # an objective that runs minimize with the same seed inside
        inner.append(minimize(F.fun, F.bounds(), method=method, population=6, iterations=12, rng=5, **opts).fun)
        return F.fun(X)

    r = minimize(nested, F.bounds(), method=method, population=6, iterations=12, rng=5, **opts)
    assert r.fun == ref.fun and np.array_equal(r.history, ref.history)
    assert inner and all(v == ref.fun for v in inner)


def test_fresh_rng_when_none():
    a = minimize(tf.sphere, SPHERE_BOUNDS, iterations=3, rng=None)
    b = minimize(tf.sphere, SPHERE_BOUNDS, iterations=3, rng=None)
    assert not np.array_equal(a.x, b.x)


@pytest.mark.parametrize("method", METHODS)
def test_converges_on_sphere(method):
    r = minimize(tf.sphere, SPHERE_BOUNDS, method=method, iterations=200, rng=7)
    assert r.fun < 1e-6
    assert np.all(np.abs(r.x) < 1e-3)


def test_ics_reaches_high_precision_on_sphere_and_ackley():
    s = minimize(tf.sphere, SPHERE_BOUNDS, iterations=100, rng=1)
    assert s.fun < 1e-18
    a = minimize(tf.ackley, tf.get("ackley").bounds(), iterations=100, rng=1)
    assert a.fun < 1e-13


@pytest.mark.parametrize("method", METHODS)
def test_bounds_respected(method):
    # optimum outside the box at (10, -10): the optimizer must press against the bounds, never beyond
    bounds = [(-1.0, 2.0), (0.5, 3.0), (-4.0, -3.5)]
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    target = np.array([10.0, -10.0, 0.0])
    f = CountingFun(lambda x: np.sum((x - target) ** 2, axis=1))
    r = minimize(f, bounds, method=method, iterations=60, rng=3)
    pts = np.concatenate(f.points)
    assert np.all(pts >= lo) and np.all(pts <= hi)
    np.testing.assert_allclose(r.x, [2.0, 0.5, -3.5], atol=1e-3)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("iterations", [0, 1, 17])
def test_nfev_counted_exactly(method, iterations):
    f = CountingFun(tf.sphere)
    r = minimize(f, SPHERE_BOUNDS, method=method, population=12, iterations=iterations, rng=5)
    assert r.nfev == f.rows
    assert r.nit == iterations == r.history.size
    assert f.rows >= 12  # at least the initial population
    if method == "pso":
        assert r.nfev == 12 * (iterations + 1)


def test_fun_called_vectorised_once_per_step():
    f = CountingFun(tf.sphere)
    minimize(f, SPHERE_BOUNDS, method="ics", population=30, iterations=10, rng=0)
    # initial population + at most 3 population evaluations per iteration (steps 2, 3, 4)
    # + one call for the ext_local probes (+ a restart now and then)
    assert f.calls <= 1 + 4 * 10 + 1
    g = CountingFun(tf.sphere)
    minimize(g, SPHERE_BOUNDS, method="ics", population=30, iterations=10, rng=0, ext_local=0, ext_restart=0,
             ext_mid=0.0)
    assert g.calls <= 1 + 3 * 10
    assert max(p.shape[0] for p in f.points) == 30


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("key", ["ackley", "griewank", "schaffer"])
def test_history_monotone_non_increasing(method, key):
    F = tf.get(key)
    r = minimize(F.fun, F.bounds(), method=method, iterations=80, rng=11)
    assert np.all(np.diff(r.history) <= 0.0)
    assert r.history[-1] == r.fun


@pytest.mark.parametrize("method", METHODS)
def test_callback_early_stop(method):
    seen = []

    def cb(xk, fk, nit):
        seen.append((xk.copy(), fk, nit))
        return nit >= 7

    f = CountingFun(tf.sphere)
    r = minimize(f, SPHERE_BOUNDS, method=method, iterations=100, rng=0, callback=cb)
    assert r.nit == 7 and len(seen) == 7
    assert [s[2] for s in seen] == list(range(1, 8))
    assert r.history.size == 7
    assert seen[-1][1] == r.fun
    np.testing.assert_array_equal(seen[-1][0], r.x)
    assert r.nfev == f.rows
    assert "callback" in r.message
    # callback values are the running best (non-increasing)
    assert all(seen[i + 1][1] <= seen[i][1] for i in range(6))


@pytest.mark.parametrize("method", ["ics", "cs"])
def test_x0_seeded_optimum_never_lost(method):
    # a deceptive function: a narrow global well at (0.3, -0.2) that random search would not find
    c = np.array([0.3, -0.2])

    def f(x):
        d2 = np.sum((x - c) ** 2, axis=1)
        return np.where(d2 < 1e-10, -1.0, 0.0) + 1e-3 * np.sum(x ** 2, axis=1)

    bounds = [(-5.0, 5.0)] * 2
    best = f(c[None, :])[0]
    for seed in range(3):
        r = minimize(f, bounds, method=method, iterations=30, rng=seed, x0=c[None, :])
        assert r.fun <= best
        assert r.fun < -0.5
        assert np.all(r.history <= best)
    unseeded = minimize(f, bounds, method=method, iterations=30, rng=0)
    assert unseeded.fun > -0.5


def test_x0_seeding_pso_and_shapes():
    c = np.array([1.0, 1.0])
    r = minimize(tf.sphere, SPHERE_BOUNDS, method="pso", iterations=1, rng=0,
                 x0=np.zeros(2))  # (d,) accepted
    assert r.fun == 0.0
    r = minimize(tf.sphere, SPHERE_BOUNDS, iterations=0, rng=0, x0=np.stack([c, 2 * c]))
    assert r.fun <= 2.0
    with pytest.raises(ValueError, match="x0"):
        minimize(tf.sphere, SPHERE_BOUNDS, x0=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="x0"):
        minimize(tf.sphere, SPHERE_BOUNDS, population=4, x0=np.zeros((5, 2)))
    with pytest.raises(ValueError, match="x0"):
        minimize(tf.sphere, SPHERE_BOUNDS, x0=np.array([[np.nan, 0.0]]))


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize("bounds, match", [
    ([], "bounds"),
    ([(1.0, 0.0)], "low < high"),
    ([(0.0, 0.0)], "low < high"),
    ([(0.0, 1.0, 2.0)], "pairs"),
    ([(0.0, np.inf)], "finite"),
    ("abc", "bounds"),
])
def test_bad_bounds(bounds, match):
    with pytest.raises(ValueError, match=match):
        minimize(tf.sphere, bounds)


@pytest.mark.parametrize("method, opts, match", [
    ("ics", {"pa": 1.5}, "pa"),
    ("ics", {"K": 0.0}, "K"),
    ("ics", {"pcr": -0.1}, "pcr"),
    ("ics", {"alpha_min": 2.0, "alpha_max": 1.0}, "alpha_min"),
    ("ics", {"alpha_max": -1.0}, "alpha_max"),
    ("ics", {"gamma": -3.0}, "gamma"),
    ("ics", {"beta": 2.0}, "beta"),
    ("ics", {"beta": "x"}, "beta"),
    ("ics", {"alpha": 0.01}, "unknown option"),
    ("ics", {"ext_restart": -1}, "ext_restart"),
    ("ics", {"ext_local": 1.5}, "ext_local"),
    ("ics", {"ext_local": 30}, "ext_local"),
    ("ics", {"ext_mid": -0.1}, "ext_mid"),
    ("ics", {"ext_mid": 1.5}, "ext_mid"),
    ("ics", {"ext_mid": "half"}, "ext_mid"),
    ("ics", {"ext_mid": float("nan")}, "ext_mid"),
    ("ics", {"ext_restart_rtol": 2.0}, "ext_restart_rtol"),
    ("ics", {"discovery": "all"}, "discovery"),
    ("cs", {"discovery": "some"}, "discovery"),
    ("cs", {"alpha": 0.0}, "alpha"),
    ("cs", {"pcr": 0.2}, "unknown option"),
    ("cs", {"pa": float("nan")}, "pa"),
    ("pso", {"c1": -1.0}, "c1"),
    ("pso", {"vmax_frac": 0.0}, "vmax_frac"),
    ("pso", {"w_start": 3.0}, "w_start"),
    ("pso", {"pa": 0.25}, "unknown option"),
])
def test_bad_options(method, opts, match):
    with pytest.raises(ValueError, match=match):
        minimize(tf.sphere, SPHERE_BOUNDS, method=method, iterations=2, rng=0, **opts)


def test_bad_arguments():
    with pytest.raises(ValueError, match="method"):
        minimize(tf.sphere, SPHERE_BOUNDS, method="ga")
    with pytest.raises(ValueError, match="population"):
        minimize(tf.sphere, SPHERE_BOUNDS, method="ics", population=3)
    with pytest.raises(ValueError, match="population"):
        minimize(tf.sphere, SPHERE_BOUNDS, method="cs", population=1)
    with pytest.raises(ValueError, match="iterations"):
        minimize(tf.sphere, SPHERE_BOUNDS, iterations=-1)
    with pytest.raises(ValueError, match="rng"):
        minimize(tf.sphere, SPHERE_BOUNDS, rng="seed")
    with pytest.raises(ValueError, match="callback"):
        minimize(tf.sphere, SPHERE_BOUNDS, callback=3)
    with pytest.raises(ValueError, match="shape"):
        minimize(lambda x: np.zeros(x.shape[0] + 1), SPHERE_BOUNDS, iterations=1)
    assert set(DEFAULTS) == set(METHODS)


def test_nan_objective_is_never_selected():
    def f(x):
        v = np.sum(x ** 2, axis=1)
        return np.where(x[:, 0] > 0.0, np.nan, v)

    r = minimize(f, SPHERE_BOUNDS, iterations=30, rng=0)
    assert np.isfinite(r.fun) and r.x[0] <= 0.0 and r.success
    r = minimize(lambda x: np.full(x.shape[0], np.nan), SPHERE_BOUNDS, iterations=3, rng=0)
    assert not r.success and "finite" in r.message


# ----------------------------------------------------------------------------- building blocks


@pytest.mark.parametrize("n", [4, 5, 30])
def test_mutation_indices_distinct_and_not_i(n):
    rng = np.random.default_rng(0)
    R = mutation_indices(rng, n, size=400)
    assert R.shape == (400, n, 3)
    i = np.arange(n)[None, :]
    r1, r2, r3 = R[..., 0], R[..., 1], R[..., 2]
    assert np.all((r1 != r2) & (r1 != r3) & (r2 != r3))
    assert np.all((r1 != i) & (r2 != i) & (r3 != i))
    assert R.min() >= 0 and R.max() < n
    # every allowed index is used in every role (uniform enough)
    for k in range(3):
        counts = np.bincount(R[..., k][:, 0], minlength=n)
        assert counts[0] == 0 and np.all(counts[1:] > 0)
    single = mutation_indices(np.random.default_rng(1), n)
    assert single.shape == (n, 3)
    with pytest.raises(ValueError):
        mutation_indices(rng, 3)


def test_levy_mantegna_is_symmetric_and_heavy_tailed():
    L = levy_mantegna(np.random.default_rng(0), 1.5, (200_000,))
    assert abs(np.median(L)) < 0.01
    # heavier tails than a normal with the same interquartile range
    q25, q75 = np.percentile(L, [25, 75])
    sigma_equiv = (q75 - q25) / 1.349
    assert np.mean(np.abs(L) > 5 * sigma_equiv) > 1e-3


def test_ics_step_size_eq20_decreases():
    T = 100
    a = ics_step_size(np.arange(1, T + 1), T, alpha_max=1.0, alpha_min=0.01, gamma=3.0)
    assert np.all(np.diff(a) < 0)
    assert 0.01 < a[-1] < a[0] < 1.0
    # half-way between min and max at t = T/3
    mid = ics_step_size(T / 3, T, 1.0, 0.01, 3.0)
    assert mid == pytest.approx(0.01 + 0.99 / 2)


@pytest.mark.parametrize("opts", [
    {"ext_local": 0, "ext_restart": 0, "ext_mid": 0.0},   # the paper-only ICS
    {"ext_local": 0, "ext_restart": 0},          # ext_mid only
    {"ext_mid": 0.0},                            # ext_local + ext_restart (the previous default)
    {"ext_mid": 1.0, "ext_local": 0},            # N - 1 midpoints per iteration
    {"discovery": "nest"},
    {"discovery": "worst"},
    {"levy_normal": True},
    {"ext_local": 3, "ext_restart": 5},
])
def test_ics_variants_converge_count_and_stay_monotone(opts):
    f = CountingFun(tf.sphere)
    r = minimize(f, SPHERE_BOUNDS, iterations=120, rng=2, **opts)
    assert r.fun < 1e-10
    assert r.nfev == f.rows
    assert np.all(np.diff(r.history) <= 0.0)
    pts = np.concatenate(f.points)
    assert np.all(np.abs(pts) <= 5.12)


def test_ext_restart_redraws_population_but_keeps_best():
    # a flat function stalls at once: every ext_restart iterations the N-1 other nests are redrawn
    calls = []

    def flat(x):
        calls.append(x.shape[0])
        return np.ones(x.shape[0])

    r = minimize(flat, SPHERE_BOUNDS, population=10, iterations=25, rng=0, ext_local=0, ext_restart=5)
    assert calls.count(9) >= 4          # restarts evaluate the 9 redrawn nests
    assert r.fun == 1.0 and np.all(r.history == 1.0)
    r0 = minimize(flat, SPHERE_BOUNDS, population=10, iterations=25, rng=0, ext_local=0, ext_restart=0)
    assert r.nfev > r0.nfev


def test_ics_paper_only_differs_from_default():
    F = tf.get("schaffer")
    a = minimize(F.fun, F.bounds(), iterations=60, rng=4)
    b = minimize(F.fun, F.bounds(), iterations=60, rng=4, ext_local=0, ext_restart=0, ext_mid=0.0)
    assert a.nfev != b.nfev


# ----------------------------------------------------------------------------- ext_mid


def test_ext_mid_default_on_and_counts_round_fraction_of_population():
    assert DEFAULTS["ics"]["ext_mid"] == 0.5
    calls = []

    def flat(x):
        calls.append(x.shape[0])
        return np.ones(x.shape[0])

    # population 30, ext_local 1, ext_mid 0.5: one extra call per iteration (the last one) with
    # 1 + 15 rows
    for seed in range(3):
        calls.clear()
        minimize(flat, SPHERE_BOUNDS, population=30, iterations=1, rng=seed, ext_restart=0)
        assert calls[-1] == 16
        calls.clear()
        minimize(flat, SPHERE_BOUNDS, population=30, iterations=1, rng=seed, ext_restart=0, ext_local=0,
                 ext_mid=0.2)
        assert calls[-1] == 6
        # capped at N - 1 midpoints
        calls.clear()
        minimize(flat, SPHERE_BOUNDS, population=4, iterations=1, rng=seed, ext_restart=0, ext_local=0,
                 ext_mid=1.0)
        assert calls[-1] == 3
    # a small population (decide(): 4 nests x 1 iteration) works with the defaults
    r = minimize(tf.sphere, SPHERE_BOUNDS, population=4, iterations=1, rng=0)
    assert r.nit == 1 and np.isfinite(r.fun)


def test_ext_mid_candidates_are_midpoints_of_distinct_nests():
    seen = []

    def rec(x):
        seen.append(x.copy())
        return tf.sphere(x)

    # ext_local off, ext_mid = 1.0 -> the 4th call (after init, Lévy, discovery, DE) holds N - 1
    # midpoints of the population as it was after the DE step
    minimize(rec, SPHERE_BOUNDS, population=6, iterations=1, rng=3, ext_local=0, ext_restart=0, ext_mid=1.0)
    mids = seen[-1]
    assert mids.shape == (5, 2)
    pts = np.concatenate(seen[:-1])
    # every midpoint is the mean of two different points evaluated earlier
    for m in mids:
        dist = np.abs((pts[:, None, :] + pts[None, :, :]) / 2.0 - m).max(axis=-1)
        i, j = np.nonzero(dist < 1e-12)
        assert np.any(np.abs(pts[i] - pts[j]).max(axis=-1) > 0.0)


def test_ext_mid_crosses_schaffer_rings_more_often():
    # Schaffer F6's local minima are concentric rings around the optimum; the midpoint of two
    # nests on opposite sides of a ring lands in the middle.  20 seeds, T = 100.
    F = tf.get("schaffer")
    seeds = range(100, 120)
    on = sum(minimize(F.fun, F.bounds(), iterations=100, rng=s).fun < 1e-8 for s in seeds)
    off = sum(minimize(F.fun, F.bounds(), iterations=100, rng=s, ext_mid=0.0).fun < 1e-8 for s in seeds)
    assert on > off
    assert on >= 14


def test_ext_mid_keeps_x0_and_monotone_history():
    F = tf.get("griewank")
    r = minimize(F.fun, F.bounds(), iterations=40, rng=9, x0=np.zeros(2))
    assert r.fun == 0.0
    r = minimize(F.fun, F.bounds(), iterations=80, rng=9)
    assert np.all(np.diff(r.history) <= 0.0)


def test_validated_options_are_memoised_but_never_shared():
    """minimize() memoises option validation (decide() calls it every cycle with the same options);
    the cached dict must not leak mutations between calls, and bad options still raise."""
    from service.decision import optimize as opt

    a = opt._check_options("ics", {"K": 0.5})
    a["K"] = 99.0
    b = opt._check_options("ics", {"K": 0.5})
    assert b["K"] == 0.5
    with pytest.raises(ValueError):
        opt._check_options("ics", {"K": -1.0})
    with pytest.raises(ValueError):
        opt._check_options("ics", {"K": -1.0})     # the failure is not cached as a success


def test_bounds_fast_path_checks_like_the_slow_path():
    from service.decision import optimize as opt

    lo, hi = opt._check_bounds(np.array([[-1.0, 1.0], [0.0, 2.0]]))
    assert lo.tolist() == [-1.0, 0.0] and hi.tolist() == [1.0, 2.0]
    for bad in (np.array([[1.0, -1.0]]), np.array([[0.0, np.inf]]), np.array([[np.nan, 1.0]])):
        with pytest.raises(ValueError):
            opt._check_bounds(bad)
