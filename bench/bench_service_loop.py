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
import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from protocols.netutil import free_port

from bench._loop_report import DOC_HEAD, NOTES_MARK, analyse, machine, render
from bench._loop_setup import DOCS, PY, ROOT, Case, clutter_scenario, relay_main, to_toml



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
