"""Cuckoo search: standard CS (Yang & Deb 2009; paper Eqs 18-19) and the improved ICS (paper
section 4.2.3, Eqs 18-22, with the ``ext_*`` steps); the method, its choices and its options are
described in ``optimize``'s docstring and docs/optimizers.md.  ``optimize.minimize`` is the entry
point; this module is its CS/ICS main loop, the random numbers it draws and the compiled path
(``_kernels.cuckoo_block``) it hands whole blocks of iterations to (split from optimize.py)."""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from . import _kernels
from ._opt_common import BLOCK_FLOATS, _clip, _Evaluator, _finish, OptimizeResult

__all__ = ["levy_mantegna", "ics_step_size", "mutation_indices"]


def levy_mantegna(rng: np.random.Generator, beta: float, size: tuple[int, ...]) -> np.ndarray:
    """Lévy-stable steps ``L ~ u / |v|^(1/beta)`` by Mantegna's algorithm (paper Eq 18, L(lambda)).

    ``u ~ N(0, sigma_u^2)``, ``v ~ N(0, 1)`` with
    ``sigma_u = [Gamma(1+beta) sin(pi beta/2) / (Gamma((1+beta)/2) beta 2^((beta-1)/2))]^(1/beta)``.
    """
    u = rng.standard_normal(size) * _mantegna_sigma(beta)
    v = rng.standard_normal(size)
    return u / np.abs(v) ** (1.0 / beta)


def _mantegna_sigma(beta: float) -> float:
    num = math.gamma(1.0 + beta) * math.sin(math.pi * beta / 2.0)
    den = math.gamma((1.0 + beta) / 2.0) * beta * 2.0 ** ((beta - 1.0) / 2.0)
    return (num / den) ** (1.0 / beta)


def ics_step_size(t: np.ndarray | int, T: int, alpha_max: float, alpha_min: float,
                  gamma: float) -> np.ndarray:
    """Adaptive Lévy step-size factor, paper Eq 20:
    ``alpha_c = (alpha_max - alpha_min) / (1 + exp(3 gamma t/T - gamma)) + alpha_min``."""
    t = np.asarray(t, dtype=float)
    return (alpha_max - alpha_min) / (1.0 + np.exp(3.0 * gamma * t / T - gamma)) + alpha_min


@functools.lru_cache(maxsize=64)
def _step_schedule(T: int, alpha_max: float, alpha_min: float, gamma: float) -> np.ndarray:
    """``ics_step_size`` for t = 1..T (cached, read-only: minimize() is called every decision cycle
    with the same T)."""
    a = ics_step_size(np.arange(1, T + 1), T, alpha_max, alpha_min, gamma)
    a.flags.writeable = False
    return a


def mutation_indices(rng: np.random.Generator, n: int, size: int | None = None) -> np.ndarray:
    """Indices (r1, r2, r3) for the DE mutation of Eq 21: for each target i in 0..n-1, three
    distinct indices, all different from i, uniformly over ordered triples.

    Returns shape (n, 3), or (size, n, 3) when ``size`` is given (one set per iteration).
    Needs n >= 4.
    """
    if n < 4:
        raise ValueError(f"DE mutation needs a population of at least 4, got {n}")
    m = 1 if size is None else int(size)
    keys = rng.random((m, n, n))
    keys.reshape(m, n * n)[:, ::n + 1] = 2.0  # the diagonal: never pick i itself (keys are in [0, 1))
    if n <= 32:   # small populations: one sort is cheaper than partition + sort of the three
        out = np.argsort(keys, axis=-1)[..., :3]
    else:
        part = np.argpartition(keys, 3, axis=-1)[..., :3]
        order = np.argsort(np.take_along_axis(keys, part, axis=-1), axis=-1)
        out = np.take_along_axis(part, order, axis=-1)
    return out[0] if size is None else out


