"""Lockstep speed and campaign throughput (prints figures; nothing here is a timed test).

    python -m bench.bench_campaign [--cases 12] [--repeat 2]

1. Real-time factor of one lockstep run (the real service + plant on the virtual clock, one core),
   for 1 and 5 targets: the canonical head_on and mixed_traffic, and generated 5-target cases.
2. Campaign throughput on the same generated cases with 1 and then 2 Dask worker processes, from
   one invocation, and their ratio (simulated seconds per wall second).
The host load is printed with every figure: this machine is shared.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from campaign.lockstep import LockstepRun, lockstep_config
from campaign.runner import DEFAULT_CONFIG, CampaignSpec, run_campaign
from campaign.sources import SCENARIO_DIR, random_scenario, to_toml
from service.config import load_config
from service.decision import warmup
from sim.scenario import load_scenario, parse_scenario


def _load() -> str:
    return "load %.2f %.2f %.2f" % os.getloadavg()


def _five_target_cases(n: int) -> list[dict]:
    out, i = [], 0
    while len(out) < n and i < 5000:
        _, d = random_scenario(99, i, kind="mixed")
        if len(d["targets"]) == 5:
            out.append(d)
        i += 1
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=12, help="generated cases for the 1- vs 2-worker throughput")
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args(argv)
    if args.cases < 1 or args.repeat < 0:
        ap.error("--cases must be >= 1 and --repeat >= 0")
    base = load_config(DEFAULT_CONFIG)
    warmup(base.decision_settings())
    print("## Lockstep real-time factor (one process, one core)\n")
    print("| scenario | targets | sim s | wall s | RTF | host |\n|---|---:|---:|---:|---:|---|")
    import tomllib

    scen = [("head_on", load_scenario(SCENARIO_DIR / "head_on.toml")),
            ("mixed_traffic", load_scenario(SCENARIO_DIR / "mixed_traffic.toml"))]
    scen += [(d["scenario"]["name"], parse_scenario(tomllib.loads(to_toml(d)))) for d in _five_target_cases(3)]
    for _ in range(args.repeat):
        for name, sc in scen:
            r = LockstepRun(sc, lockstep_config(base, sc)).run()
            print(f"| {name} | {len(sc.targets)} | {r.sim_s:.0f} | {r.wall_s:.2f} | {r.real_time_factor:.0f} | {_load()} |")
    print("\n## Campaign throughput, 1 vs 2 workers (same cases, one invocation)\n")
    tmp = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    try:
        rows = []
        for workers in (1, 2):
            out = tmp / f"w{workers}"
            t0 = time.perf_counter()
            rec = run_campaign(CampaignSpec(sources=[f"random:{args.cases}"], out=out, workers=workers, seed=5),
                               progress=False)
            rows.append((workers, rec, time.perf_counter() - t0))
        print("| workers | cases | sim s | wall s (incl. cluster start) | sim s per wall s | host |\n|---:|---:|---:|---:|---:|---|")
        for w, rec, wall in rows:
            print(f"| {w} | {rec['ran']} | {rec['sim_s']:.0f} | {wall:.1f} | {rec['sim_s'] / wall:.0f} | {_load()} |")
        r1 = rows[0][1]["sim_s"] / rows[0][2]
        r2 = rows[1][1]["sim_s"] / rows[1][2]
        print(f"\n2-worker / 1-worker throughput ratio: {r2 / r1:.2f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
