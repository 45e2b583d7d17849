"""The compiled fast path of decide() (cost-band scan, mesh screen, nested refinement, cached axes)
gives the same points as the numpy / sorted-table reference."""

import math

import numpy as np
import pytest

from service.decision import Action, DecisionSettings, OwnShip, Target, _kernels, _setup_kernel, build_problem, decide
from service.decision.frames import velocity_xy

import importlib

D = importlib.import_module("service.decision.decide")

needs_numba = pytest.mark.skipif(not _kernels.HAVE_NUMBA, reason="numba kernel not available")


def _encounter(rng, n):
    own = OwnShip(0.0, 0.0, float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(1.0, 8.0)))
    ux, uy = velocity_xy(own.course_rad, own.speed_mps)
    ts = []
    for i in range(n):
        vt, ct = float(rng.uniform(0.0, 8.0)), float(rng.uniform(0, 2 * math.pi))
        size = float(rng.uniform(10.0, 250.0)) if rng.random() < 0.5 else 0.0
        if i < min(n, 3):
            tc = rng.uniform(30.0, 250.0)
            vx, vy = velocity_xy(ct, vt)
            off = rng.normal(0.0, 60.0, 2)
            e, nn = (ux - vx) * tc + off[0], (uy - vy) * tc + off[1]
        else:
            e, nn = rng.uniform(-3000, 3000), rng.uniform(-3000, 3000)
        ts.append(Target(f"t{i}", float(nn), float(e), ct, vt, size, size / 6.0))
    return own, ts


def _problems(count, seed, n=6):
    rng = np.random.default_rng(seed)
    s = DecisionSettings()
    out = []
    for _ in range(20 * count):
        if len(out) >= count:
            break
        own, ts = _encounter(rng, int(rng.integers(1, n + 1)))
        p = build_problem(own, ts, s)
        if p.needs_action:
            out.append(p)
    return out


def test_axis_matches_unique_reference():
    rng = np.random.default_rng(1)
    for _ in range(300):
        lo = float(rng.uniform(-10, 0)) if rng.random() < 0.8 else -float(rng.integers(0, 10)) * 0.25
        hi = float(rng.uniform(0.01, 10)) if rng.random() < 0.8 else float(rng.integers(1, 10)) * 0.25
        step = float(rng.choice([0.25, 0.05, 0.1, 5 * math.pi / 180]))
        k0, k1 = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
        pts = np.arange(k0, k1 + 1, dtype=float) * step
        ref = np.unique(np.concatenate([[lo, hi], np.clip(pts, lo, hi)]))
        got = D._axis(lo, hi, step)
        assert got.shape == ref.shape and np.array_equal(got, ref)


@needs_numba
@pytest.mark.parametrize("lattice", [D._LATTICE, D._LATTICE_COARSE])
def test_band_scan_finds_the_first_feasible_point_of_the_sorted_lattice(lattice):
    checked_any = 0
    for p in _problems(25, 7):
        s, fit, B = p.settings, p.fitness, p.bounds
        span = max(float(s.max_speed_mps - s.min_speed_mps), float(math.ceil(max(abs(B[0, 0]), abs(B[0, 1])))))
        lat = float(s.max_course_change_rad), span, float(s.k1), float(s.k2)
        P, pc, K, dc_axis = D._sorted_lattice(*lattice, *lat)
        dv_axis, dc_ax2 = D._lattice(*lattice, lat[0], lat[1])
        assert np.array_equal(dc_axis, dc_ax2)
        c = fit.c0 + dc_axis
        for cmax in (0.3, 1.5, 4.0, math.inf):
            i, _ = fit.scan(P, pc, cmax, K, dc_axis)
            out = np.empty(3)
            found, n = _kernels.scan_bands(float(lattice[1]), float(lattice[0]), (dv_axis.size - 1) // 2,
                                           (dc_axis.size - 1) // 2, np.sin(c), np.cos(c), float(cmax),
                                           fit._box, fit._prm, fit._tm, out)
            assert bool(found) == (i >= 0)
            if found:
                checked_any += 1
                assert out[0] == P[i, 0] and out[1] == P[i, 1]
                assert out[2] == pc[i]
    assert checked_any > 10


