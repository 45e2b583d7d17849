"""``bench.bench_service_loop``'s set-up: the seeded clutter scenario the plant runs, the timestamping
relay (its own process: ``python -m bench.bench_service_loop --relay``) and a benchmark case."""

from __future__ import annotations

import asyncio
import json
import math
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
DOCS = ROOT / "docs" / "bench_service_loop.md"
PERIOD_S = 0.2                      # decision.rate_hz = 5 (the shipped default)
STAMPED = ("GLOBAL_POSITION_INT", "ATTITUDE", "SYSTEM_TIME")
SETPOINT = "SET_POSITION_TARGET_GLOBAL_INT"
OWN_SPEED_MPS = 5.0

# ------------------------------------------------------------------------------------------ scenario
def _cpa(p_rel: np.ndarray, v_rel: np.ndarray) -> tuple[float, float]:
    """(DCPA m, TCPA s) of a constant relative motion (standard CPA; the paper's Eq 1-2 quantities)."""
    vv = float(v_rel @ v_rel)
    t = 0.0 if vv < 1e-12 else -float(p_rel @ v_rel) / vv
    return float(np.linalg.norm(p_rel + v_rel * max(t, 0.0))), t


def clutter_scenario(n_targets: int, seed: int, measure_s: float, n_threats: int | None = None) -> dict:
    """A seeded scenario mapping (``sim.scenario.parse_scenario`` input) with ``n_targets`` vessels.

    Threats: ``n_threats`` (default 4 for <= 20 targets, 6 above) cross the own ship's straight track
    at plant times spread over 25 s .. max(25 s, 0.6 x ``measure_s``) (every target has reported AIS by
    10 s, so the service has >= 15 s to act) with 0-20 m miss distance: head-on
    (COLREGS Rule 14), crossing from starboard (Rule 15, own ship gives way), crossing from port (Rule
    15/17, own ship stands on), a slower vessel ahead (Rule 13, overtaking).  Background: random
    bearing/range 600-4000 m, course, speed 1-8 m/s, kept only if its DCPA to the undisturbed own track
    exceeds 400 m or it is already opening."""
    rng = np.random.default_rng(seed)
    if n_threats is None:
        n_threats = 4 if n_targets <= 20 else 6
    n_threats = min(n_threats, n_targets)
    kinds = [("head-on", 180.0, 5.0), ("crossing-stbd", 270.0, 5.0), ("crossing-port", 90.0, 4.0),
             ("overtaken", 0.0, 2.0), ("crossing-stbd-2", 300.0, 6.0), ("head-on-2", 175.0, 4.0)]
    targets: list[dict] = []
    own_v = np.array([OWN_SPEED_MPS, 0.0])
    for i in range(n_threats):
        kind, course, speed = kinds[i % len(kinds)]
        t_cpa = 25.0 + max(0.0, 0.6 * measure_s - 25.0) * i / max(1, n_threats - 1)
        meet = np.array([OWN_SPEED_MPS * t_cpa, 0.0]) + rng.uniform(-20.0, 20.0, 2)
        c = math.radians(course)
        v = speed * np.array([math.cos(c), math.sin(c)])
        start = meet - v * t_cpa
        if kind == "overtaken":          # slow vessel ahead on the same course: met when caught up
            start = np.array([(OWN_SPEED_MPS - speed) * t_cpa, rng.uniform(-10.0, 10.0)])
        targets.append({"name": f"THR{i:02d} {kind}"[:20], "mmsi": 257300000 + i,
                        "north_m": round(float(start[0]), 1), "east_m": round(float(start[1]), 1),
                        "course_deg": course % 360.0, "speed_mps": speed, "length_m": 25.0, "beam_m": 6.0,
                        "ais_class": "A"})
    k = 0
    for _ in range(100 * n_targets):
        if len(targets) >= n_targets:
            break
        brg = rng.uniform(0.0, 2.0 * math.pi)
        r = rng.uniform(600.0, 4000.0)
        p = np.array([r * math.cos(brg), r * math.sin(brg)])
        course = float(rng.uniform(0.0, 360.0))
        speed = float(rng.uniform(1.0, 8.0))
        c = math.radians(course)
        v = speed * np.array([math.cos(c), math.sin(c)])
        dcpa, tcpa = _cpa(p, v - own_v)
        if tcpa > 0.0 and dcpa < 400.0:
            continue
        targets.append({"name": f"BG{k:02d}", "mmsi": 257400000 + k,
                        "north_m": round(float(p[0]), 1), "east_m": round(float(p[1]), 1),
                        "course_deg": round(course, 1), "speed_mps": round(speed, 2),
                        "length_m": float(rng.choice([12.0, 30.0, 80.0])), "beam_m": 6.0,
                        "ais_class": "A" if k % 4 else "B"})
        k += 1
    return {
        "scenario": {"name": f"clutter_{n_targets}", "description":
                     f"{n_threats} threats + {n_targets - n_threats} background vessels (seed {seed})",
                     "duration_s": 3600.0, "safety_radius_m": 50.0,
                     "origin_lat_deg": 59.9, "origin_lon_deg": 10.7},
        "own_ship": {"north_m": 0.0, "east_m": 0.0, "course_deg": 0.0, "speed_mps": OWN_SPEED_MPS,
                     "cruise_speed_mps": OWN_SPEED_MPS, "length_m": 8.45, "beam_m": 2.71, "armed": True,
                     "mode": "AUTO", "waypoints": [{"north_m": 8000.0, "east_m": 0.0}]},
        "targets": targets,
    }


