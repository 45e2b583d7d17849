"""Fan et al. 2021, Table 2 benchmark: ICS vs CS vs PSO on the Table 1 test functions.

Protocol (paper section 6.1): D = 2, N = 30, P_CR = 0.2, K = 0.55, Pa = 0.25, PSO c1 = c2 = 2 with
inertia 0.9 -> 0.4; ``--runs`` (default 30) independent seeded runs per cell; best / worst / mean of
the final best value and the success rate (f < 1e-8).

Two comparisons:

1. equal iterations, T = 100, 200, 500 (the paper does not state T; its Table 2 values are printed
   beside ours), with the mean number of function evaluations (nfev) of each method;
2. equal function-evaluation budgets: the budget of a cell is ICS's mean nfev at T; every other
   method gets the iteration count that spends that budget (PSO evaluates N points per iteration,
   CS about 1.4 N, ICS about 2.5 N), so its schedules (inertia, step size) still run to the end.

Third-party references, same protocol: mealpy 3.0.2 (``CSA.OriginalCSA``, ``PSO.LDW_PSO``) and
niapy 2.7.1 (``CuckooSearch``, ``ParticleSwarmAlgorithm`` with the 0.9 -> 0.4 inertia injected by a
callback).  They are skipped with a printed note when not installed (``pip install mealpy==3.0.2
niapy==2.7.1``).  They evaluate one point per Python call, so they dominate the run time.

Run: ``python -m bench.bench_table2 [--runs 30] [--quick] [--jobs 2] [--no-ref] [--write-docs]``.
``--write-docs`` writes the tables (markdown) to ``docs/bench_table2.md``.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from service.decision import testfunctions as tf
from service.decision.optimize import DEFAULTS, minimize

N = 30
D = 2
SUCCESS_F = 1e-8
FUNCS = ("sphere", "ackley", "griewank", "schaffer")
SEED0 = 20210000  # run r uses seed SEED0 + r

# Fan et al. 2021, Table 2 (best, worst, mean); T and the number of runs are not stated.
PAPER: dict[tuple[str, str], tuple[float, float, float]] = {
    ("sphere", "PSO"): (1.1812e-8, 8.6634e-7, 2.1987e-7),
    ("sphere", "CS"): (1.1803e-6, 1.3057e-5, 5.0170e-6),
    ("sphere", "ICS"): (1.7019e-19, 2.8024e-18, 1.1439e-18),
    ("ackley", "PSO"): (8.9423e-7, 5.4106e-5, 2.0311e-5),
    ("ackley", "CS"): (2.2135e-8, 2.6034e-6, 4.1700e-7),
    ("ackley", "ICS"): (8.8818e-16, 2.2204e-14, 8.7041e-15),
    ("griewank", "PSO"): (9.6883e-4, 0.0494, 0.0198),
    ("griewank", "CS"): (0.0020, 0.0272, 0.0115),
    ("griewank", "ICS"): (0.0, 8.1406e-12, 8.6685e-13),
    ("schaffer", "PSO"): (2.4826e-9, 0.0097, 0.0058),
    ("schaffer", "CS"): (8.4831e-8, 0.0097, 0.0051),
    ("schaffer", "ICS"): (5.7732e-15, 1.6292e-6, 3.2832e-7),
}

# method label -> (kind, method, options); "ICS (paper only)" switches our extensions off
OURS: dict[str, tuple[str, dict[str, Any]]] = {
    "ICS": ("ics", {"pa": 0.25, "K": 0.55, "pcr": 0.2}),
    "ICS (paper only)": ("ics", {"pa": 0.25, "K": 0.55, "pcr": 0.2, "ext_local": 0, "ext_restart": 0,
                                "ext_mid": 0.0}),
    "CS": ("cs", {"pa": 0.25}),
    "PSO": ("pso", {"c1": 2.0, "c2": 2.0, "w_start": 0.9, "w_end": 0.4}),
}
REFS = ("mealpy CS", "mealpy PSO", "niapy CS", "niapy PSO")
PAPER_LABEL = {"ICS": "ICS", "CS": "CS", "PSO": "PSO"}


def _have(mod: str) -> bool:
    return importlib.util.find_spec(mod) is not None


# ----------------------------------------------------------------------------- one cell (worker)


def _run_ours(label: str, key: str, iterations: int, seeds: list[int]) -> tuple[np.ndarray, np.ndarray]:
    method, opts = OURS[label]
    F = tf.get(key)
    vals, nfev = [], []
    for s in seeds:
        r = minimize(F.fun, F.bounds(D), method=method, population=N, iterations=iterations, rng=s, **opts)
        vals.append(r.fun)
        nfev.append(r.nfev)
    return np.array(vals), np.array(nfev, dtype=float)


def _run_mealpy(label: str, key: str, iterations: int, budget: int | None,
                seeds: list[int]) -> tuple[np.ndarray, np.ndarray]:
    from mealpy import CSA, PSO, FloatVar

    F = tf.get(key)

    def obj(x: np.ndarray) -> float:
        return float(F.fun(np.asarray(x, dtype=float)[None, :])[0])

    vals, nfev = [], []
    for s in seeds:
        problem = {"bounds": FloatVar(lb=(F.low,) * D, ub=(F.high,) * D), "obj_func": obj,
                   "minmax": "min", "log_to": None}
        if label == "mealpy CS":
            # epoch only matters through 1/sqrt(current epoch), so a budget run may use the max
            model = CSA.OriginalCSA(epoch=iterations if budget is None else 100000, pop_size=N, p_a=0.25)
        else:
            model = PSO.LDW_PSO(epoch=iterations, pop_size=N, c1=2.0, c2=2.0, w_min=0.4, w_max=0.9)
        term = None if budget is None else {"max_fe": int(budget)}
        g = model.solve(problem, seed=s, termination=term)
        vals.append(float(g.target.fitness))
        nfev.append(float(model.nfe_counter))
    return np.array(vals), np.array(nfev)


def _run_niapy(label: str, key: str, iterations: int, budget: int | None,
               seeds: list[int]) -> tuple[np.ndarray, np.ndarray]:
    from niapy.algorithms.basic import CuckooSearch, ParticleSwarmAlgorithm
    from niapy.callbacks import Callback
    from niapy.problems import Problem
    from niapy.task import Task

    F = tf.get(key)

    class _P(Problem):
        def __init__(self) -> None:
            super().__init__(dimension=D, lower=F.low, upper=F.high)

        def _evaluate(self, x: np.ndarray) -> float:
            return float(F.fun(np.asarray(x, dtype=float)[None, :])[0])

    class _Inertia(Callback):
        """Linear inertia 0.9 -> 0.4 over `iterations` (niapy's PSO has a constant w)."""

        def __init__(self, total: int) -> None:
            super().__init__()
            self.t, self.total = 0, max(total - 1, 1)

        def before_iteration(self, population, fitness, best_x, best_fitness, **params):
            params["w"][:] = 0.9 - 0.5 * min(self.t / self.total, 1.0)
            self.t += 1

    vals, nfev = [], []
    vmax = 0.2 * (F.high - F.low)  # same clamp as ours (vmax_frac = 0.2)
    for s in seeds:
        task = Task(problem=_P(), max_iters=iterations if budget is None else np.inf,
                    max_evals=np.inf if budget is None else int(budget))
        if label == "niapy CS":
            algo = CuckooSearch(population_size=N, pa=0.25, seed=s)
        else:
            algo = ParticleSwarmAlgorithm(population_size=N, c1=2.0, c2=2.0, w=0.9, min_velocity=-vmax,
                                          max_velocity=vmax, seed=s, callbacks=[_Inertia(iterations)])
        _, fx = algo.run(task)
        vals.append(float(fx))
        nfev.append(float(min(task.evals, budget) if budget is not None else task.evals))
    return np.array(vals), np.array(nfev)


def _cell(job: tuple) -> tuple[tuple, np.ndarray, np.ndarray, float]:
    label, key, iterations, budget, seeds, tag = job
    t0 = time.perf_counter()
    if label in OURS:
        v, n = _run_ours(label, key, iterations, seeds)
    elif label.startswith("mealpy"):
        v, n = _run_mealpy(label, key, iterations, budget, seeds)
    else:
        v, n = _run_niapy(label, key, iterations, budget, seeds)
    return (tag, label, key), v, n, time.perf_counter() - t0


# ----------------------------------------------------------------------------- tables


def _fmt(x: float) -> str:
    if x == 0.0:
        return "0"
    if not math.isfinite(x):
        return str(x)
    return f"{x:.4e}"


def _table(title: str, rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    line = lambda cells: "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths)) + " |"  # noqa: E731
    out = [f"### {title}", "", line(header), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    out += [line(r) for r in rows]
    return "\n".join(out) + "\n"


def _stats(v: np.ndarray) -> tuple[str, str, str, str]:
    return _fmt(float(v.min())), _fmt(float(v.max())), _fmt(float(v.mean())), f"{100.0 * np.mean(v < SUCCESS_F):.0f}%"


def overhead_table(reps: int = 30) -> str:
    """Pure per-iteration overhead (trivial objective) and one decide()-sized call on Sphere."""
    triv = lambda x: x[:, 0] * 0.0  # noqa: E731
    rows = []
    for label, (method, opts) in OURS.items():
        minimize(triv, [(-1.0, 1.0)] * D, method=method, iterations=100, rng=0, **opts)  # warm-up
        t0 = time.perf_counter()
        for s in range(reps):
            minimize(triv, [(-1.0, 1.0)] * D, method=method, iterations=100, rng=s, **opts)
        dt_triv = (time.perf_counter() - t0) / reps
        t0 = time.perf_counter()
        for s in range(reps):
            r = minimize(tf.sphere, tf.get("sphere").bounds(D), method=method, iterations=100, rng=s, **opts)
        dt_sph = (time.perf_counter() - t0) / reps
        rows.append([label, f"{dt_triv / 100 * 1e6:.1f}", f"{dt_triv * 1e3:.2f}", f"{dt_sph * 1e3:.2f}",
                     f"{r.nfev}"])
    return _table("Overhead: N = 30, D = 2, T = 100 (one process)", rows,
                  ["method", "us / iteration (trivial fun)", "ms / call (trivial fun)", "ms / call (Sphere)",
                   "nfev (Sphere)"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.bench_table2", description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=30, help="independent seeded runs per cell (default 30)")
    ap.add_argument("--ref-runs", type=int, default=None, help="runs for mealpy/niapy cells (default: --runs)")
    ap.add_argument("--quick", action="store_true", help="5 runs, T = 100 only")
    ap.add_argument("--iterations", type=int, nargs="+", default=None, help="T values (default 100 200 500)")
    ap.add_argument("--no-ref", action="store_true", help="skip mealpy / niapy")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes")
    ap.add_argument("--write-docs", action="store_true", help="write docs/bench_table2.md")
    a = ap.parse_args(argv)
    runs = 5 if a.quick else a.runs
    Ts = a.iterations or ([100] if a.quick else [100, 200, 500])
    ref_runs = a.ref_runs if a.ref_runs is not None else runs
    seeds = [SEED0 + r for r in range(runs)]
    ref_seeds = seeds[:ref_runs]

    notes = []
    refs = []
    if a.no_ref:
        notes.append("mealpy / niapy columns skipped (--no-ref).")
    else:
        for lib in ("mealpy", "niapy"):
            if _have(lib):
                refs += [r for r in REFS if r.startswith(lib)]
            else:
                notes.append(f"{lib} is not installed: its columns are skipped "
                             f"(pip install mealpy==3.0.2 niapy==2.7.1).")
    for n_ in notes:
        print("NOTE:", n_, flush=True)

    t_start = time.perf_counter()
    out: list[str] = []
    head = (f"Protocol: D = {D}, N = {N}, P_CR = 0.2, K = 0.55, Pa = 0.25, PSO c1 = c2 = 2, w 0.9 -> 0.4; "
            f"{runs} seeded runs per cell ({ref_runs} for mealpy/niapy); success = f < {SUCCESS_F:g}. "
            f"Ackley in its standard form cos(2 pi x_i). ICS defaults: "
            + ", ".join(f"{k}={v}" for k, v in DEFAULTS["ics"].items()) + ".")
    print(head, flush=True)
    out.append(head + "\n")
    ov = overhead_table()
    print(ov, flush=True)
    out.append(ov)

    rows = [[F, alg, _fmt(PAPER[(k, alg)][0]), _fmt(PAPER[(k, alg)][1]), _fmt(PAPER[(k, alg)][2])]
            for k, F in zip(FUNCS, ("Sphere", "Ackley", "Griewank", "Schaffer")) for alg in ("PSO", "CS", "ICS")]
    pt = _table("Paper, Table 2 (T and number of runs not stated)", rows, ["function", "algorithm", "best", "worst", "mean"])
    print(pt, flush=True)
    out.append(pt)

    labels = list(OURS) + refs
    results: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
    with ProcessPoolExecutor(max_workers=max(1, a.jobs)) as pool:
        # phase 1: equal iterations (ICS first so the budgets are known early)
        jobs = [(lab, k, T, None, ref_seeds if lab in refs else seeds, ("iter", T))
                for T in Ts for k in FUNCS for lab in labels]
        for tag, v, n, dt in pool.map(_cell, jobs):
            results[tag] = (v, n)
        # phase 2: equal budgets = ICS's mean nfev at T
        pilots = {}
        for lab in ("CS", "ICS (paper only)"):
            for k in FUNCS:
                v, n = _run_ours(lab, k, 50, [SEED0 - 1])
                pilots[(lab, k)] = (n[0] - N) / 50.0
        jobs = []
        for T in Ts:
            for k in FUNCS:
                B = int(round(results[(("iter", T), "ICS", k)][1].mean()))
                for lab in labels:
                    if lab == "ICS":
                        continue
                    if lab == "PSO" or lab.endswith("PSO"):
                        its = max(1, (B - N) // N)
                    elif (lab, k) in pilots:
                        its = max(1, int(round((B - N) / pilots[(lab, k)])))
                    else:  # third-party CS: stopped by the budget
                        its = max(1, int(round((B - N) / (1.25 * N))))
                    jobs.append((lab, k, its, B if lab in refs else None,
                                 ref_seeds if lab in refs else seeds, ("fev", T)))
        for tag, v, n, dt in pool.map(_cell, jobs):
            results[tag] = (v, n)
    for T in Ts:
        for k in FUNCS:
            results[(("fev", T), "ICS", k)] = results[(("iter", T), "ICS", k)]

    goals: list[str] = []
    for mode in ("iter", "fev"):
        for T in Ts:
            rows = []
            for k, Fname in zip(FUNCS, ("Sphere", "Ackley", "Griewank", "Schaffer")):
                for lab in labels:
                    v, n = results[((mode, T), lab, k)]
                    p = PAPER.get((k, PAPER_LABEL.get(lab, "")))
                    rows.append([Fname, lab, *_stats(v), f"{n.mean():.0f}", _fmt(p[2]) if p and mode == "iter" else ""])
            if mode == "iter":
                title = f"Equal iterations, T = {T}"
            else:
                title = f"Equal evaluations: budget = ICS mean nfev at T = {T}"
            tab = _table(title, rows, ["function", "algorithm", "best", "worst", "mean", "success",
                                       "mean nfev", "paper mean"])
            print(tab, flush=True)
            out.append(tab)

    # goals (see docs/optimizers.md)
    def mean_of(mode, T, lab, k):
        return float(results[((mode, T), lab, k)][0].mean())

    def succ_of(mode, T, lab, k):
        return float(np.mean(results[((mode, T), lab, k)][0] < SUCCESS_F))

    if 100 in Ts:
        for k in ("sphere", "ackley"):
            m, pm = mean_of("iter", 100, "ICS", k), PAPER[(k, "ICS")][2]
            goals.append(f"{'PASS' if m <= pm else 'FAIL'}: ICS mean on {k} at T=100 {_fmt(m)} <= paper {_fmt(pm)}")
    if 500 in Ts:
        for k in FUNCS:
            s = succ_of("iter", 500, "ICS", k)
            goals.append(f"{'PASS' if s >= 0.97 else 'FAIL'}: ICS success on {k} at T=500 {100 * s:.1f}% >= 97%")
    for T in Ts:
        for k in FUNCS:
            si, sp = succ_of("fev", T, "ICS", k), succ_of("fev", T, "PSO", k)
            mi, mp = mean_of("fev", T, "ICS", k), mean_of("fev", T, "PSO", k)
            ok = si > sp or (si == sp and mi <= mp)
            goals.append(f"{'PASS' if ok else 'FAIL'}: ICS vs PSO at equal nfev (T={T}) on {k}: success "
                         f"{100 * si:.0f}% vs {100 * sp:.0f}%, mean {_fmt(mi)} vs {_fmt(mp)}")
    gtxt = "### Goals\n\n" + "\n".join(f"- {g}" for g in goals) + "\n"
    print(gtxt, flush=True)
    out.append(gtxt)
    env = (f"Machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
           f"numpy {np.__version__}; wall time {time.perf_counter() - t_start:.0f} s with {a.jobs} jobs.")
    print(env)
    out.append(env + "\n")

    if a.write_docs:
        path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "bench_table2.md")
        with open(path, "w", encoding="utf-8") as fh:
            fh.write("# Table 2 benchmark (generated by `python -m bench.bench_table2 --write-docs`)\n\n")
            for n_ in notes:
                fh.write(f"Note: {n_}\n\n")
            fh.write("\n".join(out))
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
