"""The main job: the whole loop on loopback, sped up, with the paper's Table 3 scenario.

    make demo                      # or: .venv/bin/python tools/demo.py [--scenario FILE] [--speedup X]

What it does (nothing here imports ``service`` or ``sim``: they run as two processes that meet only over
MAVLink, NMEA and Zenoh, exactly as on a boat):

1. picks free loopback ports for MAVLink (TCP), AIS NMEA (UDP) and Zenoh (TCP);
2. starts the SITL plant ``usv-colav-sim`` with the scenario, sped up, announcing AIS traffic; like
   ArduPilot SITL it holds its clock until the service connects;
3. starts the avoidance service ``usv-colav run`` with the shipped config and those endpoints
   (environment overrides ``USV_COLAV__SECTION__KEY``), Zenoh listening on 127.0.0.1 only, scouting off,
   the own hull from the scenario's own ship and a safety radius 20 % above the scenario's collision
   radius (``--radius-factor``), as ``campaign.lockstep.lockstep_config`` does;
4. subscribes to ``usv/<vessel>/colav/**`` over Zenoh from this process and validates every decision
   against the published JSON Schema;
5. when the scenario ends, stops the service (SIGINT: bounded hand-back) and runs
   ``usv-colav report RUN_DIR``, which prints the summary table and writes the plots.
"""

from __future__ import annotations

import argparse
import asyncio
import datetime as _dt
import json
import os
import signal
import socket
import sys
import threading
import time
from collections import Counter
from pathlib import Path

from protocols.netutil import free_port

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent


class ZenohWatcher:
    """Counts and validates what the service publishes (a subscriber in 'any language' would do this)."""

    def __init__(self, endpoint: str, key: str, schema_dir: Path) -> None:
        import zenoh

        from protocols.zenoh_cfg import make_config

        self._zenoh = zenoh
        self.counts: Counter[str] = Counter()
        self.invalid: Counter[str] = Counter()
        self.first_error: str | None = None
        self.decision_seqs: list[int] = []       # in arrival order
        self.last_rx_s = time.monotonic()        # when the last sample was handled
        self._lock = threading.Lock()
        self._validators = {}
        try:
            import jsonschema

            for leaf, name in (("decision", "decision"), ("status", "status"), ("tracks", "track_table")):
                p = schema_dir / f"{name}.schema.json"
                if p.is_file():
                    self._validators[leaf] = jsonschema.Draft202012Validator(json.loads(p.read_text()))
        except ImportError:
            pass
        self.session = zenoh.open(make_config(mode="peer", connect=[endpoint], listen=[]))
        self.sub = self.session.declare_subscriber(key, self._on_sample)

    def _on_sample(self, sample) -> None:
        leaf = str(sample.key_expr).rsplit("/", 1)[-1]
        with self._lock:
            self.last_rx_s = time.monotonic()
            self.counts[leaf] += 1
            try:
                doc = json.loads(sample.payload.to_bytes())
                if leaf == "decision":
                    self.decision_seqs.append(int(doc["seq"]))
                v = self._validators.get(leaf)
                if v is not None:
                    v.validate(doc)
            except Exception as exc:  # schema violation or bad JSON
                self.invalid[leaf] += 1
                self.first_error = self.first_error or f"{leaf}: {exc}"[:300]

    async def settle(self, last_seq: int | None, quiet_s: float = 1.0, timeout_s: float = 5.0) -> None:
        """Wait until the subscriber has handled decision ``last_seq`` (the service's last), or nothing
        arrived for ``quiet_s``, at most ``timeout_s``: the samples still queued for this callback
        (each one validated against its schema) when the service says it stopped are counted too."""
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            with self._lock:
                done = last_seq is not None and last_seq in self.decision_seqs[-50:]
                quiet = time.monotonic() - self.last_rx_s >= quiet_s
            if done or quiet:
                return
            await asyncio.sleep(0.05)

    def seq_report(self, published: int | None = None) -> tuple[int, int, int, int, list[tuple[int, int]]]:
        """(first seq, last seq, received, lost after the first, gaps as (after seq, missing n)).
        ``published``: the service's own count of decisions (seq 0 .. published - 1, from its
        ``event=stopped`` line); the ones after the last received are lost too (a gap at the end)."""
        with self._lock:
            seqs = sorted(set(self.decision_seqs))
        return seq_report(seqs, published)

    def close(self) -> None:
        try:
            self.sub.undeclare()
        finally:
            self.session.close()


def seq_report(seqs: list[int], published: int | None = None) -> tuple[int, int, int, int, list[tuple[int, int]]]:
    """``ZenohWatcher.seq_report`` on sorted unique ``seqs``."""
    if not seqs:
        return (-1, -1, 0, 0, [])
    gaps = [(a, b - a - 1) for a, b in zip(seqs, seqs[1:]) if b - a > 1]
    if published is not None and published - 1 > seqs[-1]:
        gaps.append((seqs[-1], published - 1 - seqs[-1]))
    return (seqs[0], seqs[-1], len(seqs), sum(n for _, n in gaps), gaps)