@needs_numba
def test_mesh_screen_and_refine_match_the_numpy_reference():
    for p in _problems(25, 11):
        fit, B, s = p.fitness, p.bounds, p.settings
        gv = D._axis(float(B[0, 0]), float(B[0, 1]), s.sweep_speed_step_mps)
        gc = D._axis(float(B[1, 0]), float(B[1, 1]), s.sweep_course_step_rad)
        G = D._mesh(gv, gc)
        f_k, seeds_k = D._mesh_screen(fit, gv, gc)
        f_ref = fit(G)                                   # full penalised values
        feas = f_ref < fit.P0
        assert np.array_equal(f_k < fit.P0, feas)
        assert np.array_equal(f_k[feas], f_ref[feas])    # exact for feasible points
        assert np.all(f_k[~feas] >= fit.P0)
        assert np.array_equal(f_k, f_ref)                # the full sum: the same values everywhere
        for j, m in zip(seeds_k[1:], (G[:, 1] < -1e-12, np.abs(G[:, 1]) <= 1e-12, G[:, 1] > 1e-12)):
            mm = m & feas
            assert j == (int(np.flatnonzero(mm)[np.argmin(f_ref[mm])]) if mm.any() else -1)
        if feas.any():
            assert f_k[seeds_k[0]] == f_ref.min()
            # refinement: compiled == nested numpy grids
            x = G[int(np.argmin(f_ref))].copy()
            bf, bx = float(f_ref.min()), x.copy()
            for hc, hv, sc, sv in D._REFINE:
                Z = D._local(bx, B, hc, hv, sc, sv)
                zv, zc = D._local_axes(bx, B, hc, hv, sc, sv)
                assert np.array_equal(Z, D._mesh(zv, zc))
                fz = fit(Z)
                k = int(np.argmin(fz))
                if fz[k] < bf:
                    bf, bx = float(fz[k]), Z[k].copy()
            out = np.empty(3)
            n = _kernels.refine(x, float(f_ref.min()), fit._box, D._REFINE_ARR, fit._prm, fit._tm, out)
            assert n == sum(D._offsets(*r).shape[0] for r in D._REFINE)
            assert out[2] == bf and out[0] == bx[0] and out[1] == bx[1]


def test_numpy_fallback_same_decisions_on_random_encounters(monkeypatch, numpy_path):
    rng = np.random.default_rng(5)
    cases = []
    while len(cases) < 12:
        own, ts = _encounter(rng, int(rng.integers(1, 6)))
        if build_problem(own, ts, DecisionSettings()).needs_action:
            cases.append((own, ts))
    fast = [decide(o, t) for o, t in cases]
    numpy_path()
    slow = [decide(o, t) for o, t in cases]
    assert sum(a.action is Action.AVOID for a in fast) >= 6
    for a, b in zip(fast, slow):
        assert a.action is b.action
        assert a.cost == pytest.approx(b.cost, abs=1e-6)
        assert a.delta_course_rad == pytest.approx(b.delta_course_rad, abs=1e-6)
        assert a.delta_speed_mps == pytest.approx(b.delta_speed_mps, abs=1e-6)


def test_validation_cache_still_rejects_bad_settings_and_keeps_ics_running():
    good = DecisionSettings()
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    d = decide(own, [Target("h", 1000.0, 0.0, math.pi, 5.0)], good)
    d2 = decide(own, [Target("h", 1000.0, 0.0, math.pi, 5.0)], good)
    assert d.optimizer.method == "ics" and d.optimizer.nfev > 0 and d.optimizer.nit >= 1
    assert (d.course_rad, d.speed_mps, d.optimizer.nfev) == (d2.course_rad, d2.speed_mps, d2.optimizer.nfev)
    for _ in range(2):   # a bad object is never remembered as valid
        with pytest.raises(ValueError, match="settings.k1"):
            decide(own, [], DecisionSettings(k1=-1.0))
    with pytest.raises(ValueError, match="settings.population"):
        decide(own, [], DecisionSettings(population=4.0))


