"""Run every benchmark in turn; each prints its own table (``make bench``).

    python -m bench.run_all            # full runs (bench_table2 with mealpy/niapy takes ~20 min)
    python -m bench.run_all --quick    # shorter runs of each (a few minutes in all)
    python -m bench.run_all --only bench_decision,bench_plant_rtf

Benchmarks measure; they assert nothing.  Run them on a quiet machine: every figure depends on load
(each benchmark prints the load average beside its figures).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

# (module, arguments for a full run, arguments for --quick)
BENCHES = [
    ("bench_table2", [], ["--quick", "--no-ref"]),
    ("bench_decision", [], ["--quick"]),
    ("bench_solver", [], ["--n", "60", "--targets", "1,10"]),
    ("bench_service_loop", [], ["--quick"]),
    ("bench_plant_rtf", [], ["--sim-s", "60", "--png", ""]),
    ("bench_plant_step", [], ["--seconds", "60"]),
    ("bench_ais_tracks", [], []),
]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs of each benchmark")
    ap.add_argument("--only", default="", help="comma-separated benchmark names")
    args = ap.parse_args(argv)
    only = {s.strip() for s in args.only.split(",") if s.strip()}
    failed = []
    for name, full, quick in BENCHES:
        if only and name not in only:
            continue
        cmd = [sys.executable, "-m", f"bench.{name}", *(quick if args.quick else full)]
        print(f"\n==== {' '.join(cmd[1:])}", flush=True)
        t0 = time.monotonic()
        rc = subprocess.call(cmd)
        print(f"==== {name}: exit {rc} after {time.monotonic() - t0:.0f} s", flush=True)
        if rc != 0:
            failed.append(name)
    if failed:
        print(f"failed to run: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
