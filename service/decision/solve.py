"""The solver behind ``decide()`` (pure): the coarse sweep, the optimizer seeded from it, the exact
cost-ordered lattice scan, the box edges, the nested local refinement and the EMERGENCY least-bad
search - steps 4 and 5 of ``service.decision.decide``'s pipeline (see its docstring and
docs/decision.md).  Grids and lattices are cached and read-only."""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import numpy as np

from . import _kernels
from .fitness import Fitness
from .optimize import minimize
from .types import DecisionSettings

if TYPE_CHECKING:   # pragma: no cover
    from .decide import Problem

__all__ = ["coarse_grid", "fine_grid", "solve", "emergency"]

_DEG = math.pi / 180.0
# nested refinement stages: (half-width course, half-width speed, step course, step speed)
_LATTICE = (0.5 * _DEG, 0.05)   # the cost-ordered scan's lattice (course step, speed step)
_LATTICE_COARSE = (1.0 * _DEG, 0.1)   # ... first pass when nothing feasible was found yet
_REFINE = ((0.5 * _DEG, 0.05, 0.1 * _DEG, 0.01),
           (0.1 * _DEG, 0.01, 0.02 * _DEG, 0.002),
           (0.02 * _DEG, 0.002, 0.004 * _DEG, 0.0004))
_REFINE_ARR = np.array(_REFINE)
_REFINE_ARR.flags.writeable = False


@functools.lru_cache(maxsize=256)
def _axis(lo: float, hi: float, step: float) -> np.ndarray:
    """Points ``0 + k step`` inside ``[lo, hi]`` plus both ends (0 included when inside), sorted and
    unique (cached, read-only)."""
    k0, k1 = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    pts = np.arange(k0, k1 + 1, dtype=float) * step
    # == np.unique(np.concatenate([[lo, hi], np.clip(pts, lo, hi)])): pts is increasing, so after
    # clipping only the values equal to an end can repeat
    inner = pts[(pts > lo) & (pts < hi)]
    out = np.concatenate(([lo], inner, [hi])) if hi > lo else np.array([lo])
    out.flags.writeable = False
    return out


def _mesh(dv: np.ndarray, dc: np.ndarray) -> np.ndarray:
    V, C = np.meshgrid(dv, dc, indexing="ij")
    return np.column_stack([V.ravel(), C.ravel()])


def coarse_grid(bounds: np.ndarray, course_step_rad: float, speed_step_mps: float) -> np.ndarray:
    """The coarse sweep over the box ``bounds`` ((2, 2): speed row, course row) as (N, 2)."""
    return _mesh(_axis(bounds[0, 0], bounds[0, 1], speed_step_mps),
                 _axis(bounds[1, 0], bounds[1, 1], course_step_rad))


def fine_grid(bounds: np.ndarray, course_step_rad: float = 0.5 * _DEG, speed_step_mps: float = 0.05) -> np.ndarray:
    """Brute-force grid (default 0.5 deg x 0.05 m/s) over the same box (bench reference)."""
    return coarse_grid(bounds, course_step_rad, speed_step_mps)


@functools.lru_cache(maxsize=16)
def _offsets(hc: float, hv: float, sc: float, sv: float) -> np.ndarray:
    kv, kc = round(hv / sv), round(hc / sc)
    off = _mesh(np.arange(-kv, kv + 1) * sv, np.arange(-kc, kc + 1) * sc)
    off.flags.writeable = False
    return off


def _local(center: np.ndarray, bounds: np.ndarray, hc: float, hv: float, sc: float, sv: float) -> np.ndarray:
    """Local grid around ``center`` (clipped to the box; clipped duplicates are harmless)."""
    Z = center + _offsets(hc, hv, sc, sv)
    return np.clip(Z, bounds[:, 0], bounds[:, 1], out=Z)


@functools.lru_cache(maxsize=8)
def _lattice(course_step_rad: float, speed_step_mps: float, max_course_rad: float, max_dv_mps: float):
    """Points ``(k1 * speed_step, k2 * course_step)`` covering ``|dv| <= max_dv``, ``|dc| <= max_course``
    sorted by the L1 cost (cached; the cost order depends on k1, k2 so they are applied later)."""
    kv = int(math.floor(max_dv_mps / speed_step_mps + 1e-9))
    kc = int(math.floor(max_course_rad / course_step_rad + 1e-9))
    return (np.arange(-kv, kv + 1) * speed_step_mps, np.arange(-kc, kc + 1) * course_step_rad)


