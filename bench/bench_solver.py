"""decision.solver side by side: "hybrid" (sweep + ICS 4x1 + exact lattice scan + refinement) against
"ics" (the paper's ICS at population x iterations alone), on the same random encounters.

    python -m bench.bench_solver [--n 200] [--targets 1,3,10] [--population 30 --iterations 100]

Quality: the Eq 23 cost of each decision minus the best feasible point of the 0.5 deg x 0.05 m/s brute
force grid (0 = as good as the grid; negative = better, between the grid's points), and how often
each finds a feasible manoeuvre when the grid does.  Latency: decide() wall time, p50 / p99.
Stateless calls (no memory), Rule 8 on (30 deg / 25 %), course-alone preference off (Eq 23 alone).
Measures; asserts nothing.  Prints the load average beside the figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time

import numpy as np

from service.decision import DecisionSettings, OwnShip, Target, build_problem, decide, warmup
from service.decision.decide import fine_grid
from service.decision.frames import velocity_xy


def encounter(rng, n_targets: int):
    own = OwnShip(0.0, 0.0, rng.uniform(0, 2 * math.pi), rng.uniform(2, 8))
    ts = []
    for i in range(n_targets):
        tc, vt, ct = rng.uniform(30, 250), rng.uniform(0, 8), rng.uniform(0, 2 * math.pi)
        ux, uy = velocity_xy(own.course_rad, own.speed_mps)
        vx, vy = velocity_xy(ct, vt)
        off = rng.normal(0, 40, 2)
        ts.append(Target(str(i), (uy - vy) * tc + off[1], (ux - vx) * tc + off[0], ct, vt))
    return own, ts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--targets", default="1,3,10")
    ap.add_argument("--population", type=int, default=30)
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    base = DecisionSettings(rule8_min_course_change_rad=math.radians(30), rule8_min_speed_change_frac=0.25,
                            course_alone_max_rad=0.0, population=args.population, iterations=args.iterations)
    solvers = {"hybrid": base, "ics": dataclasses.replace(base, solver="ics")}
    for s in solvers.values():
        warmup(s)
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}; {args.n} encounters per row; "
          f"ics at {args.population} x {args.iterations}")
    print(f"{'targets':>7} {'solver':>7} {'acting':>6} {'feasible/grid':>13} {'cost - grid: mean':>18} "
          f"{'p95':>7} {'max':>7} {'worse>0.01':>10} {'p50 ms':>7} {'p99 ms':>7}")
    for nt in [int(x) for x in args.targets.split(",")]:
        rng = np.random.default_rng([args.seed, nt])
        cases = [encounter(rng, nt) for _ in range(args.n)]
        rows = {k: dict(gap=[], ms=[], feas=0, grid_feas=0, acting=0) for k in solvers}
        for own, ts in cases:
            p = build_problem(own, ts, base)
            if not p.needs_action:
                continue
            f = p.fitness(fine_grid(p.bounds))
            gmin = float(f.min())
            grid_ok = gmin < p.fitness.P0
            for k, s in solvers.items():
                t0 = time.perf_counter()
                d = decide(own, ts, s)
                ms = (time.perf_counter() - t0) * 1000.0
                r = rows[k]
                r["acting"] += 1
                r["ms"].append(ms)
                r["grid_feas"] += grid_ok
                if grid_ok and d.feasible:
                    r["feas"] += 1
                    r["gap"].append(d.cost - gmin)
        for k, r in rows.items():
            g = np.array(r["gap"]) if r["gap"] else np.zeros(1)
            ms = np.array(r["ms"]) if r["ms"] else np.zeros(1)
            print(f"{nt:>7} {k:>7} {r['acting']:>6} {r['feas']:>6}/{r['grid_feas']:<6} {g.mean():>18.4f} "
                  f"{np.percentile(g, 95):>7.3f} {g.max():>7.3f} {int(np.sum(g > 0.01)):>10} "
                  f"{np.percentile(ms, 50):>7.2f} {np.percentile(ms, 99):>7.2f}")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
