"""Real-time behaviour of the avoidance service: decision-cycle jitter, overruns, decide() time and the
wire latency GLOBAL_POSITION_INT -> SET_POSITION_TARGET_GLOBAL_INT, with 20 and 50 AIS targets.

Run: ``.venv/bin/python -m bench.bench_service_loop [--quick] [--write-docs]``
(``--quick``: 20 s of autopilot time per case instead of 60 s; ``--write-docs`` writes the tables and
the method to ``docs/bench_service_loop.md``; ``--targets 20,50 --speedups 1,10 --seed 7 --zenoh``).

Layout (three processes, loopback only, as on a boat where ArduPilot and the companion are separate)::

    plant (python -m sim, subprocess)  <-- TCP -->  relay (subprocess)  <-- TCP -->  service (this process)
    tcpin:127.0.0.1:P                               timestamps every chunk           ColavService, real
    NMEA !AIVDM over UDP -------------------------------------------------------->  decide(), Zenoh opt.

* The **plant** runs a seeded clutter scenario (``clutter_scenario``): the own ship on an AUTO leg due
  north at 5 m/s, ``n_threats`` vessels on collision courses (head-on, crossing from starboard / port,
  overtaken) whose CPAs fall at 25-36 s of a 60 s run, and background traffic around the own
  ship (600-4000 m) on courses that pass clear of the mission track (DCPA > 400 m).  All targets report
  AIS (class A 10 s, class B 30 s, phases staggered within the first 10 s) by NMEA over UDP and by
  AIS_VESSEL on MAVLink.  ``--speedup 1`` is real time; 10 is a sped-up autopilot clock.
* The **relay** (``--relay`` mode of this module, its own process so the service's event loop cannot
  delay its time stamps) forwards every TCP chunk at once and stamps it with ``time.perf_counter()``
  (CLOCK_MONOTONIC: comparable across processes on Linux); at the end it decodes the chunks with
  ``protocols.mavlink.codec.MavCodec`` and writes one JSON line per stamped message (plant->service:
  GLOBAL_POSITION_INT, ATTITUDE, SYSTEM_TIME with ``time_boot_ms``) and per setpoint
  (service->plant: SET_POSITION_TARGET_GLOBAL_INT with its ``time_boot_ms``, vx, vy).
* The **service** is the real ``service.app.ColavService`` (default config, 5 Hz cycle; decide() inline in
  the event loop, or on its worker thread with ``decision.run_in_thread``: ``--decide both`` runs each) with
  ``decide_fn`` = the real ``service.decision.decide`` wrapped to stamp ``perf_counter()`` on entry
  and exit (the only hook used; nothing in ``service/`` is changed).  Records go to a temp dir.

Measured per case:

* Cycle interval: consecutive decision records' ``t_s`` (autopilot time) and consecutive decide()
  entry stamps (wall time); jitter = interval - nominal (200 ms autopilot, 200 ms / speed-up wall).
  Median of the signed jitter, p99 and max of ``|jitter|``.
* Overruns: decide() ``compute_ms`` (from ``decisions.jsonl``) > the 200 ms period, and > the period
  in wall time (200 ms / speed-up); ``stats.busy_skips`` (a cycle came due while decide() still
  ran) and ``scheduler.stats.skipped`` (whole periods that passed without a cycle).
* Wire latency, in AVOID only.  Pairing: every decision that is made in AVOID is followed at once
  (same event-loop callback, ``Guidance._on_decision`` -> ``_emit_setpoint``) by one setpoint with the
  decision's course/speed.  A wire setpoint is *decision-caused* if it is the first setpoint the
  relay sees after that decide() returned (perf_counter of the wrapper exit), its vx/vy equal
  ``velocity_ned(decision course, speed)`` within 2 mm/s and it arrives within 0.5 s.  Its cause is
  the decision record's ``boot_ms`` (the stamp of the message that started the cycle): the
  *cause GPI* is the latest GLOBAL_POSITION_INT with ``time_boot_ms <= boot_ms`` (the position the
  cycle dead-reckoned from).  Every other setpoint on the wire is *streamed* (the guidance re-sends
  the last setpoint on stamped-message ticks when 250 ms of autopilot time passed without one):
  counted, not timed.  Figures: GPI->setpoint (the asked-for latency), trigger->setpoint (from the
  cycle's own trigger message, which may be ATTITUDE/SYSTEM_TIME), and its parts: GPI on the wire
  -> decide() entry, decide() wall time, decide() exit -> setpoint on the wire.
"""

from __future__ import annotations