@functools.lru_cache(maxsize=8)
def _sorted_lattice(course_step_rad: float, speed_step_mps: float, max_course_rad: float, max_dv_mps: float,
                    k1: float, k2: float):
    dv, dc = _lattice(course_step_rad, speed_step_mps, max_course_rad, max_dv_mps)
    P = _mesh(dv, dc)
    K = np.tile(np.arange(dc.size), dv.size)          # course column of every point
    c = k1 * np.abs(P[:, 0]) + k2 * np.abs(P[:, 1])
    o = np.argsort(c, kind="stable")
    P, c, K = np.ascontiguousarray(P[o]), np.ascontiguousarray(c[o]), np.ascontiguousarray(K[o])
    for a in (P, c, K, dc):
        a.flags.writeable = False
    return P, c, K, dc


def _budget(s: DecisionSettings) -> tuple[int, int]:
    """Optimizer population/iterations; with ``solver = "hybrid"`` ICS runs with its smallest
    population (4 nests, seeded with the sweep's best points) for one iteration: the sweep, the
    exact cost-ordered scan and the refinement carry the accuracy, ICS adds exploration.  Larger
    budgets are cheap since the iterations run compiled (8 x 10: ~+0.1 ms at 10 targets), but
    they do not lower the cost: measured on 300 encounters with 10 and 100 targets, 8 x 10 to
    16 x 20 moved the final cost by -3e-4 to +1e-4 on average, better and worse in similar shares
    (the incumbent changes where the lattice scan and the refinement look).  The paper's 30 x 100
    (``solver = "ics"``, the optimizer alone) costs ~5-6 ms per decision at 10 targets."""
    if s.solver == "ics":
        return s.population, s.iterations
    pop, it = 4, 1
    return min(s.population, pop), min(s.iterations, it)


@functools.lru_cache(maxsize=64)
def _local_offsets(hc: float, hv: float, sc: float, sv: float) -> tuple[np.ndarray, np.ndarray]:
    kv, kc = round(hv / sv), round(hc / sc)
    ov, oc = np.arange(-kv, kv + 1) * sv, np.arange(-kc, kc + 1) * sc
    ov.flags.writeable = False
    oc.flags.writeable = False
    return ov, oc


def _local_axes(center: np.ndarray, bounds: np.ndarray, hc: float, hv: float, sc: float, sv: float):
    """The axes of ``_local``'s grid (``_local`` is their ``_mesh``: clipping acts per coordinate)."""
    ov, oc = _local_offsets(hc, hv, sc, sv)
    dv = np.clip(center[0] + ov, bounds[0, 0], bounds[0, 1])
    dc = np.clip(center[1] + oc, bounds[1, 0], bounds[1, 1])
    return dv, dc


def _mesh_screen(fit: Fitness, dv: np.ndarray, dc: np.ndarray):
    """``fit.screen(_mesh(dv, dc))`` and the sweep seeds (first minimum; first feasible minimum with
    a port turn / no turn / a starboard turn, -1 if none) -- compiled without building the mesh when
    the kernel is available, else the numpy reference (same values, same indices)."""
    if fit.use_kernel:
        f = np.empty(dv.size * dc.size)
        seeds = np.empty(4, dtype=np.int64)
        # writable arrays, as _refine passes them: one compiled signature instead of two (~10 s cold)
        dv, dc = np.require(dv, requirements="W"), np.require(dc, requirements="W")
        _kernels.mesh_screen(dv, dc, fit._prm, fit._tm, f, seeds)
        return f, seeds.tolist()
    G = _mesh(dv, dc)
    f = fit.screen(G)
    seeds = [int(np.argmin(f))]
    feas = f < fit.P0
    for m in (G[:, 1] < -1e-12, np.abs(G[:, 1]) <= 1e-12, G[:, 1] > 1e-12):
        mm = m & feas
        seeds.append(int(np.flatnonzero(mm)[np.argmin(f[mm])]) if np.count_nonzero(mm) else -1)
    return f, seeds