def _greedy_all(X: np.ndarray, f: np.ndarray, Xn: np.ndarray, ev: _Evaluator) -> None:
    """Evaluate every row of ``Xn`` and keep the better ones in place (greedy selection,
    paper 4.2.3 steps 2 and 4)."""
    fn = ev(Xn)
    better = fn < f
    np.copyto(X, Xn, where=better[:, None])
    np.copyto(f, fn, where=better)


def _greedy_changed(X: np.ndarray, f: np.ndarray, Xn: np.ndarray, ev: _Evaluator) -> None:
    """Evaluate only the rows of ``Xn`` that differ from ``X`` and keep the better ones in place
    (greedy selection, paper 4.2.3 steps 2-3)."""
    changed = np.flatnonzero((Xn != X).any(axis=1))
    if changed.size == 0:
        return
    if changed.size == X.shape[0]:
        _greedy_all(X, f, Xn, ev)
        return
    sub = Xn[changed]
    fn = ev(sub)
    better = fn < f[changed]
    idx = changed[better]
    X[idx] = sub[better]
    f[idx] = fn[better]


def _replace_worst(X: np.ndarray, f: np.ndarray, P: np.ndarray, fp: np.ndarray) -> None:
    """The best of the candidates ``P`` (values ``fp``) replace the worst nests, best candidate
    into worst nest, each only if it is better than that nest (greedy; ext_* steps).  The worst
    nests are ``argsort(-f, stable)[:m]`` (ties: lowest index first), so the choice is defined
    exactly and the compiled loop (``_kernels.cuckoo_block``) makes the same one."""
    worst = np.argsort(-f, kind="stable")[:fp.size]
    order = np.argsort(fp, kind="stable")[:worst.size]
    take = fp[order] < f[worst]
    X[worst[take]] = P[order[take]]
    f[worst[take]] = fp[order[take]]


def _permutations(gen: np.random.Generator, ar: np.ndarray, B: int) -> np.ndarray:
    """(B, n): each row a random permutation of ``ar`` (``gen.permuted`` along rows, in place)."""
    P = np.empty((B, ar.size), dtype=ar.dtype)
    P[:] = ar
    return gen.permuted(P, axis=1, out=P)


def _cuckoo_sizes(method: str, n: int, o: dict[str, Any]) -> tuple[int, int]:
    """(ext_local probes, ext_mid midpoints) per iteration."""
    if method != "ics":
        return 0, 0
    return o["ext_local"], min(n - 1, int(round(o["ext_mid"] * n)))  # ext_mid is a fraction of N