import argparse
import asyncio
import bisect
import contextlib
import json
import math
import os
import platform
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from protocols.netutil import free_port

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


async def _wait_line(stream: asyncio.StreamReader, want: bytes, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    for _ in range(1000):
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        try:
            line = await asyncio.wait_for(stream.readline(), left)
        except asyncio.TimeoutError:
            return False
        if not line:
            return False
        if want in line:
            return True
    return False


async def _end_process(proc: asyncio.subprocess.Process, timeout_s: float) -> None:
    if proc.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(signal.SIGTERM)
    try:
        await asyncio.wait_for(proc.wait(), timeout_s)
    except asyncio.TimeoutError:
        with contextlib.suppress(ProcessLookupError):
            proc.kill()
        await asyncio.wait_for(proc.wait(), 5)


async def run_case(case: Case, workdir: Path) -> dict:
    """Plant + relay subprocesses, the service here; returns the raw material for the analysis."""
    from service.app import ColavService
    from service.config import load_config
    from service.decision import decide
    from sim.scenario import parse_scenario

    data = clutter_scenario(case.n_targets, case.seed, case.measure_s)
    scen = parse_scenario(data, f"clutter_{case.n_targets}")
    scen_path = workdir / "scenario.toml"
    scen_path.write_text(to_toml(data))
    plant_port, relay_port, nmea_port = free_port(), free_port(), free_port(socket.SOCK_DGRAM)
    relay_log = workdir / "relay.jsonl"
    summary_path = workdir / "plant_summary.json"
    wall_budget_s = case.measure_s / case.speedup * 2.0 + 40.0
    calls: list[tuple[float, float, int, float]] = []   # (entry, exit, n_targets, compute_s)

    def timed_decide(own, targets, settings):
        t0 = time.perf_counter()
        d = decide(own, targets, settings)
        calls.append((t0, time.perf_counter(), len(targets), d.compute_time_s))
        return d

    ov: dict = {
        "vessel": {"name": "bench", "length_m": scen.own_ship.length_m, "beam_m": scen.own_ship.beam_m},
        "mavlink": {"url": f"tcp:127.0.0.1:{relay_port}"},
        "ais": {"nmea_udp": f"127.0.0.1:{nmea_port}", "mavlink_ais": True},
        "zenoh": {"enabled": case.zenoh, "listen": [f"tcp/127.0.0.1:{free_port()}"] if case.zenoh else [],
                  "connect": [], "multicast_scouting": False, "gossip_scouting": False},
        "decision": {"safety_radius_m": scen.scenario.safety_radius_m * 1.2,
                     "max_speed_mps": max(scen.own_ship.cruise_speed_mps, 1.0),
                     **({"run_in_thread": True} if case.thread else {})},
        "records": {"dir": str(workdir), "log_level": "WARNING"},
    }
    cfg = load_config(None, **ov)
    # The service warms the kernels up with decision.warmup() only when decide_fn IS decide; our wrapper is
    # not, so do the same warm-up here (else the first threat cycle compiles kernels inline: ~100 ms).
    with contextlib.suppress(ImportError):
        from service.decision import warmup

        warmup()
    env = dict(os.environ, MAVLINK20="1", PYTHONPATH=str(ROOT))
    load_before = os.getloadavg()
    relay = await asyncio.create_subprocess_exec(
        PY, "-m", "bench.bench_service_loop", "--relay", f"{relay_port}:{plant_port}", "--relay-log",
        str(relay_log), "--relay-max-s", str(wall_budget_s + 30), cwd=ROOT, env=env,
        stdout=asyncio.subprocess.PIPE)
    plant = inproc = None
    stack = contextlib.AsyncExitStack()
    plant_err = open(workdir / "plant.stderr", "wb")
    svc = ColavService(cfg, decide_fn=timed_decide)
    handled: list[tuple[float, int]] = []      # (perf_counter, time_boot_ms) of each GPI the service handles
    on_message = svc.link._on_message           # instance-level hook, nothing in service/ changed

    def stamped_on_message(msg, now):
        if msg.get_type() == "GLOBAL_POSITION_INT":
            handled.append((time.perf_counter(), int(msg.time_boot_ms)))
        return on_message(msg, now)

    svc.link._on_message = stamped_on_message
    probe: list[tuple[float, float]] = []       # event-loop responsiveness: asyncio.sleep(2 ms) spans

    async def loop_probe() -> None:
        for _ in range(int(wall_budget_s / 0.002) + 1000):
            t0 = time.perf_counter()
            await asyncio.sleep(0.002)
            probe.append((t0, time.perf_counter()))

    probe_task = asyncio.create_task(loop_probe())
    task = asyncio.create_task(svc.run())
    try:
        if not await _wait_line(relay.stdout, b"READY", 20):
            raise RuntimeError("relay did not start")
        await asyncio.wait_for(svc.started.wait(), 60)
        n_warm = len(calls)
        if case.inproc:       # the lead's e2e layout: plant and service share this event loop
            from sim.runner import start_plant

            inproc = await stack.enter_async_context(start_plant(
                scen, speedup=case.speedup, mavlink=(f"tcpin:127.0.0.1:{plant_port}",),
                ais_udp=f"127.0.0.1:{nmea_port}", duration_s=case.measure_s * 3 + 60, seed=case.seed))
        else:
            plant = await asyncio.create_subprocess_exec(
                PY, "-m", "sim", "--scenario", str(scen_path), "--speedup", str(case.speedup),
                "--mavlink", f"tcpin:127.0.0.1:{plant_port}", "--ais-udp", f"127.0.0.1:{nmea_port}",
                "--summary", str(summary_path), "--duration", str(case.measure_s * 3 + 60),
                "--seed", str(case.seed), cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=plant_err)
        w0 = time.monotonic()
        for _ in range(int(wall_budget_s / 0.02)):
            if svc.clock.now_s is not None and svc.clock.now_s >= case.measure_s:
                break
            if (plant is not None and plant.returncode is not None) or task.done() \
                    or (inproc is not None and inproc.done.is_set()):
                break
            await asyncio.sleep(0.02)
        wall_run_s = time.monotonic() - w0
        ap_s = svc.clock.now_s or 0.0
    finally:
        probe_task.cancel()
        svc.request_stop()
        with contextlib.suppress(asyncio.TimeoutError, Exception):
            await asyncio.wait_for(asyncio.shield(task), 20)
        if not task.done():
            task.cancel()
        if plant is not None:
            await _end_process(plant, 15)
        await stack.aclose()
        await _end_process(relay, 30)
        plant_err.close()
    if plant is not None and plant.returncode not in (0, -signal.SIGTERM):
        err = (workdir / "plant.stderr").read_text(errors="replace")[-2000:]
        raise RuntimeError(f"the plant exited with {plant.returncode}:\n{err}")
    load_after = os.getloadavg()
    records = [json.loads(x) for x in (workdir / "decisions.jsonl").read_text().splitlines() if x.strip()]
    wire = [json.loads(x) for x in relay_log.read_text().splitlines() if x.strip()]
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    if inproc is not None:
        summary = inproc.summary or {}
    return {"records": records, "calls": calls[n_warm:], "wire": wire, "handled": handled, "probe": probe, "summary": summary,
            "stats": dict(vars(svc.stats)), "sched": dict(vars(svc.scheduler.stats)),
            "clock_rate": svc.clock.rate, "wall_run_s": wall_run_s, "ap_s": ap_s,
            "load_before": load_before, "load_after": load_after,
            "guidance": {"engagements": svc.guidance.stats.engagements, "resumes": svc.guidance.stats.resumes}}


# ----------------------------------------------------------------------------------------- analysis
def pct(xs: list[float], q: float) -> float:
    if not xs:
        return math.nan
    return float(np.percentile(np.asarray(xs, dtype=float), q))


def med(xs: list[float]) -> float:
    return float(statistics.median(xs)) if xs else math.nan


def analyse(case: Case, raw: dict) -> dict:
    from service.link import velocity_ned

    recs, calls = raw["records"], raw["calls"]
    # align the wrapper's calls with the records: one record per successful decide(), in order
    n = min(len(recs), len(calls))
    aligned = sum(1 for r, c in zip(recs, calls) if abs(r["decision"]["compute_ms"] - c[3] * 1000.0) < 1e-6)
    ap_t = [r["t_s"] for r in recs]
    d_ap_ms = [(b - a) * 1000.0 for a, b in zip(ap_t, ap_t[1:])]
    nominal_wall_ms = PERIOD_S * 1000.0 / case.speedup
    entry = [c[0] for c in calls[:n]]
    d_wall_ms = [(b - a) * 1000.0 for a, b in zip(entry, entry[1:])]
    jit_ap = [d - PERIOD_S * 1000.0 for d in d_ap_ms]
    jit_wall = [d - nominal_wall_ms for d in d_wall_ms]
    compute_ms = [r["decision"]["compute_ms"] for r in recs]
    wrap_ms = [(c[1] - c[0]) * 1000.0 for c in calls[:n]]
    ntg = [len(r["targets"]) for r in recs]
    full = [r["decision"]["compute_ms"] for r in recs if len(r["targets"]) >= 0.9 * case.n_targets]
    cmp_avoid = [r["decision"]["compute_ms"] for r in recs if r["decision"]["action"] in ("avoid", "emergency")]
    cmp_quiet = [r["decision"]["compute_ms"] for r in recs if r["decision"]["action"] not in ("avoid", "emergency")]
    states: dict[str, int] = {}
    for r in recs:
        states[r["state"]] = states.get(r["state"], 0) + 1

    # --- wire latency
    gpi_b: list[int] = []
    gpi_t: list[float] = []
    first_stamp: dict[int, float] = {}
    sps: list[dict] = []
    counts = None
    for w in raw["wire"]:
        if "counts" in w:
            counts = w
            continue
        if w["d"] == 0:
            first_stamp.setdefault(w["b"], w["t"])
            if w["m"] == "GLOBAL_POSITION_INT" and (not gpi_b or w["b"] > gpi_b[-1]):
                gpi_b.append(w["b"])
                gpi_t.append(w["t"])
        else:
            sps.append(w)
    sp_t = [s["t"] for s in sps]
    used: set[int] = set()
    newer = 0            # paired setpoints stamped later than their cycle's trigger (input read during decide)
    lat_gpi, lat_trig, lat_in, lat_out, lat_dec, lat_fresh = [], [], [], [], [], []
    for r, c in zip(recs[:n], calls[:n]):
        i = bisect.bisect_left(sp_t, c[1])
        if i >= len(sps) or i in used:
            continue
        s = sps[i]
        if s["t"] - c[1] > 0.5:
            continue
        vx, vy = velocity_ned(math.radians(r["decision"]["course_deg"]), r["decision"]["speed_mps"])
        if abs(s["vx"] - vx) > 2e-3 or abs(s["vy"] - vy) > 2e-3 or s["b"] < r["boot_ms"]:
            continue
        j = bisect.bisect_right(gpi_b, r["boot_ms"]) - 1
        if j < 0:
            continue
        used.add(i)
        newer += s["b"] > r["boot_ms"]
        tg = gpi_t[j]
        lat_gpi.append((s["t"] - tg) * 1000.0)
        if r["boot_ms"] in first_stamp:
            lat_trig.append((s["t"] - first_stamp[r["boot_ms"]]) * 1000.0)
        if s["b"] in first_stamp:
            lat_fresh.append((s["t"] - first_stamp[s["b"]]) * 1000.0)
        lat_in.append((c[0] - tg) * 1000.0)
        lat_dec.append((c[1] - c[0]) * 1000.0)
        lat_out.append((s["t"] - c[1]) * 1000.0)
    # input lag: GPI read by the relay -> GPI handled by the service (split: decide() running or not)
    gpi_wire = dict(zip(gpi_b, gpi_t))
    busy = sorted((c[0], c[1]) for c in calls)
    starts = [b[0] for b in busy]
    lag_idle, lag_busy = [], []
    for th, b in raw.get("handled", []):
        tw = gpi_wire.get(b)
        if tw is None:
            continue
        k = bisect.bisect_right(starts, tw) - 1
        during = k >= 0 and busy[k][0] <= tw < busy[k][1]
        (lag_busy if during else lag_idle).append((th - tw) * 1000.0)
    # event-loop responsiveness: overshoot of asyncio.sleep(2 ms), by whether decide() was running at its end
    ov_idle, ov_busy = [], []
    t_first, t_last = (calls[0][0], calls[-1][1]) if calls else (0.0, 0.0)
    for a, b in raw.get("probe", []):
        if not (t_first <= a <= t_last):
            continue
        k = bisect.bisect_right(starts, b) - 1
        during = k >= 0 and busy[k][0] <= b < busy[k][1] + 1e-4
        (ov_busy if during else ov_idle).append((b - a - 0.002) * 1000.0)
    summ = raw["summary"]
    runner = summ.get("runner", {}) if isinstance(summ, dict) else {}
    # ground truth, restricted to the measured window (the plant runs on briefly after the service stops)
    t_end_s = recs[-1]["boot_ms"] / 1000.0 if recs else 0.0
    in_window = [t for t in (summ.get("targets", []) if isinstance(summ, dict) else [])
                 if t.get("min_separation_m") is not None and (t.get("t_min_separation_s") or 0.0) <= t_end_s]
    min_sep = min((t["min_separation_m"] for t in in_window), default=math.nan)
    st = raw["stats"]
    return {
        "n": case.n_targets, "x": case.speedup, "zenoh": case.zenoh, "inproc": case.inproc, "thread": case.thread, "cycles": len(recs), "aligned": aligned,
        "ap_s": raw["ap_s"], "wall_s": raw["wall_run_s"], "clock_rate": raw["clock_rate"],
        "ntg_min": min(ntg, default=0), "ntg_med": med(ntg), "ntg_max": max(ntg, default=0),
        "states": states,
        "jit_ap_med": med(jit_ap), "jit_ap_p99": pct([abs(x) for x in jit_ap], 99),
        "jit_ap_max": max((abs(x) for x in jit_ap), default=math.nan),
        "ivl_ap_max": max(d_ap_ms, default=math.nan),
        "jit_wall_med": med(jit_wall), "jit_wall_p99": pct([abs(x) for x in jit_wall], 99),
        "jit_wall_max": max((abs(x) for x in jit_wall), default=math.nan), "nominal_wall_ms": nominal_wall_ms,
        "late_ap": sum(1 for d in d_ap_ms if d > 1.5 * PERIOD_S * 1000.0),
        "cmp_med": med(compute_ms), "cmp_p99": pct(compute_ms, 99), "cmp_max": max(compute_ms, default=math.nan),
        "cmp_full_med": med(full), "cmp_full_p99": pct(full, 99),
        "cmp_avoid_med": med(cmp_avoid), "n_avoid": len(cmp_avoid), "cmp_quiet_med": med(cmp_quiet),
        "n_quiet": len(cmp_quiet),
        "wrap_med": med(wrap_ms), "wrap_p99": pct(wrap_ms, 99),
        "over_period": sum(1 for x in compute_ms if x > PERIOD_S * 1000.0),
        "over_wall": sum(1 for x in wrap_ms if x > nominal_wall_ms),
        "busy_skips": st.get("busy_skips", 0), "sched_skipped": raw["sched"].get("skipped", 0),
        "decide_errors": st.get("decide_errors", 0), "setpoints_sent": st.get("setpoints", 0),
        "sp_wire": len(sps), "sp_paired": len(lat_gpi), "sp_streamed": len(sps) - len(lat_gpi), "sp_newer": newer,
        "lat_gpi_med": med(lat_gpi), "lat_gpi_p99": pct(lat_gpi, 99), "lat_gpi_max": max(lat_gpi, default=math.nan),
        "lat_trig_med": med(lat_trig), "lat_trig_p99": pct(lat_trig, 99),
        "lat_fresh_med": med(lat_fresh), "lat_fresh_p99": pct(lat_fresh, 99),
        "lat_in_med": med(lat_in), "lat_in_p99": pct(lat_in, 99),
        "lat_dec_med": med(lat_dec), "lat_dec_p99": pct(lat_dec, 99),
        "lat_out_med": med(lat_out), "lat_out_p99": pct(lat_out, 99),
        "lag_idle_med": med(lag_idle), "lag_idle_p99": pct(lag_idle, 99), "n_lag_idle": len(lag_idle),
        "lag_busy_med": med(lag_busy), "lag_busy_p99": pct(lag_busy, 99), "lag_busy_max": max(lag_busy, default=math.nan),
        "n_lag_busy": len(lag_busy),
        "ov_idle_med": med(ov_idle), "ov_idle_p99": pct(ov_idle, 99), "ov_idle_max": max(ov_idle, default=math.nan),
        "ov_busy_n": len(ov_busy), "ov_idle_n": len(ov_idle),
        "plant_rtf": (runner.get("sim_s", 0) / runner["wall_s"]) if runner.get("wall_s") else math.nan,
        "plant_overruns": runner.get("overruns"), "min_sep_m": min_sep,
        "engagements": raw["guidance"]["engagements"], "resumes": raw["guidance"]["resumes"],
        "load_before": raw["load_before"], "load_after": raw["load_after"],
        "wire_counts": counts,
    }


# --------------------------------------------------------------------------------------------- report
def _f(x: Any, nd: int = 1) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return "nan" if math.isnan(x) else f"{x:.{nd}f}"
    return str(x)


def table(headers: list[str], rows: list[list[Any]]) -> str:
    cells = [[_f(c) for c in r] for r in rows]
    w = [max(len(h), *(len(r[i]) for r in cells)) for i, h in enumerate(headers)]
    line = "| " + " | ".join(h.ljust(w[i]) for i, h in enumerate(headers)) + " |"
    sep = "|" + "|".join("-" * (x + 2) for x in w) + "|"
    body = ["| " + " | ".join(c.rjust(w[i]) for i, c in enumerate(r)) + " |" for r in cells]
    return "\n".join([line, sep, *body])


def machine() -> dict:
    cpu = "?"
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    git = "?"
    with contextlib.suppress(Exception):
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "service", "sim", "protocols"], cwd=ROOT,
                               capture_output=True, text=True, timeout=10).stdout.split("\n")
        dirty = [ln[3:] for ln in dirty if ln.strip()]
        git = head + (f" + uncommitted changes in {', '.join(dirty)}" if dirty else " (service/sim/protocols clean)")
    return {"nproc": os.cpu_count(), "cpu": cpu, "python": platform.python_version(),
            "kernel": platform.release(), "load": os.getloadavg(), "git": git}