def to_toml(data: dict) -> str:
    """Minimal TOML writer for scenario mappings (tables, arrays of tables, inline waypoint lists)."""
    def val(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(float(v)) if isinstance(v, float) else str(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + " }"
        raise TypeError(type(v))

    out: list[str] = []
    for key, section in data.items():
        rows = section if isinstance(section, list) else [section]
        for row in rows:
            out.append(f"[[{key}]]" if isinstance(section, list) else f"[{key}]")
            out.extend(f"{k} = {val(v)}" for k, v in row.items())
            out.append("")
    return "\n".join(out)


# -------------------------------------------------------------------------------------------- relay
def relay_main(listen_port: int, upstream_port: int, log_path: str, max_wall_s: float) -> int:
    """The timestamping relay (own process): service (client) <-> relay <-> plant (tcpin)."""
    os.environ.setdefault("MAVLINK20", "1")
    chunks: list[tuple[float, int, bytes]] = []     # (perf_counter, 0 plant->service | 1 service->plant)

    async def amain() -> None:
        loop = asyncio.get_running_loop()
        stop = asyncio.Event()
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, stop.set)
        pairs: list[tuple[asyncio.Transport, asyncio.Transport | None]] = []

        class Up(asyncio.Protocol):
            def __init__(self, down: asyncio.Transport) -> None:
                self.down = down

            def data_received(self, data: bytes) -> None:
                t = time.perf_counter()
                self.down.write(data)
                chunks.append((t, 0, data))

            def connection_lost(self, exc) -> None:
                self.down.close()

        class Down(asyncio.Protocol):
            def connection_made(self, tr) -> None:
                self.tr, self.up, self.pending = tr, None, []
                loop.create_task(self.connect())

            async def connect(self) -> None:
                for _ in range(400):                 # the plant may still be starting: <= 20 s
                    try:
                        up_tr, _ = await loop.create_connection(lambda: Up(self.tr), "127.0.0.1", upstream_port)
                        break
                    except OSError:
                        await asyncio.sleep(0.05)
                else:
                    self.tr.close()
                    return
                self.up = up_tr
                pairs.append((self.tr, up_tr))
                for d in self.pending:
                    up_tr.write(d)
                self.pending = []

            def data_received(self, data: bytes) -> None:
                t = time.perf_counter()
                if self.up is not None:
                    self.up.write(data)
                else:
                    self.pending.append(data)
                chunks.append((t, 1, data))

            def connection_lost(self, exc) -> None:
                if self.up is not None:
                    self.up.close()

        server = await loop.create_server(Down, "127.0.0.1", listen_port)
        print("READY", flush=True)
        try:
            await asyncio.wait_for(stop.wait(), max_wall_s)
        except asyncio.TimeoutError:
            pass
        server.close()
        for a, b in pairs:
            a.close()
            if b is not None:
                b.close()

    asyncio.run(amain())
    from protocols.mavlink.codec import MavCodec

    codecs = [MavCodec(254, 1), MavCodec(254, 2)]
    counts: list[dict[str, int]] = [{}, {}]
    with open(log_path, "w", encoding="utf-8") as fh:
        for t, d, data in chunks:
            for m in codecs[d].feed(data):
                mt = m.get_type()
                counts[d][mt] = counts[d].get(mt, 0) + 1
                if d == 0 and mt in STAMPED:
                    fh.write(json.dumps({"t": t, "d": 0, "m": mt, "b": int(m.time_boot_ms)}) + "\n")
                elif d == 1 and mt == SETPOINT:
                    fh.write(json.dumps({"t": t, "d": 1, "m": mt, "b": int(m.time_boot_ms),
                                         "vx": m.vx, "vy": m.vy}) + "\n")
        fh.write(json.dumps({"counts": counts, "chunks": len(chunks)}) + "\n")
    return 0


# ---------------------------------------------------------------------------------------- one case
@dataclass
class Case:
    n_targets: int
    speedup: float
    measure_s: float
    seed: int
    zenoh: bool
    inproc: bool = False
    thread: bool = False             # decision.run_in_thread (the service's default is inline: False)
    result: dict = field(default_factory=dict)