def _cuckoo_block(method: str, n: int, d: int, T: int, o: dict[str, Any]) -> int:
    """Iterations whose random numbers are drawn at once (about ``BLOCK_FLOATS`` floats)."""
    n_loc, n_mid = _cuckoo_sizes(method, n, o)
    # floats drawn per iteration: levy u,v (+normal), discovery mask and r, perms, DE (keys n*n,
    # crossover mask, j_rand), ext_local probes, ext_mid pairs
    per_it = n * d * (4 + o["levy_normal"]) + 2 * n + (n * n + n * d + n if method == "ics" else 0) \
        + n_loc * d + 2 * n_mid
    return max(1, min(T, BLOCK_FLOATS // max(per_it, 1)))


#: random numbers of a whole run for (int seed, method, N, d, T, options) when the run fits in one
#: block: a fresh ``default_rng(seed)`` gives exactly these every time (decide() calls minimize()
#: every cycle with the same seed and shape), so they are drawn once; the generator is then set to
#: the state after them (``ext_restart`` draws continue from there, as without the cache).  The arrays
#: are shared by every later call with the key: nothing may modify them in place (they stay writeable
#: because numba compiles read-only arrays as another type)
_DRAWS: dict[tuple, tuple] = {}
_DRAWS_MAX = 32


def _draws_key(rng, method: str, n: int, d: int, T: int, o: dict[str, Any]) -> tuple | None:
    if method == "pso" or T < 1 or isinstance(rng, (bool, np.bool_)) \
            or not isinstance(rng, (int, np.integer)) or T > _cuckoo_block(method, n, d, T, o):
        return None
    try:
        key = (int(rng), method, n, d, T, tuple(sorted(o.items())))
        hash(key)
    except TypeError:
        return None
    return key


def _draw_cuckoo(gen: np.random.Generator, method: str, B: int, t0: int, n: int, d: int, alphas: np.ndarray,
                 o: dict[str, Any]) -> tuple:
    """One block's random numbers, in a fixed order: Lévy steps (Mantegna, Eq 18, times alpha of
    Eq 20), the discovery walk factors (Eq 19, 0 where not discovered), two permutations, and for
    ICS the DE indices (Eq 21), crossover mask with j_rand (Eq 22), ext_local probes and ext_mid
    pairs.  Returns ``(L, walk_r, perm_j, perm_k, R, cross, probes, mid_a, mid_b)`` (None = unused)."""
    ics = method == "ics"
    pa, beta = o["pa"], o["beta"]
    n_loc, n_mid = _cuckoo_sizes(method, n, o)
    ar = np.arange(n)
    L = gen.standard_normal((B, n, d)) * _mantegna_sigma(beta)
    L /= np.abs(gen.standard_normal((B, n, d))) ** (1.0 / beta)        # Mantegna, Eq 18
    if o["levy_normal"]:
        L *= gen.standard_normal((B, n, d))
    L *= alphas[t0:t0 + B, None, None]
    walk_r = gen.random((B, n, d))
    if o["discovery"] != "worst":
        disc_u = gen.random((B, n, d) if o["discovery"] == "component" else (B, n, 1))
        np.multiply(walk_r, disc_u < pa, out=walk_r)                 # undiscovered: no move (r >= 0)
    perm_j = _permutations(gen, ar, B)
    perm_k = _permutations(gen, ar, B)
    R = cross = probes = mid_a = mid_b = None
    if ics:
        R = np.ascontiguousarray(mutation_indices(gen, n, size=B))  # Eq 21 indices (contiguous:
        #                                                             one compiled cuckoo_block type)
        cross = gen.random((B, n, d)) < o["pcr"]                    # Eq 22
        jr = gen.integers(0, d, size=(B, n))
        cross[np.arange(B)[:, None], ar[None, :], jr] = True        # j = j_rand
        probes = gen.standard_normal((B, n_loc, d)) if n_loc else None
        if n_mid:
            mid_a = gen.integers(0, n, size=(B, n_mid))
            mid_b = (mid_a + gen.integers(1, n, size=(B, n_mid))) % n   # b != a
    return L, walk_r, perm_j, perm_k, R, cross, probes, mid_a, mid_b


def _run_cuckoo(method: str, ev: _Evaluator, X: np.ndarray, lo: np.ndarray, hi: np.ndarray, T: int,
                gen: np.random.Generator, callback, o: dict[str, Any], first: tuple | None = None,
                store=None) -> OptimizeResult:
    """CS (Eqs 18-19) and ICS (Eqs 18-22, section 4.2.3) main loop.  ``first``: the first block's
    random numbers if already drawn (``_DRAWS``); ``store(draws)`` is called with them otherwise."""
    n, d = X.shape
    f = ev(X)
    ics = method == "ics"
    pa = o["pa"]
    worst_mode = o["discovery"] == "worst"
    n_aband = min(n - 1, int(math.ceil(pa * n))) if worst_mode else 0
    n_loc, n_mid = _cuckoo_sizes(method, n, o)
    if ics:
        alphas = _step_schedule(T, o["alpha_max"], o["alpha_min"], o["gamma"])
        K, stall_max, rtol = o["K"], o["ext_restart"], o["ext_restart_rtol"]
    else:
        alphas = np.full(T, o["alpha"])
        stall_max, rtol = 0, 0.0
    width = hi - lo
    loc_scale = 0.1
    loc_up, loc_down = 2.0, 2.0 ** -0.25   # 1/5th success rule
    stall, f_ref = 0, float(np.min(f))
    block = _cuckoo_block(method, n, d, T, o)
    hist: list[float] = []
    stopped = False
    ib = int(np.argmin(f))
    kargs = _compiled_objective(ev.fun) if callback is None and not worst_mode else None
    if kargs is not None:
        par = np.array([float(ics), K if ics else 0.0, n_loc, n_mid, loc_up, loc_down, stall_max, rtol])
        st = np.array([loc_scale, f_ref, 0.0, float(ib), 0.0])
        hist_buf = np.empty(block)
        no_r = np.zeros((block, n, 3), dtype=np.int64)
        no_cross = np.zeros((block, n, d), dtype=bool)
        no_probes = np.zeros((block, 0, d))
        no_mid = np.zeros((block, 0), dtype=np.int64)
    t0 = 0
    while t0 < T and not stopped:
        B = min(block, T - t0)
        # ---- this block's random numbers (fixed order -> reproducible)
        if t0 == 0 and first is not None:
            draws = first
        else:
            draws = _draw_cuckoo(gen, method, B, t0, n, d, alphas, o)
            if t0 == 0 and store is not None:
                store(draws)
        L, walk_r, perm_j, perm_k, R, cross, probes, mid_a, mid_b = draws
        if kargs is not None:
            # compiled objective: the same iterations in one compiled call per block (and per
            # ext_restart), same random numbers, same result (see _compiled_objective)
            b = 0
            while b < B:
                b_end, restart = _kernels.cuckoo_block(
                    b, X, f, L, walk_r, perm_j, perm_k, R if ics else no_r[:B], cross if ics else no_cross[:B],
                    probes if n_loc else no_probes[:B], mid_a if n_mid else no_mid[:B],
                    mid_b if n_mid else no_mid[:B], lo, hi, width, par, st, kargs[0], kargs[1], hist_buf)
                hist.extend(hist_buf[b:b_end].tolist())
                b = b_end
                if restart:
                    ib = _restart(X, f, int(st[3]), lo, hi, gen, ev)
                    st[0], st[1], st[2], st[3] = 0.1, f[ib], 0.0, float(ib)
            t0 += B
            continue
        for b in range(B):
            # Step 2: Lévy flight, Eq 18 (alpha_c from Eq 20 folded into L), greedy selection
            Xn = X - X[ib]
            Xn *= L[b]
            Xn += X
            _greedy_changed(X, f, _clip(Xn, lo, hi), ev)
            # Step 3: discovery with probability pa, biased random walk Eq 19, greedy selection
            if worst_mode:
                # the n_aband worst nests are abandoned and rebuilt by Eq 19, without comparison
                w = np.argpartition(f, n - n_aband)[n - n_aband:]
                Xw = X[perm_j[b, :n_aband]] - X[perm_k[b, :n_aband]]
                Xw *= walk_r[b, :n_aband]
                Xw += X[w]
                _clip(Xw, lo, hi)
                X[w] = Xw
                f[w] = ev(Xw)
            else:
                Xn = X[perm_j[b]] - X[perm_k[b]]
                Xn *= walk_r[b]
                Xn += X
                _greedy_changed(X, f, _clip(Xn, lo, hi), ev)
            if ics:
                # Step 4: DE/rand/1 mutation Eq 21 + binomial crossover Eq 22, greedy selection
                r = R[b]
                Y = X[r[:, 0]] + K * (X[r[:, 1]] - X[r[:, 2]])
                Xn = np.where(cross[b], Y, X)
                _greedy_all(X, f, _clip(Xn, lo, hi), ev)
                if n_loc or n_mid:
                    # ext_local (NOT in the paper): n_loc Gaussian probes around the best nest with
                    # a self-adapted scale (x UP when a probe beats the best, x DN otherwise).
                    # ext_mid (NOT in the paper): n_mid midpoints (x_a + x_b) / 2 of random pairs
                    # of distinct nests (arithmetic crossover).  Both kinds are evaluated in one
                    # call; the best candidates replace the n_loc + n_mid worst nests, each only
                    # if it is better than that nest (greedy).
                    ib = int(np.argmin(f))
                    fbest = f[ib]
                    parts = []
                    if n_loc:
                        parts.append(X[ib] + probes[b] * (loc_scale * width))
                    if n_mid:
                        M = X[mid_a[b]] + X[mid_b[b]]
                        M *= 0.5
                        parts.append(M)
                    P = _clip(parts[0] if len(parts) == 1 else np.concatenate(parts), lo, hi)
                    fp = ev(P)
                    _replace_worst(X, f, P, fp)
                    if n_loc:
                        if fp[:n_loc].min() < fbest:
                            loc_scale = min(loc_scale * loc_up, 0.5)
                        else:
                            loc_scale = max(loc_scale * loc_down, 1e-300)
            # Step 5: best nest, termination check
            ib = int(np.argmin(f))
            fb = f[ib]
            hist.append(float(fb))
            if callback is not None and callback(X[ib].copy(), float(fb), len(hist)):
                stopped = True
                break
            if stall_max:
                # ext_restart (NOT in the paper): after `stall_max` iterations without a relative
                # improvement > rtol, re-draw every nest but the best uniformly in the bounds.
                if fb < f_ref - rtol * abs(f_ref):
                    f_ref, stall = fb, 0
                else:
                    stall += 1
                    if stall >= stall_max:
                        ib = _restart(X, f, ib, lo, hi, gen, ev)
                        f_ref, stall, loc_scale = f[ib], 0, 0.1
        t0 += B
    if kargs is not None:
        ib = int(st[3])
        ev.nfev += int(st[4])
    return _finish(method, ev, X[ib], f[ib], hist, stopped)


def _restart(X: np.ndarray, f: np.ndarray, ib: int, lo: np.ndarray, hi: np.ndarray,
             gen: np.random.Generator, ev: _Evaluator) -> int:
    """ext_restart (NOT in the paper): every nest but the best ``ib`` redrawn uniformly in the box
    and evaluated, in place; returns the new best nest."""
    n, d = X.shape
    others = np.flatnonzero(np.arange(n) != ib)
    Xr = lo + (hi - lo) * gen.random((n - 1, d))
    X[others] = Xr
    f[others] = ev(Xr)
    return int(np.argmin(f))


def _compiled_objective(fun) -> tuple[np.ndarray, np.ndarray] | None:
    """The packed arguments ``(prm, tm)`` of the compiled exact-model fitness when ``fun`` is one
    (``decision.fitness.Fitness`` with the numba kernel exposes them as ``compiled_penalised``),
    else None.  Like scipy's ``LowLevelCallable``: CS/ICS then run each block of iterations in
    ``_kernels.cuckoo_block``, with the same random numbers drawn here in the same order, the
    same arithmetic and the same selection rules, so the result (x, fun, nfev, history) is the
    one the Python loop gives (tests/decision/test_decision_fastpath.py checks it bit for bit, up to
    the sign of a zero coordinate when a bound is exactly -0.0 / +0.0: numpy's maximum/minimum keep
    the bound's zero, the kernel the point's).
    decide() calls minimize() every cycle with a small budget; the Python loop's ~20 numpy calls
    per iteration on 4-8 nests were most of its cost."""
    if _kernels.cuckoo_block is None:
        return None
    if not isinstance(getattr(type(fun), "compiled_penalised", None), property):
        return None    # only the class's own property counts (not a proxy forwarding attributes)
    args = fun.compiled_penalised
    if args is None:
        return None
    return args
