"""Real-time factor of the SITL plant at full speed-up, and its course / speed step responses.

Run: ``.venv/bin/python -m bench.bench_plant_rtf [--sim-s 300] [--png docs/img/plant_step_response.png]``

Table 1 — real-time factor (simulated seconds per wall second, goal >= 100x), h = 0.05 s, with 1 and
20 targets, for three stacks:

* ``pure``    : ``Plant.step`` only (autopilot + controller + RK4 + traffic; no AIS, no MAVLink)
* ``vehicle`` : plant + AIS schedule + the sans-I/O MAVLink vehicle encoding every telemetry frame
                at the default rates (no sockets)
* ``full``    : ``PlantRunner`` at ``speedup="max"`` in asyncio: TCP endpoint with one connected
                client draining the bytes, AIS NMEA over UDP to a local sink, ground-truth records
                updated every step (log written to /dev/null) -- what a sped-up end-to-end test runs.

Table 2 — step responses in GUIDED (velocity targets refreshed at 2 Hz as a companion would):
speed 0 -> 5 m/s at course 000, then a course step 000 -> 090 at 5 m/s; time to 90 %, settling time (last exit from the band), overshoot.
The paper's Fig 11 shows the same kind of result: the output course and speed follow the
collision-avoidance commands after a short transient, with no sustained error.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import os
import socket
import time

import numpy as np

from sim.mavlink_vehicle import MavlinkVehicle
from sim.plant import Plant
from sim.runner import PlantRunner
from sim.scenario import parse_scenario


def scenario(n_targets: int, duration_s: float) -> object:
    rng = np.random.default_rng(1)
    targets = []
    for i in range(n_targets):
        brg = rng.uniform(0, 2 * math.pi)
        rng_m = rng.uniform(800, 3000)
        targets.append({
            "name": f"T{i:02d}", "mmsi": 412100000 + i,
            "north_m": rng_m * math.cos(brg), "east_m": rng_m * math.sin(brg),
            "course_deg": float(rng.uniform(0, 360)), "speed_mps": float(rng.uniform(2, 9)),
            "length_m": 30.0, "beam_m": 8.0, "ais_class": "A" if i % 3 else "B",
        })
    return parse_scenario({
        "scenario": {"name": f"rtf-{n_targets}", "duration_s": duration_s, "safety_radius_m": 50.0,
                     "origin_lat_deg": 38.9, "origin_lon_deg": 121.6},
        "own_ship": {"north_m": 0.0, "east_m": 0.0, "course_deg": 0.0, "speed_mps": 5.0, "armed": True,
                     "mode": "AUTO", "waypoints": [{"north_m": 3000.0, "east_m": 0.0},
                                                  {"north_m": 3000.0, "east_m": 3000.0}]},
        "targets": targets,
    })


def rtf_pure(n: int, sim_s: float) -> float:
    p = Plant(scenario(n, sim_s))
    t0 = time.perf_counter()
    p.step(sim_s)
    return sim_s / (time.perf_counter() - t0)


def rtf_vehicle(n: int, sim_s: float) -> tuple[float, int]:
    p = Plant(scenario(n, sim_s))
    v = MavlinkVehicle(p, ais_vessel_always=True)
    steps = int(round(sim_s / p.step_s))
    nbytes = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        p.step(p.step_s)
        reps = p.ais_due(p.t_s)
        if reps:
            v.push_ais(reps)
        v.update()
        nbytes += len(v.drain())
    return sim_s / (time.perf_counter() - t0), nbytes


async def _rtf_full(n: int, sim_s: float) -> tuple[float, int, int]:
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.setblocking(False)
    r = PlantRunner(scenario(n, sim_s), speedup=None, mavlink=["tcpin:127.0.0.1:0"],
                    ais_udp=("127.0.0.1", sink.getsockname()[1]), log_path=os.devnull)
    await r.start()
    got = 0

    class Drain(asyncio.Protocol):
        def data_received(self, data: bytes) -> None:
            nonlocal got
            got += len(data)

    loop = asyncio.get_running_loop()
    tr, _ = await loop.create_connection(Drain, "127.0.0.1", r.ports[0])
    try:
        await r.run()
    finally:
        tr.close()
        await r.stop()
        sink.close()
    return r.stats.real_time_factor, got, r.stats.ais_datagrams


def rtf_full(n: int, sim_s: float) -> tuple[float, int, int]:
    return asyncio.run(_rtf_full(n, sim_s))


def step_responses(png: str | None) -> None:
    sc = parse_scenario({
        "scenario": {"name": "step", "duration_s": 200.0, "safety_radius_m": 50.0,
                     "origin_lat_deg": 38.9, "origin_lon_deg": 121.6},
        "own_ship": {"north_m": 0.0, "east_m": 0.0, "course_deg": 0.0, "speed_mps": 0.0, "armed": True,
                     "mode": "GUIDED", "cruise_speed_mps": 6.0},
    })
    p = Plant(sc)
    ap = p.autopilot
    log = []
    t_course = 60.0
    while p.t_s < 120.0 - 1e-9:
        if abs((p.t_s * 2) - round(p.t_s * 2)) < 1e-6:       # refresh at 2 Hz
            course = 0.0 if p.t_s < t_course else math.pi / 2
            ap.guided_velocity(course, 5.0, p.t_s)
        p.step(p.step_s)
        o = p.own
        log.append((p.t_s, 0.0 if p.t_s < t_course else 90.0, 5.0,
                    math.degrees(o.heading_rad) % 360.0, math.degrees(o.cog_rad) % 360.0, o.sog_mps))
    a = np.array(log)
    t, cmd_c, cmd_s, hdg, cog, sog = a.T

    def first(mask):
        idx = np.flatnonzero(mask)
        return float(t[idx[0]]) if idx.size else math.nan

    def settle(sig, target, tol, t_from, t_to):
        sel = (t >= t_from) & (t < t_to)
        ts, ys = t[sel], sig[sel]
        out = np.flatnonzero(np.abs(ys - target) > tol)
        return float(ts[out[-1]] - t_from) if out.size else 0.0

    sp_rise = first((sog >= 0.9 * 5.0) & (t < t_course))
    sp_settle = settle(sog, 5.0, 0.25, 0.0, t_course)
    sp_over = float(np.max(sog[t < t_course]) - 5.0)
    hdg_wrapped = np.where(hdg > 270, hdg - 360, hdg)
    c_rise = first((hdg_wrapped >= 0.9 * 90.0) & (t >= t_course)) - t_course
    c_settle = settle(hdg_wrapped, 90.0, 3.0, t_course, 120.0)
    c_over = float(np.max(hdg_wrapped[t >= t_course]) - 90.0)
    sp_dip = float(5.0 - np.min(sog[t >= t_course]))
    print("\nStep responses (GUIDED velocity targets at 2 Hz, Telemetron proxy, h = 0.05 s)")
    print(f"{'step':<28}{'to 90% [s]':>17}{'settle [s]':>12}{'band':>10}{'overshoot':>12}")
    print(f"{'speed 0 -> 5 m/s':<28}{sp_rise:>17.1f}{sp_settle:>12.1f}{'±0.25 m/s':>10}{sp_over:>10.2f} m/s")
    print(f"{'course 000 -> 090 @ 5 m/s':<28}{c_rise:>17.1f}{c_settle:>12.1f}{'±3 deg':>10}{c_over:>10.1f} deg")
    print(f"speed dip during the turn: {sp_dip:.2f} m/s")
    if png:
        try:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            print("(matplotlib not installed: no PNG)")
            return
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        ax1.plot(t, cmd_c, "k--", label="commanded course")
        ax1.plot(t, hdg_wrapped, label="heading")
        ax1.plot(t, np.where(cog > 270, cog - 360, cog), label="course over ground", alpha=0.7)
        ax1.set_ylabel("deg (compass)")
        ax1.legend(loc="lower right")
        ax1.grid(True, alpha=0.3)
        ax2.plot(t, cmd_s, "k--", label="commanded speed")
        ax2.plot(t, sog, label="speed over ground")
        ax2.set_ylabel("m/s")
        ax2.set_xlabel("simulated time [s]")
        ax2.legend(loc="lower right")
        ax2.grid(True, alpha=0.3)
        fig.suptitle("SITL plant: GUIDED speed and course steps (cf. Fan et al. 2021 Fig 11)")
        fig.tight_layout()
        os.makedirs(os.path.dirname(png) or ".", exist_ok=True)
        fig.savefig(png, dpi=100)
        print(f"saved {png}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sim-s", type=float, default=300.0, help="simulated seconds per run")
    ap.add_argument("--png", default="docs/img/plant_step_response.png", help="'' for no PNG")
    args = ap.parse_args()
    print(f"Plant real-time factor (sim s per wall s; goal >= 100x), {args.sim_s:.0f} s simulated, h = 0.05 s")
    print(f"{'targets':>8}{'pure plant':>14}{'+ MAVLink vehicle':>20}{'full runner (max)':>20}"
          f"{'MAVLink kB/sim-s':>18}")
    for n in (1, 20):
        pure = rtf_pure(n, args.sim_s)
        veh, nbytes = rtf_vehicle(n, args.sim_s)
        full, got, _ = rtf_full(n, args.sim_s)
        print(f"{n:>8}{pure:>13.0f}x{veh:>19.0f}x{full:>19.0f}x{got / args.sim_s / 1000:>18.2f}")
    step_responses(args.png or None)


if __name__ == "__main__":
    main()