def test_emergency_pick_equals_lexsort_reference():
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    ts = [Target(f"w{k}", 120.0 * math.cos(k * math.pi / 6), 120.0 * math.sin(k * math.pi / 6),
                 k * math.pi / 6 + math.pi, 6.0) for k in range(12)]
    d = decide(own, ts)
    assert d.action is Action.EMERGENCY
    p = build_problem(own, ts, DecisionSettings())
    fit, B = p.fitness, p.bounds
    G = D.coarse_grid(B, p.settings.sweep_course_step_rad, p.settings.sweep_speed_step_mps)

    def pick_ref(X):
        sc = np.round(fit.safety_score(X), 9)
        k = np.lexsort((fit.cost(X), -sc))[0]
        return X[k]

    x = pick_ref(G)
    for hc, hv, sc, sv in ((5.0 * D._DEG, 0.25, 0.5 * D._DEG, 0.05),) + D._REFINE:
        x = pick_ref(np.vstack([D._local(x, B, hc, hv, sc, sv), x[None, :]]))
    got = D._emergency(p, (D._axis(float(B[0, 0]), float(B[0, 1]), p.settings.sweep_speed_step_mps),
                           D._axis(float(B[1, 0]), float(B[1, 1]), p.settings.sweep_course_step_rad)), [])
    assert np.array_equal(got, x)


@needs_numba
@pytest.mark.parametrize("method,pop,iters,opts", [
    ("ics", 4, 1, {}),                                         # decide()'s adaptive budget
    ("ics", 8, 5, {}),
    ("ics", 30, 60, {}),                                       # several blocks of history
    ("ics", 12, 40, {"ext_restart": 4}),                       # restarts redrawn between kernel calls
    ("ics", 6, 10, {"ext_local": 0, "ext_mid": 0, "ext_restart": 0}),   # the paper-only ICS
    ("ics", 10, 10, {"discovery": "nest"}),
    ("cs", 10, 20, {}),
])
def test_compiled_cuckoo_loop_is_bit_identical_to_the_python_loop(method, pop, iters, opts):
    """minimize() on the compiled fitness (Fitness.compiled_penalised) runs its iterations in
    _kernels.cuckoo_block; a plain Python wrapper of the same fitness takes the numpy loop.
    Same random numbers, same arithmetic: the same x, fun, nfev and history, bit for bit."""
    from service.decision._cuckoo import _compiled_objective
    from service.decision.optimize import minimize
    rng = np.random.default_rng(11)
    for p in _problems(12, 5, n=8):
        fit = p.fitness
        assert _compiled_objective(fit) is not None
        python_loop = lambda X, fit=fit: fit(X)   # noqa: E731 - no compiled_penalised attribute
        assert _compiled_objective(python_loop) is None
        seed = int(rng.integers(1 << 30))
        x0 = rng.uniform(p.bounds[:, 0], p.bounds[:, 1], (min(3, pop), 2))
        a = minimize(python_loop, p.bounds, method=method, population=pop, iterations=iters,
                     rng=np.random.default_rng(seed), x0=x0, **opts)      # fresh draws, Python loop
        b = minimize(fit, p.bounds, method=method, population=pop, iterations=iters, rng=seed, x0=x0, **opts)
        assert np.array_equal(a.x, b.x) and a.fun == b.fun, (a, b)
        assert a.nfev == b.nfev and a.nit == b.nit == iters
        assert np.array_equal(a.history, b.history)