def render(results: list[dict], mach: dict, args: argparse.Namespace) -> str:
    def case(r: dict) -> str:
        return (f"{r['n']} @ {r['x']:g}x " + ("thread" if r["thread"] else "inline") + (" +zenoh" if r["zenoh"] else "")
                + (" inproc" if r["inproc"] else ""))

    t1 = table(["case", "cycles", "ap s", "wall s", "targets min/med/max", "transit/avoid/other %",
                "engage/resume", "min sep m", "plant RTF", "load 1m before/after"],
               [[case(r), r["cycles"], r["ap_s"], r["wall_s"], f"{r['ntg_min']}/{r['ntg_med']:g}/{r['ntg_max']}",
                 "/".join(f"{100.0 * v / max(1, r['cycles']):.0f}" for v in (
                     r["states"].get("TRANSIT", r["states"].get("transit", 0)),
                     r["states"].get("AVOID", r["states"].get("avoid", 0)),
                     r["cycles"] - r["states"].get("TRANSIT", r["states"].get("transit", 0))
                     - r["states"].get("AVOID", r["states"].get("avoid", 0)))),
                 f"{r['engagements']}/{r['resumes']}", r["min_sep_m"], r["plant_rtf"],
                 f"{r['load_before'][0]:.2f}/{r['load_after'][0]:.2f}"] for r in results])
    t2 = table(["case", "ap jitter med ms", "ap |jit| p99", "ap |jit| max", "ap ivl > 300 ms",
                "wall nominal ms", "wall jitter med", "wall |jit| p99", "wall |jit| max"],
               [[case(r), r["jit_ap_med"], r["jit_ap_p99"], r["jit_ap_max"], r["late_ap"], r["nominal_wall_ms"],
                 r["jit_wall_med"], r["jit_wall_p99"], r["jit_wall_max"]] for r in results])
    t3 = table(["case", "compute med ms", "p99", "max", "full-picture med/p99",
                "med action avoid (n) / other (n)", "wrapper wall med/p99",
                "> 200 ms", "> wall period", "busy_skips", "sched skipped", "decide errors"],
               [[case(r), r["cmp_med"], r["cmp_p99"], r["cmp_max"], f"{_f(r['cmp_full_med'])}/{_f(r['cmp_full_p99'])}",
                 f"{_f(r['cmp_avoid_med'])} ({r['n_avoid']}) / {_f(r['cmp_quiet_med'])} ({r['n_quiet']})",
                 f"{_f(r['wrap_med'])}/{_f(r['wrap_p99'])}", r["over_period"], r["over_wall"], r["busy_skips"],
                 r["sched_skipped"], r["decide_errors"]] for r in results])
    t4 = table(["case", "setpoints wire (paired/streamed)", "GPI->SP med ms", "p99", "max",
                "trigger->SP med/p99", "GPI->decide in med/p99", "decide med/p99", "decide out->SP med/p99",
                "freshest stamp->SP med/p99"],
               [[case(r), f"{r['sp_wire']} ({r['sp_paired']}/{r['sp_streamed']})", r["lat_gpi_med"], r["lat_gpi_p99"],
                 r["lat_gpi_max"], f"{_f(r['lat_trig_med'])}/{_f(r['lat_trig_p99'])}",
                 f"{_f(r['lat_in_med'])}/{_f(r['lat_in_p99'])}", f"{_f(r['lat_dec_med'])}/{_f(r['lat_dec_p99'])}",
                 f"{_f(r['lat_out_med'], 2)}/{_f(r['lat_out_p99'], 2)}",
                 f"{_f(r['lat_fresh_med'])}/{_f(r['lat_fresh_p99'])}"] for r in results])
    t5 = table(["case", "GPI relay->handled, decide idle: med ms", "p99", "n", "during decide(): med ms", "p99",
                "max", "n", "sleep(2ms) overshoot med/p99/max ms", "probe wake-ups during decide / outside"],
               [[case(r), r["lag_idle_med"], r["lag_idle_p99"], r["n_lag_idle"], r["lag_busy_med"], r["lag_busy_p99"],
                 r["lag_busy_max"], r["n_lag_busy"],
                 f"{_f(r['ov_idle_med'], 2)}/{_f(r['ov_idle_p99'])}/{_f(r['ov_idle_max'])}",
                 f"{r['ov_busy_n']} / {r['ov_idle_n']}"] for r in results])
    head = (f"Machine: {mach['nproc']} CPUs ({mach['cpu']}), Python {mach['python']}, Linux {mach['kernel']}, "
            f"load average at start {mach['load'][0]:.2f} / {mach['load'][1]:.2f} / {mach['load'][2]:.2f} "
            f"(other jobs share the machine).\nCode: git {mach['git']}.\n"
            f"Run: seed {args.seed}, {args.measure_s:g} s of autopilot time per case, decision.rate_hz = 5 "
            f"(period 200 ms), setpoint_rate_hz = 4, Zenoh {'on' if args.zenoh else 'off'}, plant "
            f"{'in the service process (--inproc)' if args.inproc else 'in its own process'}.")
    return "\n\n".join([head, "Table 1 - runs", t1, "Table 2 - decision-cycle interval jitter (interval - nominal)", t2,
                        "Table 3 - decide() time and overruns", t3,
                        "Table 4 - wire latency GLOBAL_POSITION_INT (plant) -> SET_POSITION_TARGET_GLOBAL_INT "
                        "(at the plant), decision-caused setpoints in AVOID", t4,
                        "Table 5 - input lag: GLOBAL_POSITION_INT read by the relay -> handled by the service "
                        "(AutopilotLink's on_message) while decide() runs (inline: on the event loop; thread: on its worker) "
                        "or not; event-loop probe = a task doing asyncio.sleep(2 ms) in the service's loop", t5])