def _mesh_point(dv: np.ndarray, dc: np.ndarray, i: int) -> np.ndarray:
    """Row ``i`` of ``_mesh(dv, dc)``."""
    return np.array([dv[i // dc.size], dc[i % dc.size]])


def _solve(p: Problem):
    if p.settings.solver == "ics":
        return _solve_ics(p)
    return _solve_hybrid(p)


def _solve_ics(p: Problem):
    """``solver = "ics"``: the paper's method as the decision itself - the optimizer
    (``settings.method``, ICS by default) at ``population`` x ``iterations`` over the whole box from a
    random initial population (seeded), its best point is the answer (no sweep seeds, lattice scan
    or refinement).  The sweep axes are returned only for the EMERGENCY search."""
    s, fit, B = p.settings, p.fitness, p.bounds
    res = minimize(fit, B, method=s.method, population=s.population, iterations=s.iterations, rng=s.seed)
    gv = _axis(float(B[0, 0]), float(B[0, 1]), float(s.sweep_speed_step_mps))
    gc = _axis(float(B[1, 0]), float(B[1, 1]), float(s.sweep_course_step_rad))
    x = np.asarray(res.x, dtype=float)
    info = dict(sweep_x=x.copy(), sweep_cost=float(res.fun), sweep_feasible=bool(res.fun < fit.P0), sweep_points=0,
                refine_points=0, population=int(s.population), iterations=int(s.iterations),
                n_constrained=int(fit.tc_index.size) if fit.exact else int(fit.tl.Lx.size), solver="ics")
    return x, float(res.fun), res, (gv, gc), info


def _solve_hybrid(p: Problem):
    """``solver = "hybrid"`` (default): sweep, seeded ICS at 4 x 1, exact lattice scan, box edges,
    local refinement (``decide``'s pipeline, steps 4a-4d)."""
    s, fit, B = p.settings, p.fitness, p.bounds
    gv = _axis(float(B[0, 0]), float(B[0, 1]), float(s.sweep_speed_step_mps))
    gc = _axis(float(B[1, 0]), float(B[1, 1]), float(s.sweep_course_step_rad))
    fG, sd = _mesh_screen(fit, gv, gc)
    i_best = sd[0]
    sweep_x, sweep_f = _mesh_point(gv, gc, i_best), float(fG[i_best])
    # seeds: the overall best and the best on each side (port turn, no turn, starboard turn)
    seeds = [i_best] + [j for j in sd[1:] if j >= 0 and j != i_best]
    n_con = int(fit.tc_index.size) if fit.exact else int(fit.tl.Lx.size)
    pop, iters = _budget(s)
    X0 = np.array([_mesh_point(gv, gc, j) for j in seeds])
    res = minimize(fit, B, method=s.method, population=pop, iterations=iters, rng=s.seed, x0=X0[:pop])
    cands = [(float(fG[j]), X0[k].copy()) for k, j in enumerate(seeds)]
    cands.append((float(res.fun), np.asarray(res.x, dtype=float)))
    best_f, best_x = min(cands, key=lambda c: c[0])
    # global refinement: the first feasible point, in cost order, of the 0.5 deg x 0.05 m/s lattice
    # among the points cheaper than the incumbent (exact: nothing cheaper on that lattice is feasible)
    # the lattice covers |dv| <= max_speed - min_speed (any own speed inside the speed range; else
    # rounded up to whole m/s) so it is built once per settings, not per call
    span = max(float(s.max_speed_mps - s.min_speed_mps), float(math.ceil(max(abs(B[0, 0]), abs(B[0, 1])))))
    cmax = best_f if best_f < fit.P0 else math.inf
    lat = float(s.max_course_change_rad), span, float(s.k1), float(s.k2)

    bands = fit.use_kernel and s.k1 > 0.0 and s.k2 > 0.0

    def scan(lattice, c_hi):
        """First feasible lattice point with cost < c_hi; updates the incumbent."""
        nonlocal best_f, best_x
        if bands:
            # compiled cost-band scan: the same point as the sorted-table scan below, no table
            sc, sv = lattice
            dv_axis, dc_axis = _lattice(sc, sv, lat[0], lat[1])
            c = fit.c0 + dc_axis
            out = np.empty(3)
            found, n = _kernels.scan_bands(float(sv), float(sc), (dv_axis.size - 1) // 2, (dc_axis.size - 1) // 2,
                                           np.sin(c), np.cos(c), float(c_hi), fit._box, fit._prm, fit._tm, out)
            # a found point is feasible, so its penalised value is its cost, out[2] (Eq 23)
            if found and out[2] < best_f:
                best_f, best_x = float(out[2]), out[:2].copy()
            return bool(found), int(n)
        P, pc, K, dc_axis = _sorted_lattice(*lattice, *lat)
        i, n = fit.scan(P, pc, c_hi, K, dc_axis)
        if i >= 0:
            f = float(fit(P[i:i + 1])[0])
            if f < best_f:
                best_f, best_x = f, P[i].copy()
        return i >= 0, n

    if cmax < math.inf:
        # exact on the 0.5 deg x 0.05 m/s lattice: nothing cheaper than the result is feasible on it
        _, n_scan = scan(_LATTICE, cmax)
    else:
        # nothing feasible yet: the scan must visit the whole lattice to prove infeasibility; use the
        # 1 deg x 0.1 m/s lattice (4x fewer points; a feasible region thinner than that is no manoeuvre
        # to rely on), and if it finds a feasible point, the fine lattice below its cost (exact again)
        found, n_scan = scan(_LATTICE_COARSE, cmax)
        if found:
            _, n2 = scan(_LATTICE, best_f)
            n_scan += n2
    # the box edges (e.g. stop: dv = -v) are generally off the lattice: try them on the lattice's
    # courses (as a 2-row mesh: first minimum, the same point as argmin over the stacked rows)
    dcl = _lattice(*_LATTICE, lat[0], lat[1])[1]
    dcl = dcl[(s.k2 * np.abs(dcl) < best_f - s.k1 * min(abs(B[0, 0]), abs(B[0, 1])))
              & (dcl >= B[1, 0]) & (dcl <= B[1, 1])]      # inside the (possibly committed) box
    n_edges = 0
    if dcl.size:
        ev = np.array([B[0, 0], B[0, 1]])
        ev = ev[s.k1 * np.abs(ev) + s.k2 * np.abs(dcl).min() < best_f]
        if ev.size:
            fE, sdE = _mesh_screen(fit, ev, dcl)
            n_edges = int(fE.size)
            k = sdE[0]
            if fE[k] < best_f:
                best_f, best_x = float(fE[k]), _mesh_point(ev, dcl, k)
    nref = n_scan + n_edges
    # local refinement around the best (nested grids); none if infeasible (see _emergency)
    if fit.use_kernel and best_f < fit.P0:
        out = np.empty(3)
        nref += int(_kernels.refine(np.asarray(best_x, dtype=float), float(best_f), fit._box, _REFINE_ARR,
                                    fit._prm, fit._tm, out))
        best_x, best_f = out[:2].copy(), float(out[2])
    for hc, hv, sc, sv in (_REFINE if best_f < fit.P0 and not fit.use_kernel else ()):
        zv, zc = _local_axes(best_x, B, hc, hv, sc, sv)
        fz, sz = _mesh_screen(fit, zv, zc)
        nref += int(fz.size)
        k = sz[0]
        if fz[k] < best_f:
            best_f, best_x = float(fz[k]), _mesh_point(zv, zc, k)
    info = dict(sweep_x=sweep_x, sweep_cost=sweep_f, sweep_feasible=bool(sweep_f < fit.P0),
                sweep_points=int(fG.size), refine_points=nref, population=pop, iterations=iters,
                n_constrained=n_con, solver="hybrid")
    return best_x, best_f, res, (gv, gc), info


_EMERGENCY_STAGES = ((5.0 * _DEG, 0.25, 0.5 * _DEG, 0.05),) + _REFINE


@functools.lru_cache(maxsize=4)
def _emergency_offsets() -> tuple[np.ndarray, np.ndarray]:
    """The refinement stages' offsets stacked (rows as ``_offsets``) and the rows per stage."""
    offs = [_offsets(*st) for st in _EMERGENCY_STAGES]
    O = np.ascontiguousarray(np.concatenate(offs))
    sizes = np.array([o.shape[0] for o in offs], dtype=np.int64)
    O.flags.writeable = True   # numba: keep one array type (shared: never modify it in place)
    return O, sizes


def _emergency(p: Problem, G, extra_pts: list[np.ndarray]) -> np.ndarray:
    """The least-bad manoeuvre (see the module docstring, step 5): the safest point of the sweep
    mesh and ``extra_pts``, refined on local grids.  Compiled when the kernel is available (same
    points and ties as the numpy ``pick`` below; tested), else numpy."""
    fit = p.fitness
    X = np.concatenate([_mesh(*G)] + [np.atleast_2d(x) for x in extra_pts])
    if fit.use_kernel and fit.tc_index.size:
        offs, sizes = _emergency_offsets()
        out = np.empty(2)
        if _kernels.emergency(np.ascontiguousarray(X, dtype=float), offs, sizes, fit._box, fit._prm, fit._tm,
                              int(fit.all.Lx.size), out):
            return out
    return _emergency_numpy(p, X)


def _emergency_numpy(p: Problem, X: np.ndarray) -> np.ndarray:
    fit, B = p.fitness, p.bounds

    def pick(X):
        """The first row of ``np.lexsort((cost, -round(score, 9)))``: the safest (to 1e-9), then the
        cheapest, then the first (without sorting)."""
        sc = np.round(fit.safety_score(X), 9)
        idx = np.flatnonzero(sc == sc.max())
        if idx.size == 0:   # NaN scores (not expected): the sort's answer
            k = int(np.lexsort((fit.cost(X), -sc))[0])
        else:
            k = int(idx[np.argmin(fit.cost(X[idx]))]) if idx.size > 1 else int(idx[0])
        return X[k], sc[k]

    x, _ = pick(X)
    for hc, hv, sc, sv in _EMERGENCY_STAGES:
        x, _ = pick(np.vstack([_local(x, B, hc, hv, sc, sv), x[None, :]]))
    return x


solve = _solve
emergency = _emergency