@needs_numba
def test_compiled_cuckoo_loop_is_not_used_with_a_callback_or_worst_discovery():
    """The callback and the "worst" discovery mode are Python-loop features: results still equal."""
    from service.decision.optimize import minimize
    p = _problems(1, 9)[0]
    seen = []
    a = minimize(p.fitness, p.bounds, population=8, iterations=6, rng=3, callback=lambda x, f, k: seen.append(k))
    b = minimize(lambda X: p.fitness(X), p.bounds, population=8, iterations=6, rng=3)
    assert seen == [1, 2, 3, 4, 5, 6] and a.fun == b.fun and np.array_equal(a.history, b.history)
    a = minimize(p.fitness, p.bounds, population=8, iterations=6, rng=3, discovery="worst")
    b = minimize(lambda X: p.fitness(X), p.bounds, population=8, iterations=6, rng=3, discovery="worst")
    assert a.fun == b.fun and a.nfev == b.nfev


@needs_numba
@pytest.mark.parametrize("profile", ["colregs", "paper"])
def test_compiled_classify_matches_colregs_classify(profile):
    """_setup_kernel.classify (used by Problem) == colregs.classify, including the sector boundaries
    (bearings and course differences exactly on 22.5 deg abaft the beam, 45, 165, 195, 315 deg),
    the in-extremis gate edges and Rule 13(d) hints."""
    from service.decision import colregs as col
    rng = np.random.default_rng(7)
    s = DecisionSettings(profile=profile)
    deg = math.pi / 180.0
    edges = np.array([0.0, s.abaft_beam_rad, 2 * math.pi - s.abaft_beam_rad, 45 * deg, 165 * deg, 195 * deg,
                      315 * deg, s.head_on_bearing_tol_rad, 2 * math.pi - s.head_on_bearing_tol_rad, math.pi])
    for trial in range(40):
        n = 64
        rb = np.where(rng.random(n) < 0.3, rng.choice(edges, n), rng.uniform(0, 2 * math.pi, n))
        asp = np.where(rng.random(n) < 0.3, rng.choice(edges, n), rng.uniform(0, 2 * math.pi, n))
        c0 = float(rng.choice([0.0, 1.0, 3.0, 5.5]))
        tc = np.where(rng.random(n) < 0.3, (c0 - rng.choice(edges, n)) % (2 * math.pi), rng.uniform(0, 2 * math.pi, n))
        v0 = float(rng.uniform(0, 8))
        ts = np.where(rng.random(n) < 0.2, v0, rng.uniform(0, 8, n))
        dcpa = np.where(rng.random(n) < 0.2, s.in_extremis_dcpa_m, rng.uniform(0, 2 * s.in_extremis_dcpa_m, n))
        tcpa = np.where(rng.random(n) < 0.2, rng.choice([0.0, s.in_extremis_tcpa_s], n), rng.uniform(-50, 400, n))
        risk = rng.random(n) < 0.8
        hint = rng.choice(np.array([-1, 0, 1, 2, 3, 4, 5], dtype=np.int8), n) if trial % 2 else None
        rng_m = np.where(rng.random(n) < 0.2, s.in_extremis_range_m, rng.uniform(0, 400, n))
        M = np.zeros((len(D.ROWS), n))
        M[D.ROWS["rel_bearing"]], M[D.ROWS["aspect"]], M[D.ROWS["range"]] = rb, asp, rng_m
        M[D.ROWS["dcpa"]], M[D.ROWS["tcpa"]], M[D.ROWS["risk"]] = dcpa, tcpa, risk
        A = np.zeros((n, 6))
        A[:, 2], A[:, 3] = tc, ts
        out = np.empty((4, n), dtype=np.int8)
        prm = np.array([float(profile == "paper"), s.abaft_beam_rad, s.head_on_bearing_tol_rad,
                        s.head_on_course_tol_rad, s.in_extremis_dcpa_m, s.in_extremis_tcpa_s, c0, v0,
                        s.in_extremis_range_m])
        _setup_kernel.classify(M, A, D._NO_HINT if hint is None else hint, prm, out)
        ref = col.classify(s, c0, v0, tc, ts, rb, asp, risk, dcpa, tcpa, hint if profile == "colregs" else None,
                           rng_m)
        for k, name in enumerate(("encounter", "role", "side", "turn")):
            assert np.array_equal(out[k], ref[k]), (trial, name, np.flatnonzero(out[k] != ref[k]))