DOC_HEAD = """# Service loop benchmark: cycle jitter, overruns, decide() time, wire latency

`python -m bench.bench_service_loop [--quick] [--write-docs]` (this file is written by `--write-docs`).

The plant (`python -m sim`, its own process), a timestamping TCP relay (its own process) and the real
`ColavService` (default config, 5 Hz decision cycle; `decide_fn` is the real `decide()` wrapped with
`perf_counter()` stamps) run over loopback with a seeded clutter scenario: the own ship on an AUTO leg
at 5 m/s, 4 (20 targets) or 6 (50 targets) vessels on collision courses (0-20 m miss) with CPAs at
25-36 s of the 60 s run, the rest background traffic 600-4000 m away passing clear.  AIS by NMEA/UDP and AIS_VESSEL.
See the module docstring of `bench/bench_service_loop.py` for the full method; in short:

* jitter = interval between consecutive decision cycles - nominal (200 ms of autopilot time;
  200 ms / speed-up of wall time); autopilot time from the records' `t_s`, wall time from the decide()
  entry stamps.  Medians are signed, p99/max are of |jitter|.
* overruns: `compute_ms` > 200 ms, wrapper wall time > the wall period, `stats.busy_skips`,
  `scheduler.stats.skipped` (whole periods without a cycle).
* `inline` = `decision.run_in_thread = false` (the service's default since 786ab9d: decide() runs in the
  event loop), `thread` = `true` (decide() on a worker thread); `inproc` = the plant in the service's
  process and event loop (the tests/e2e layout) instead of its own process; `+zenoh` = publishing on.
* latency (AVOID only): a wire setpoint is decision-caused if it is the first the relay sees after a
  decide() returned, carries that decision's vx/vy (2 mm/s) and arrives within 0.5 s; its cause is the
  latest GLOBAL_POSITION_INT with `time_boot_ms` <= the cycle's trigger stamp (the record's `boot_ms`).
  All other setpoints are the guidance's 4 Hz re-sends on ticks ("streamed"): counted, not timed.
  "freshest stamp" = from the stamped message whose `time_boot_ms` the setpoint itself carries (the
  last one the service had read when it sent).
* input lag (Table 5): each GLOBAL_POSITION_INT from the relay's stamp to the service's link handler
  (an instance-level hook on `AutopilotLink._on_message`), split by whether a decide() was running
  when it reached the relay; plus a probe task in the service's loop (asyncio.sleep(2 ms) overshoot,
  and how often it woke up while a decide() was running: 0 = the loop was blocked).

"""