def service_cycle(log_text: str) -> dict[str, str] | None:
    """The service's ``event=stopped`` summary as key -> value (cycles, decisions, skipped_periods, busy,
    autopilot_s, rate, ...), or None if it never logged one."""
    lines = [ln for ln in log_text.splitlines() if "event=stopped " in ln]
    if not lines:
        return None
    return dict(kv.split("=", 1) for kv in lines[-1].split("event=stopped ", 1)[1].split() if "=" in kv)

async def _pump(stream, prefix: str, sink) -> None:
    while True:
        line = await stream.readline()
        if not line:
            return
        sink.write(line.decode(errors="replace"))


async def _echo_compiling(log_path: Path, t0: float) -> None:
    """Say on the console what a cold start spends its time on (the service logs to a file)."""
    seen = set()
    while True:
        await asyncio.sleep(0.25)
        try:
            text = log_path.read_text(errors="replace")
        except OSError:
            continue
        for event, fmt in (("event=warm_up_compiling", "demo: the service is compiling its decision kernels "
                            "once for this machine (~8-40 s on 2 cores; cached afterwards) ..."),
                           ("event=warm_up ", "demo: decision kernels ready ({:.1f} s after start)"),
                           ("event=started", "demo: service started ({:.1f} s)")):
            if event in text and event not in seen:
                seen.add(event)
                print(fmt.format(time.monotonic() - t0), flush=True)
        if "event=started" in seen:
            return


async def _start_report(run_dir: Path):
    """``usv-colav report RUN_DIR --wait``: it imports matplotlib (1-2 s) now and reads the run when its
    stdin closes (the demo closes it once the service has stopped)."""
    return await asyncio.create_subprocess_exec(str(BIN / "usv-colav"), "report", str(run_dir), "--wait",
                                                stdin=asyncio.subprocess.PIPE, cwd=ROOT)


PLANT_DONE = "plant stopped at t="     # usv-colav-sim's last line, after the summary is written
SERVICE_DONE = "event=stopped "        # usv-colav run's last line, after decisions.jsonl is closed


async def _until_logged(proc, log_path: Path, needle: str, timeout_s: float) -> bool:
    """Until ``proc`` writes ``needle`` to its log (polled every 50 ms) or exits; False on timeout."""
    deadline = time.monotonic() + timeout_s
    pos, seen = 0, ""
    while proc.returncode is None:
        try:
            with open(log_path, "rb") as fh:
                fh.seek(pos)
                chunk = fh.read()
        except OSError:
            chunk = b""
        pos += len(chunk)
        seen = seen[-len(needle):] + chunk.decode(errors="replace")
        if needle in seen:
            return True
        if time.monotonic() >= deadline:
            return False
        try:
            await asyncio.wait_for(proc.wait(), 0.05)
        except asyncio.TimeoutError:
            pass
    return True


async def _reap(proc, timeout_s: float) -> None:
    """Wait up to ``timeout_s`` for ``proc`` to exit, then kill it."""
    if proc is None or proc.returncode is not None:
        return
    try:
        await asyncio.wait_for(proc.wait(), timeout_s)
    except asyncio.TimeoutError:
        proc.kill()
        await proc.wait()


def _port_open(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=0.2):
            return True
    except OSError:
        return False


def _scenario_path(arg: str) -> Path | None:
    """A scenario file, or a bare name looked up in config/scenarios/ (as usv-colav-sim does)."""
    for p in (Path(arg), ROOT / "config/scenarios" / arg, ROOT / "config/scenarios" / f"{arg}.toml"):
        if p.is_file():
            return p
    return None