@needs_numba
def test_compiled_emergency_matches_the_numpy_reference():
    """_kernels.emergency picks the same least-bad manoeuvre as decide._emergency_numpy (same
    rounding of the safety score, same tie rule) on random boxed-in situations."""
    rng = np.random.default_rng(21)
    s = DecisionSettings()
    n_emerg = 0
    for trial in range(60):
        own = OwnShip(0.0, 0.0, float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(0.5, 8.0)))
        k = int(rng.integers(6, 16))
        r = rng.uniform(60.0, 200.0, k)
        a = rng.uniform(0, 2 * math.pi, k)
        ts = [Target(f"r{i}", float(r[i] * math.cos(a[i])), float(r[i] * math.sin(a[i])),
                     float(a[i] + math.pi + rng.normal(0, 0.2)), float(rng.uniform(2, 8)),
                     float(rng.choice([0.0, 40.0])), 0.0) for i in range(k)]
        p = build_problem(own, ts, s)
        if not p.needs_action:
            continue
        x, fx, res, G, info = D._solve(p)
        if p.fitness.violation(x[None, :])[0] <= 0.0:
            continue
        n_emerg += 1
        extra = [x, np.asarray(res.x, dtype=float), info["sweep_x"]]
        got = D._emergency(p, G, extra)
        X = np.concatenate([D._mesh(*G)] + [np.atleast_2d(e) for e in extra])
        ref = D._emergency_numpy(p, X)
        assert np.array_equal(got, ref), (trial, got, ref)
    assert n_emerg >= 20


@needs_numba
def test_compiled_loop_only_for_the_fitness_itself():
    """The compiled loop is taken only for a Fitness whose __call__ is the kernel: not for a subclass
    overriding __call__, not with use_kernel off, not for a proxy forwarding attributes; and ICS/CS
    share one compiled cuckoo_block signature (no compile at the first real decision)."""
    from service.decision.fitness import Fitness
    from service.decision._cuckoo import _compiled_objective
    from service.decision.optimize import minimize
    p = _problems(1, 13)[0]
    fit = p.fitness
    assert _compiled_objective(fit) is not None

    class Scaled(Fitness):
        def __call__(self, X):
            return 2.0 * super().__call__(X)

    sub = object.__new__(Scaled)
    sub.__dict__.update(fit.__dict__)
    assert _compiled_objective(sub) is None
    r = minimize(sub, p.bounds, population=6, iterations=5, rng=1)
    ref = minimize(lambda X: 2.0 * fit(X), p.bounds, population=6, iterations=5, rng=1)
    assert r.fun == ref.fun

    class Proxy:
        def __init__(self, f):
            self.f, self.calls = f, 0

        def __getattr__(self, k):
            return getattr(self.f, k)

        def __call__(self, X):
            self.calls += 1
            return self.f(X)

    px = Proxy(fit)
    assert _compiled_objective(px) is None
    minimize(px, p.bounds, population=6, iterations=5, rng=1)
    assert px.calls > 5
    off = object.__new__(Fitness)
    off.__dict__.update(fit.__dict__)
    off.use_kernel = False
    assert _compiled_objective(off) is None
    minimize(fit, p.bounds, method="ics", population=6, iterations=3, rng=2)
    minimize(fit, p.bounds, method="cs", population=6, iterations=3, rng=2)
    assert len(_kernels.cuckoo_block.signatures) == 1
