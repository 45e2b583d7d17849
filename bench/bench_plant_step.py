"""Steps per second of the pure plant core (autopilot + controller + RK4 dynamics + traffic).

Prints a table: scenario size, integration step, plant steps/s, and the real-time factor at that
step (sim seconds per wall second).  The goal for the full plant including MAVLink I/O is >= 100x
real time; this measures the pure core only (no sockets, no AIS encoding unless ``--ais``).

    python -m bench.bench_plant_step [--seconds 120] [--ais]
"""

from __future__ import annotations

import argparse
import math
import time

from sim.plant import Plant
from sim.scenario import parse_scenario


def scenario(n_targets: int) -> dict:
    targets = []
    for i in range(n_targets):
        ang = 2 * math.pi * i / max(n_targets, 1)
        targets.append({
            "name": f"T{i:02d}", "mmsi": 230000000 + i, "north_m": 1500 * math.cos(ang),
            "east_m": 1500 * math.sin(ang), "course_deg": (math.degrees(ang) + 180.0) % 360.0,
            "speed_mps": 3.0 + (i % 5), "ais_class": "A" if i % 2 else "B",
            "behaviour": "colregs" if i % 3 == 0 else "constant",
        })
    return {
        "scenario": {"name": f"bench{n_targets}", "duration_s": 3600, "safety_radius_m": 50,
                     "origin_lat_deg": 59.9, "origin_lon_deg": 10.7},
        "own_ship": {"north_m": 0, "east_m": 0, "course_deg": 0, "speed_mps": 5, "cruise_speed_mps": 5,
                     "mode": "AUTO", "waypoints": [{"north_m": 2000, "east_m": 0}, {"north_m": 2000, "east_m": 2000},
                                                   {"north_m": 0, "east_m": 0}]},
        "targets": targets,
    }


def measure(n_targets: int, sim_s: float, step_s: float, ais: bool) -> tuple[int, float]:
    plant = Plant(parse_scenario(scenario(n_targets)), step_s=step_s)
    n = int(round(sim_s / step_s))
    t0 = time.perf_counter()
    if ais:
        for _ in range(n):
            plant.step(step_s)
            plant.ais_due()
    else:
        plant.step(sim_s)
    wall = time.perf_counter() - t0
    assert plant.steps == n
    return n, wall


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=600.0, help="sim seconds per case")
    ap.add_argument("--ais", action="store_true", help="also poll the AIS schedule every step")
    args = ap.parse_args(argv)
    print("bench_plant_step: pure plant core (no I/O)" + (" + AIS schedule polled every step" if args.ais else ""))
    print(f"{'targets':>8} {'step_s':>7} {'steps':>7} {'wall_s':>8} {'steps/s':>10} {'x real time':>12}")
    measure(1, 30.0, 0.05, args.ais)  # warm-up (first calls, caches)
    for n_targets in (1, 20):
        for step_s in (0.05, 0.02):
            n, wall = measure(n_targets, args.seconds, step_s, args.ais)
            print(f"{n_targets:>8} {step_s:>7.3f} {n:>7} {wall:>8.3f} {n / wall:>10.0f} {args.seconds / wall:>12.0f}")


if __name__ == "__main__":
    main()
