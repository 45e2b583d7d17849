"""Decision-core benchmarks: quality against a brute-force grid, and decide() latency.

    python -m bench.bench_decision            # full run (1000 encounters per target count)
    python -m bench.bench_decision --quick    # 100 encounters per target count, fewer timings
    python -m bench.bench_decision --write-docs   # also write docs/bench_decision.md

Quality: seeded random encounters with 1, 5, 20 and 100 targets (1-4 of them on a collision course
with the own ship, the rest random traffic within 5 km; half of the targets have a known hull size
-> ellipse model).  For every encounter that needs a manoeuvre (``Action.AVOID``/``EMERGENCY``) the
cost of ``decide()`` is compared with the best point of a brute-force grid of 0.5 deg x 0.05 m/s over
the same bounds and the same constraints (``Problem.fitness``), and with the coarse sweep alone
(5 deg x 0.25 m/s).  Feasibility agreement: decide() finds a feasible manoeuvre iff the grid has one.

Latency: ``time.perf_counter`` (wall) around ``decide()`` for 1, 10, 50, 100 and 200 targets
(encounters from the same generator, each with at least one give-way threat), after a warm-up call;
also the thread's CPU time (``time.thread_time``), which is what the decision costs when the machine
is shared (other processes inflate wall time, not CPU time).

Goals (task brief): cost within 0.01 of the grid optimum in >= 99 % of encounters, never worse than
the coarse sweep; p99 <= 2 ms with 10 targets and <= 20 ms with 100 targets on a 2-core machine.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from service.decision import Action, DecisionSettings, OwnShip, Target, build_problem, decide, warmup
from service.decision import _kernels
from service.decision.decide import fine_grid
from service.decision.frames import velocity_xy

ACT = (Action.AVOID, Action.EMERGENCY)


def encounter(rng: np.random.Generator, n: int):
    """One random encounter: own ship + n targets (1-4 on a collision course, the rest traffic)."""
    own = OwnShip(0.0, 0.0, float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(1.0, 8.0)))
    ux, uy = velocity_xy(own.course_rad, own.speed_mps)
    n_threat = min(n, int(rng.integers(1, 5)))
    ts = []
    for i in range(n):
        vt, ct = float(rng.uniform(0.0, 8.0)), float(rng.uniform(0, 2 * math.pi))
        size = float(rng.uniform(10.0, 250.0)) if rng.random() < 0.5 else 0.0
        if i < n_threat:
            tc = rng.uniform(30.0, 250.0)
            vx, vy = velocity_xy(ct, vt)
            off = rng.normal(0.0, 60.0, 2)
            e, nn = (ux - vx) * tc + off[0], (uy - vy) * tc + off[1]
        else:
            e, nn = rng.uniform(-5000, 5000), rng.uniform(-5000, 5000)
        ts.append(Target(f"t{i}", float(nn), float(e), ct, vt, size, size / 6.0))
    return own, ts


def quality(n_targets: int, count: int, seed: int, settings: DecisionSettings):
    rng = np.random.default_rng(seed)
    gaps, sweep_gaps, worse_than_sweep, agree, n_act, n_feas, t_grid = [], [], 0, 0, 0, 0, 0.0
    for _ in range(count):
        own, ts = encounter(rng, n_targets)
        d = decide(own, ts, settings)
        if d.action not in ACT:
            continue
        n_act += 1
        p = build_problem(own, ts, settings)
        t0 = time.perf_counter()
        G = fine_grid(p.bounds)
        f = p.fitness.screen(G)     # exact for feasible points; infeasible ones only need >= P0
        t_grid += time.perf_counter() - t0
        g_feas = bool(f.min() < p.fitness.P0)
        agree += int(g_feas == d.feasible)
        if g_feas and d.feasible:
            n_feas += 1
            gmin = float(f.min())
            gaps.append(d.cost - gmin)
            sweep_gaps.append(d.extra["sweep_cost"] - gmin)
            worse_than_sweep += int(d.cost > d.extra["sweep_cost"] + 1e-12)
    g, sg = np.array(gaps), np.array(sweep_gaps)
    return dict(n=n_targets, encounters=count, acted=n_act, both_feasible=n_feas,
                agree=agree / max(n_act, 1),
                gap_med=float(np.median(g)) if g.size else math.nan,
                gap_p99=float(np.percentile(g, 99)) if g.size else math.nan,
                gap_max=float(g.max()) if g.size else math.nan,
                within=float(np.mean(g <= 0.01)) if g.size else math.nan,
                sweep_med=float(np.median(sg)) if sg.size else math.nan,
                sweep_p99=float(np.percentile(sg, 99)) if sg.size else math.nan,
                sweep_within=float(np.mean(sg <= 0.01)) if sg.size else math.nan,
                worse_than_sweep=worse_than_sweep, grid_s=t_grid / max(n_act, 1))


def latency(n_targets: int, count: int, seed: int, settings: DecisionSettings):
    rng = np.random.default_rng(seed)
    cases = []
    while len(cases) < count:
        own, ts = encounter(rng, n_targets)
        if build_problem(own, ts, settings).needs_action:
            cases.append((own, ts))
    warmup(settings)              # as the service does at start-up: every kernel loaded, emergency too
    decide(*cases[0], settings)   # lattice caches for this size
    times, cpu, nfev, acts, emerg = [], [], [], {}, []
    for own, ts in cases:
        c0 = time.thread_time()
        t0 = time.perf_counter()
        d = decide(own, ts, settings)
        times.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
        nfev.append(d.optimizer.nfev if d.optimizer else 0)
        acts[d.action.value] = acts.get(d.action.value, 0) + 1
        emerg.append(d.action is Action.EMERGENCY)
    t = np.array(times) * 1e3
    c = np.array(cpu) * 1e3
    ne = ~np.array(emerg)
    return dict(n=n_targets, count=count, med_ms=float(np.median(t)), p99_ms=float(np.percentile(t, 99)),
                p99_ne_ms=float(np.percentile(t[ne], 99)), cpu_p99_ne_ms=float(np.percentile(c[ne], 99)),
                emerg_cpu_med_ms=float(np.median(c[~ne])) if (~ne).any() else math.nan,
                max_ms=float(t.max()), cpu_med_ms=float(np.median(c)), cpu_p99_ms=float(np.percentile(c, 99)),
                nfev=float(np.mean(nfev)), actions=acts)


def fmt_quality(rows) -> str:
    h = ("| targets | encounters | acted | both feasible | feasibility agreement | gap median | gap p99 | gap max "
         "| within 0.01 | sweep gap median | sweep gap p99 | sweep within 0.01 | worse than sweep |\n"
         "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    return h + "".join(
        f"| {r['n']} | {r['encounters']} | {r['acted']} | {r['both_feasible']} | {100 * r['agree']:.1f} % "
        f"| {r['gap_med']:+.4f} | {r['gap_p99']:+.4f} | {r['gap_max']:+.4f} | {100 * r['within']:.1f} % "
        f"| {r['sweep_med']:+.4f} | {r['sweep_p99']:+.4f} | {100 * r['sweep_within']:.1f} % | {r['worse_than_sweep']} |\n"
        for r in rows)


def fmt_latency(rows) -> str:
    h = ("| targets | decisions | wall median ms | wall p99 ms | wall max ms | CPU median ms | CPU p99 ms "
         "| wall p99 w/o emergencies | CPU p99 w/o emergencies | CPU median of emergencies "
         "| mean nfev (optimizer) | actions |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n")
    return h + "".join(
        f"| {r['n']} | {r['count']} | {r['med_ms']:.2f} | {r['p99_ms']:.2f} | {r['max_ms']:.2f} "
        f"| {r['cpu_med_ms']:.2f} | {r['cpu_p99_ms']:.2f} | {r['p99_ne_ms']:.2f} | {r['cpu_p99_ne_ms']:.2f} "
        f"| {r['emerg_cpu_med_ms']:.2f} | {r['nfev']:.0f} "
        f"| {', '.join(f'{k} {v}' for k, v in sorted(r['actions'].items()))} |\n" for r in rows)


def fmt_goals(qrows, runs) -> str:
    """The issue's goals as PASS/FAIL lines (latency: the worst run's wall p99)."""
    lines = []
    if qrows:
        w = min(r["within"] for r in qrows)
        lines.append(f"- cost within 0.01 of the grid in >= 99 % of encounters (every size): "
                     f"{'PASS' if w >= 0.99 else 'FAIL'} (lowest {100 * w:.1f} %)")
        ws = sum(r["worse_than_sweep"] for r in qrows)
        lines.append(f"- never worse than the coarse sweep: {'PASS' if ws == 0 else 'FAIL'} ({ws} cases)")
    for n, lim in ((10, 2.0), (100, 20.0)):
        p = [next(r for r in lrows if r["n"] == n)["p99_ms"] for lrows in runs]
        lines.append(f"- decide() p99 <= {lim:g} ms with {n} targets: {'PASS' if max(p) <= lim else 'FAIL'} "
                     f"(wall p99 {' / '.join(f'{v:.2f}' for v in p)} ms)")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="100 encounters per size, 100 timed decisions")
    ap.add_argument("--write-docs", action="store_true", help="write docs/bench_decision.md")
    ap.add_argument("--seed", type=int, default=2021)
    ap.add_argument("--latency-only", action="store_true", help="skip the quality tables")
    ap.add_argument("--repeat", type=int, default=1,
                    help="run the latency table this many times (same decisions) and report every run's p99")
    args = ap.parse_args(argv)
    s = DecisionSettings(course_alone_max_rad=0.0)   # Eq 23 optimality (the Rule 8(b) course-alone preference off)
    nq, nl = (100, 100) if args.quick else (1000, 500)
    env = (f"python {platform.python_version()}, numpy {np.__version__}, numba kernel: {_kernels.HAVE_NUMBA}, "
           f"{os.cpu_count()} CPUs, load average at start {os.getloadavg()[0]:.2f}")
    print(f"# decision benchmarks ({'quick' if args.quick else 'full'}); {env}")
    t0 = time.perf_counter()
    qrows = []
    for n in (() if args.latency_only else (1, 5, 20, 100)):
        qrows.append(quality(n, nq, args.seed + n, s))
        print(f"  quality n={n}: done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    qt = fmt_quality(qrows)
    print("\n## Decision quality: decide() vs brute-force grid 0.5 deg x 0.05 m/s (cost gap = decide - grid)\n")
    print(qt)
    runs = []
    for k in range(max(1, args.repeat)):
        lrows = [latency(n, nl, args.seed + 1000 + n, s) for n in (1, 10, 50, 100, 200)]
        runs.append(lrows)
        if k:
            print(f"  latency run {k + 1}: done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    lrows = runs[-1]
    lt = fmt_latency(lrows)
    if len(runs) > 1:
        lt += (f"\n(the last of {len(runs)} runs over the same decisions; wall p99 ms of every run: "
               + "; ".join(f"{n} targets " + " / ".join(f"{r[i]['p99_ms']:.2f}" for r in runs)
                           for i, n in enumerate((1, 10, 50, 100, 200))) + ")\n")
    goals = fmt_goals(qrows, runs)
    load_end = os.getloadavg()[0]
    print("## decide() latency (perf_counter, after warm-up)\n")
    print(lt)
    print("## Goals\n")
    print(goals)
    print(f"load average at end {load_end:.2f}; total {time.perf_counter() - t0:.0f} s")
    if args.write_docs and not args.latency_only:
        out = Path(__file__).resolve().parent.parent / "docs" / "bench_decision.md"
        out.write_text(
            "# Decision-core benchmark results\n\n"
            f"Generated by `python -m bench.bench_decision{' --quick' if args.quick else ''} --write-docs` "
            f"({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}); {env}, load average at end {load_end:.2f}.\n"
            "See the module docstring of `bench/bench_decision.py` for the method and `docs/decision.md` for the "
            "algorithm.  Negative gaps: decide() is finer than the grid (local refinement below its resolution).\n\n"
            "## Decision quality: decide() vs brute-force grid (0.5 deg x 0.05 m/s, same bounds and constraints)\n\n"
            + qt + "\n## decide() latency\n\n" + lt + "\n## Goals\n\n" + goals)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