async def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default=str(ROOT / "config/scenarios/table3.toml"))
    ap.add_argument("--config", default=str(ROOT / "config/usv-colav.toml"),
                    help="service configuration; the demo sets in it the safety radius (--radius-factor) and "
                    "the own hull (the scenario's own ship, where it gives one), as the campaign does")
    ap.add_argument("--radius-factor", type=float, default=1.2,
                    help="the service's decision.safety_radius_m = this x the scenario's collision radius "
                    "(default 1.2: a 20 %% margin); 0 keeps the configuration's")
    ap.add_argument("--speedup", type=float, default=20.0)
    ap.add_argument("--run-dir", default=None, help="default runs/demo-<UTC time>")
    ap.add_argument("--timeout-s", type=float, default=600.0, help="wall-time bound on the whole demo")
    args = ap.parse_args(argv)
    scenario = _scenario_path(args.scenario)
    if scenario is None:
        names = ", ".join(sorted(p.stem for p in (ROOT / "config/scenarios").glob("*.toml")))
        print(f"demo: no scenario {args.scenario!r} (a TOML file, or one of: {names})", file=sys.stderr)
        return 2
    args.scenario = str(scenario)

    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    run_dir = Path(args.run_dir or ROOT / "runs" / f"demo-{stamp}").resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    mav_port, ais_port, zenoh_port = (free_port(socket.SOCK_STREAM), free_port(socket.SOCK_DGRAM),
                                      free_port(socket.SOCK_STREAM))
    zenoh_ep = f"tcp/127.0.0.1:{zenoh_port}"
    print(f"demo: run dir {run_dir}")
    print(f"demo: MAVLink tcp 127.0.0.1:{mav_port}, AIS NMEA udp 127.0.0.1:{ais_port}, Zenoh {zenoh_ep}")

    import tomllib

    with open(args.scenario, "rb") as fh:
        sc = tomllib.load(fh)
    env = dict(os.environ)
    # the service describes the plant's boat (as campaign.lockstep.lockstep_config does): its hull, where
    # the scenario gives one, and a safety radius with a margin over the plant's collision radius
    own = sc.get("own_ship", {})
    hull = {k: float(own[k]) for k in ("length_m", "beam_m") if k in own}
    for k, v in hull.items():
        env[f"USV_COLAV__VESSEL__{k.upper()}"] = f"{v:g}"
    if args.radius_factor > 0.0:
        radius_m = float(sc.get("scenario", {}).get("safety_radius_m", 50.0)) * args.radius_factor
        env["USV_COLAV__DECISION__SAFETY_RADIUS_M"] = f"{radius_m:g}"
        print(f"demo: decision.safety_radius_m {radius_m:g} ({args.radius_factor:g} x the scenario's; "
              f"--radius-factor 0 keeps the config's), kept from the own hull"
              + (f" {hull.get('length_m', '?'):g} x {hull.get('beam_m', '?'):g} m" if len(hull) == 2 else "")
              + " (the service logs the radius it plans with: event=started safety_radius_m=)")
    env.update({
        "USV_COLAV__MAVLINK__URL": f"tcp:127.0.0.1:{mav_port}",
        "USV_COLAV__AIS__NMEA_UDP": f"127.0.0.1:{ais_port}",
        "USV_COLAV__ZENOH__ENABLED": "true",
        "USV_COLAV__ZENOH__LISTEN": json.dumps([zenoh_ep]),
        "USV_COLAV__ZENOH__CONNECT": "[]",
        "USV_COLAV__ZENOH__MULTICAST_SCOUTING": "false",
        "USV_COLAV__ZENOH__GOSSIP_SCOUTING": "false",
        "USV_COLAV__RECORDS__DIR": str(run_dir),
    })
    plant_log = open(run_dir / "plant.log", "w")
    service_log = open(run_dir / "service.log", "w")
    service = await asyncio.create_subprocess_exec(
        str(BIN / "usv-colav"), "run", "--config", args.config,
        stdout=service_log, stderr=asyncio.subprocess.STDOUT, cwd=ROOT, env=env)

    watcher = None
    plant = None
    report = None
    t_run = t_end = 0.0
    rc = 0
    t0 = time.monotonic()
    echo = asyncio.create_task(_echo_compiling(run_dir / "service.log", t0))
    # the plant starts at once, in parallel; its clock waits for the service's MAVLink link, which the
    # service opens only after its Zenoh listener is up and its kernels are warm (so the subscriber
    # below has joined before the first decision)
    plant = await asyncio.create_subprocess_exec(
        str(BIN / "usv-colav-sim"), "--scenario", args.scenario, "--speedup", str(args.speedup),
        "--mavlink", f"tcpin:127.0.0.1:{mav_port}", "--ais-udp", f"127.0.0.1:{ais_port}",
        "--log", str(run_dir / "truth.jsonl"), "--summary", str(run_dir / "plant_summary.json"),
        "--wait-for-client", str(args.timeout_s),
        stdout=plant_log, stderr=asyncio.subprocess.STDOUT, cwd=ROOT)
    try:
        # the service's Zenoh listener comes up a moment after start; a Zenoh peer whose first
        # connect fails only retries with a growing back-off, so wait for the port to accept first
        # (after the warm-up: a cold first run compiles for ~8-40 s before it listens)
        while service.returncode is None and not _port_open("127.0.0.1", zenoh_port) \
                and time.monotonic() - t0 < args.timeout_s / 2:
            await asyncio.sleep(0.1)
        for _ in range(50):
            if service.returncode is not None:
                break
            try:
                watcher = ZenohWatcher(zenoh_ep, "usv/**", ROOT / "docs/schemas")
                break
            except Exception:
                await asyncio.sleep(0.2)
        # the subscriber has joined once something arrives (the 1 Hz status, on wall time)
        t_join = time.monotonic()
        while watcher is not None and not watcher.counts.get("status") and service.returncode is None \
                and time.monotonic() - t_join < 60.0:
            await asyncio.sleep(0.05)
        if watcher is not None and watcher.counts.get("status"):
            print(f"demo: Zenoh subscriber joined ({time.monotonic() - t0:.1f} s after start)")
        else:
            print("demo: the Zenoh subscriber received nothing in 60 s", file=sys.stderr)
        # the report imports its plotting stack while the scenario runs, and reads the run once told to
        report = await _start_report(run_dir)
        t_run = time.monotonic()
        # the plant's last log line comes once its ground truth and summary are on disk; its
        # interpreter's exit can take a second more on a busy machine, the service need not wait for it
        if not await _until_logged(plant, run_dir / "plant.log", PLANT_DONE, args.timeout_s):
            print("demo: the plant did not finish in time; stopping", file=sys.stderr)
            plant.terminate()
            rc = 1
    finally:
        t_end = time.monotonic()
        try:
            if service.returncode is None:   # SIGINT: bounded hand-back; its decision log is closed once
                service.send_signal(signal.SIGINT)               # it logs event=stopped
                if not await _until_logged(service, run_dir / "service.log", SERVICE_DONE, 15.0):
                    service.kill()
        finally:
            echo.cancel()
            if sys.exc_info()[0] is not None:     # interrupted: leave nothing behind
                await _reap(service, 0.0)
                await _reap(plant, 0.0)
                if report is not None:
                    await _reap(report, 0.0)
    wall_s = time.monotonic() - t0
    t_run = t_run or t_end
    print(f"demo: finished in {wall_s:.1f} s wall at {args.speedup:g}x (start-up {t_run - t0:.1f} s, "
          f"scenario {t_end - t_run:.1f} s, service stop {t0 + wall_s - t_end:.1f} s)")
    if watcher is not None:
        total = sum(watcher.counts.values())
        bad = sum(watcher.invalid.values())
        print(f"demo: Zenoh subscriber received {total} messages "
              f"({', '.join(f'{k} {v}' for k, v in sorted(watcher.counts.items()))}); "
              f"{bad} failed schema validation")
        if watcher.first_error:
            print(f"demo: first schema error: {watcher.first_error}")
        try:
            cycle = service_cycle((run_dir / "service.log").read_text(errors="replace"))
        except OSError:
            cycle = None
        published = int(cycle["decisions"]) if cycle and cycle.get("decisions", "").isdigit() else None
        await watcher.settle(None if published is None else published - 1)
        first, last, got, lost, gaps = watcher.seq_report(published)
        print(f"demo: decisions seq {first}..{last}: {got} received, {lost} lost after the subscriber joined"
              + (f" (gaps after seq {', '.join(f'{a} (-{n})' for a, n in gaps[:8])}"
                 f"{', ...' if len(gaps) > 8 else ''})" if gaps else ""))
        if cycle is not None:
            # what the service decided at all: a period still busy with the last decision when the next
            # comes (a loaded host, a high speed-up) has no decision, so no seq and no Zenoh message
            n, busy, skipped = (int(cycle.get(k, "0")) for k in ("decisions", "busy", "skipped_periods"))
            print(f"demo: service cycle: {n} decisions in {n + busy + skipped} periods of "
                  f"{cycle.get('autopilot_s', '?')} s autopilot time ({busy} busy with the decision before, "
                  f"{skipped} skipped)")
        if lost:
            rc = 1
        if watcher.counts.get("decision", 0) == 0 or bad:
            rc = 1
    else:
        print("demo: could not subscribe over Zenoh", file=sys.stderr)
        rc = 1
    t_report = time.monotonic()
    if report is None:
        report = await _start_report(run_dir)
    try:                    # go: the service has closed its decision log
        report.stdin.close()
    except (BrokenPipeError, ConnectionResetError):
        pass
    if watcher is not None:     # closing the Zenoh session takes a moment: meanwhile the report runs
        await asyncio.to_thread(watcher.close)
    for proc, name in ((plant, "plant"), (service, "service")):     # both are done: their exits
        await _reap(proc, 15.0)
        if proc.returncode != 0:
            print(f"demo: the {name} exited with {proc.returncode} (see {run_dir / (name + '.log')})",
                  file=sys.stderr)
            rc = 1
    plant_log.close()
    service_log.close()
    if await report.wait() != 0:
        rc = 1
    now = time.monotonic()
    print(f"demo: report and plots {now - t_report:.1f} s; {now - t0:.1f} s in all")
    return rc

if __name__ == "__main__":
    code = asyncio.run(main())
    # leave without the interpreter's finalization, like `usv-colav run` (service.cli._leave_process):
    # the Zenoh watcher's native threads must not be terminated mid-call by it (CPython gh-87135)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