NOTES_MARK = "## Notes"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="20 s of autopilot time per case (default 60 s)")
    p.add_argument("--write-docs", action="store_true", help=f"write {DOCS.relative_to(ROOT)}")
    p.add_argument("--targets", default="20,50")
    p.add_argument("--speedups", default="1,10")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--zenoh", action="store_true", help="Zenoh publishing on (tcp/127.0.0.1 listen, no peers)")
    p.add_argument("--inproc", action="store_true",
                   help="run the plant in this process and event loop (as tests/e2e does) instead of a subprocess")
    p.add_argument("--extra", action="store_true",
                   help="also run the largest target count in-process at 10x/25x, split at 25x, and with Zenoh on")
    p.add_argument("--decide", choices=("inline", "thread", "both"), default="both",
                   help="decision.run_in_thread false (the service default: decide() inline in the event loop), "
                        "true (worker thread), or both (default)")
    p.add_argument("--measure-s", type=float, default=None)
    p.add_argument("--write-scenarios", action="store_true",
                   help="only write config/scenarios/clutter_<N>.toml (the generated scenarios) and exit")
    p.add_argument("--json", metavar="FILE", help="dump the per-case figures as JSON")
    p.add_argument("--relay", help=argparse.SUPPRESS)
    p.add_argument("--relay-log", help=argparse.SUPPRESS)
    p.add_argument("--relay-max-s", type=float, default=300.0, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.relay:
        lp, up = (int(x) for x in args.relay.split(":"))
        return relay_main(lp, up, args.relay_log, args.relay_max_s)
    os.environ.setdefault("MAVLINK20", "1")
    import logging

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("usv_colav").setLevel(logging.WARNING)
    args.measure_s = args.measure_s or (20.0 if args.quick else 60.0)
    targets = [int(x) for x in args.targets.split(",")]
    speedups = [float(x) for x in args.speedups.split(",")]
    if args.write_scenarios:
        for n in targets:
            path = ROOT / "config" / "scenarios" / f"clutter_{n}.toml"
            d = clutter_scenario(n, args.seed, 60.0)
            d["scenario"]["duration_s"] = 120.0
            path.write_text(f"# Generated by `python -m bench.bench_service_loop --write-scenarios` (seed {args.seed},"
                            f" threats' CPAs for a 60 s run).\n" + to_toml(d))
            print(f"wrote {path}")
        return 0
    mach = machine()
    print(f"machine: nproc={mach['nproc']} cpu={mach['cpu']} load={mach['load']}", flush=True)
    modes = {"inline": [False], "thread": [True], "both": [False, True]}[args.decide]
    cases = [Case(n, x, args.measure_s, args.seed, args.zenoh, args.inproc, th)
             for n in targets for x in speedups for th in modes]
    if args.extra:          # supplementary rows: the e2e layout, the e2e speed-up, Zenoh publishing on
        n = max(targets)
        cases += [Case(n, 10.0, args.measure_s, args.seed, False, True, False),
                  Case(n, 25.0, args.measure_s, args.seed, False, False, False),
                  Case(n, 25.0, args.measure_s, args.seed, False, False, True),
                  Case(n, 25.0, args.measure_s, args.seed, False, True, False),
                  Case(n, 10.0, args.measure_s, args.seed, True, False, False)]
    results = []
    for case in cases:
        n, x = case.n_targets, case.speedup
        with tempfile.TemporaryDirectory(prefix=f"bench_loop_{n}_{x:g}_") as td:
            t0 = time.monotonic()
            raw = asyncio.run(run_case(case, Path(td)))
            r = analyse(case, raw)
        results.append(r)
        print(f"  {n} targets @ {x:g}x {'thread' if case.thread else 'inline'}{' zenoh' if case.zenoh else ''}"
              f"{' inproc' if case.inproc else ''}: "
              f"{r['cycles']} cycles, {r['sp_paired']} paired setpoints, compute med {r['cmp_med']:.1f} ms, "
              f"busy_skips {r['busy_skips']} ({time.monotonic() - t0:.0f} s wall)", flush=True)
    text = render(results, mach, args)
    print()
    print(text)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=str))
    if args.write_docs:
        notes = ""
        if DOCS.exists():          # hand-written notes after NOTES_MARK survive a re-run
            old = DOCS.read_text()
            if NOTES_MARK in old:
                notes = old[old.index(NOTES_MARK):]
        DOCS.write_text(DOC_HEAD + text + "\n\n" + (notes or NOTES_MARK + "\n"))
        print(f"\nwrote {DOCS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
