"""``usv-colav replay NMEA_LOG``: a recorded AIS feed, paced into the service against the plant.

::

    usv-colav replay LOG.nmea [--speed 1] [--lat LAT --lon LON] [--course 0] [--distance-m 3000]
                              [--config FILE] [--out DIR] [--duration S] [--max-gap-s 60]
                              [--lines-per-s N] [--start-after-s 5] [--tail-s 10]

Real traffic (issue 10, build 2): the plant (``sim/``) sails the own ship from ``--lat/--lon``
(default: the median of the log's first 200 reported positions) on ``--course`` towards a waypoint
``--distance-m`` ahead, with no simulated targets; the service (``service/``, in this process, over
loopback) runs with its configuration (``--config``, default the built-in defaults) except the
MAVLink URL, ``ais.nmea_udp`` (a free loopback port) and the records directory. The log's lines
(times from NMEA 4.0 tag blocks ``c:``, ``$PGHP`` sentences or a leading UNIX time column:
:mod:`protocols.nmea_log`) are sent as UDP datagrams to the service's NMEA port at their recorded
pace on the **plant's clock**: ``--speed 1`` is real time, ``--speed 10`` ten times faster (the
plant and the service follow the vehicle's time, so everything speeds up together).

The run writes ``DIR/replay.json`` (and the service's ``decisions.jsonl``, ``rejections.json``,
the plant's ``truth.jsonl``) and prints a summary: lines and datagrams sent, pacing lag, the
service's NMEA and track-table counters, decisions by action, setpoints, engagements, and the
closest approach of the own ship (plant truth) to each replayed vessel (its reports dead-reckoned
at constant velocity between reports; the replayed vessels do not react: this measures what the
service did against real traffic, not a collision).

Tools above both the service and the plant may import both (this one does); they never import
each other.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import socket
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from protocols.geo import LocalFrame
from protocols.nmea import AisIngest, AisPosition
from protocols.nmea_log import LogStats, datagrams, schedule, timed_lines


@dataclass
class ReplaySpec:
    log: Path
    out: Path
    speed: float = 1.0
    lat_deg: float | None = None
    lon_deg: float | None = None
    course_deg: float = 0.0
    cruise_mps: float = 5.0
    distance_m: float = 3000.0
    config: Path | None = None
    duration_s: float | None = None       # sim seconds of the log to replay (default: all)
    max_gap_s: float | None = 60.0
    lines_per_s: float | None = None      # a log without times
    start_after_s: float = 5.0            # plant seconds before the first line (own ship fix, clock)
    tail_s: float = 10.0                  # plant seconds after the last line
    wall_timeout_s: float | None = None


@dataclass
class Closest:
    range_m: float = math.inf
    t_s: float = math.nan
    reports: int = 0
    last: tuple | None = None       # (t_s, north, east, vn, ve) of its latest report


@dataclass
class PacerStats:
    lines: int = 0
    datagrams: int = 0
    bytes: int = 0
    send_errors: int = 0
    lag_s: list[float] = field(default_factory=list)     # plant seconds late, per batch


class Pacer:
    """Sends ``(offset_s, text)`` lines as datagrams when the plant's clock reaches
    ``t_start + offset``; decodes what it sends (its own ingest) to follow each vessel's reports
    and the own ship's closest approach to them."""

    def __init__(self, items: list[tuple[float, str]], runner, addr: tuple[str, int], t_start_s: float,
                 frame: LocalFrame, *, limit: int = 1024) -> None:
        self.items, self.runner, self.addr, self.t_start, self.frame = items, runner, addr, t_start_s, frame
        self.limit = limit
        self.stats = PacerStats()
        self.closest: dict[int, Closest] = {}
        self._ingest = AisIngest()
        self._sock: socket.socket | None = None

    def _follow(self, lines: list[str], t_s: float) -> None:
        for ev in self._ingest.feed(("\n".join(lines) + "\n").encode("ascii", "replace"), t_s):
            if not isinstance(ev, AisPosition) or ev.lat_deg is None or ev.lon_deg is None or ev.own_ship:
                continue
            n, e = self.frame.to_ned(ev.lat_deg, ev.lon_deg)
            sog = ev.sog_mps or 0.0
            cog = ev.cog_rad if ev.cog_rad is not None else 0.0
            c = self.closest.setdefault(ev.mmsi, Closest())
            c.reports += 1
            c.last = (t_s, n, e, sog * math.cos(cog), sog * math.sin(cog))

    def observe(self) -> None:
        """Own ship (plant truth) against every vessel's dead-reckoned latest report (at most 60 s old)."""
        own = self.runner.plant.own
        t = self.runner.t_s
        for c in self.closest.values():
            if c.last is None or t - c.last[0] > 60.0:
                continue
            dt = max(0.0, t - c.last[0])
            r = math.hypot(c.last[1] + c.last[3] * dt - own.north_m, c.last[2] + c.last[4] * dt - own.east_m)
            if r < c.range_m:
                c.range_m, c.t_s = r, t

    async def run(self) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        try:
            i, n = 0, len(self.items)
            while i < n:
                due = self.t_start + self.items[i][0]
                while self.runner.t_s < due and not self.runner.done.is_set():
                    self.observe()
                    await asyncio.sleep(0.005)
                if self.runner.t_s < due:
                    break            # the plant ended first
                now = self.runner.t_s
                batch = []
                while i < n and self.t_start + self.items[i][0] <= now:
                    batch.append(self.items[i][1])
                    i += 1
                self.stats.lag_s.append(now - due)
                for d in datagrams(batch, self.limit):
                    try:
                        self._sock.sendto(d, self.addr)
                        self.stats.datagrams += 1
                        self.stats.bytes += len(d)
                    except OSError:
                        self.stats.send_errors += 1
                self.stats.lines += len(batch)
                self._follow(batch, now)
                self.observe()
        finally:
            self._sock.close()


def traffic_centre(items: list[tuple[float, str]], n: int = 200) -> tuple[float, float] | None:
    """Median lat/lon of the first ``n`` position reports of the log (where to put the own ship)."""
    ing = AisIngest()
    lats, lons = [], []
    for _, text in items:
        for ev in ing.feed((text + "\n").encode("ascii", "replace"), 0.0):
            if isinstance(ev, AisPosition) and ev.lat_deg is not None and ev.lon_deg is not None:
                lats.append(ev.lat_deg)
                lons.append(ev.lon_deg)
        if len(lats) >= n:
            break
    if not lats:
        return None
    return statistics.median(lats), statistics.median(lons)


def _scenario(spec: ReplaySpec, lat: float, lon: float, duration_s: float):
    from sim.scenario import parse_scenario

    c = math.radians(spec.course_deg)
    return parse_scenario({
        "scenario": {"name": "replay", "description": f"NMEA replay of {spec.log.name}",
                     "duration_s": min(86400.0, duration_s), "safety_radius_m": 50.0,
                     "origin_lat_deg": lat, "origin_lon_deg": lon},
        "own_ship": {"north_m": 0.0, "east_m": 0.0, "course_deg": spec.course_deg % 360.0,
                     "speed_mps": spec.cruise_mps, "cruise_speed_mps": spec.cruise_mps, "mode": "AUTO",
                     "waypoints": [{"north_m": spec.distance_m * math.cos(c), "east_m": spec.distance_m * math.sin(c)}]},
    }, "replay")


def _service_config(spec: ReplaySpec, scenario, mav_url: str):
    from service.config import load_config

    base = load_config(spec.config).model_dump()
    own = scenario.own_ship
    for section, values in {
        "vessel": {"length_m": own.length_m, "beam_m": own.beam_m},
        "mavlink": {"url": mav_url},
        "ais": {"nmea_udp": "127.0.0.1:0"},
        "zenoh": {"enabled": False},
        "decision": {"max_speed_mps": max(base["decision"]["min_speed_mps"] + 0.5, own.cruise_speed_mps)},
        "records": {"dir": str(spec.out)},
    }.items():
        base[section].update(values)
    return load_config(None, **base)


async def run_replay(spec: ReplaySpec) -> dict:
    """Run the replay (see the module doc) and return its summary (also ``spec.out/replay.json``)."""
    from service.app import ColavService
    from sim.runner import start_plant

    if not spec.speed > 0:
        raise ValueError("--speed must be > 0")
    spec.out.mkdir(parents=True, exist_ok=True)
    lstats = LogStats()
    with spec.log.open(encoding="ascii", errors="replace") as fh:
        tl = timed_lines(fh, lstats)
    items = list(schedule(tl, lines_per_s=spec.lines_per_s, max_gap_s=spec.max_gap_s))
    if spec.duration_s is not None:
        items = [x for x in items if x[0] <= spec.duration_s]
    if not items:
        raise ValueError(f"{spec.log}: no lines to replay")
    if spec.lat_deg is None or spec.lon_deg is None:
        centre = traffic_centre(items)
        if centre is None:
            raise ValueError(f"{spec.log}: no AIS position to place the own ship at: give --lat and --lon")
        lat, lon = centre
    else:
        lat, lon = spec.lat_deg, spec.lon_deg
    span = items[-1][0]
    # the plant runs until the tail is over (the run ends earlier when the pacer and the tail are done)
    scenario = _scenario(spec, lat, lon, spec.start_after_s + span + spec.tail_s + 120.0)
    wall_timeout = spec.wall_timeout_s or (scenario.scenario.duration_s / spec.speed) * 3 + 60
    t_wall0 = time.monotonic()
    async with start_plant(scenario, speedup=spec.speed, mavlink=("tcpin:127.0.0.1:0",),
                           wait_for_client_s=30.0, log_path=spec.out / "truth.jsonl") as plant:
        svc = ColavService(_service_config(spec, scenario, plant.client_urls[0]))
        task = asyncio.create_task(svc.run())
        pacer = None
        try:
            await asyncio.wait_for(svc.started.wait(), 60)
            # the first line at start_after_s of plant time, or now if the service took longer to start
            t_start = max(spec.start_after_s, plant.t_s + 0.5)
            pacer = Pacer(items, plant, ("127.0.0.1", svc.nmea_port), t_start, scenario.frame)
            await asyncio.wait_for(pacer.run(), wall_timeout)
            t_end = plant.t_s + spec.tail_s
            while plant.t_s < t_end and not plant.done.is_set():
                pacer.observe()
                await asyncio.sleep(0.01)
        finally:
            svc.request_stop()
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(task, 15)
            if not task.done():
                task.cancel()
        t_sim = plant.t_s
    summary = _summary(spec, lstats, items, pacer, svc, (lat, lon), t_sim, time.monotonic() - t_wall0)
    (spec.out / "replay.json").write_text(json.dumps(summary, indent=1, sort_keys=True))
    return summary


def _summary(spec, lstats: LogStats, items, pacer: Pacer | None, svc, origin, t_sim: float, wall_s: float) -> dict:
    from service.plausibility import rejections

    actions: dict[str, int] = {}
    dec = spec.out / "decisions.jsonl"
    if dec.exists():
        for line in dec.read_text().splitlines():
            if line.strip():
                a = json.loads(line).get("decision", {}).get("action")
                actions[str(a)] = actions.get(str(a), 0) + 1
    ps = pacer.stats if pacer else PacerStats()
    closest = sorted(((m, c) for m, c in (pacer.closest.items() if pacer else []) if math.isfinite(c.range_m)),
                     key=lambda mc: mc[1].range_m)
    lag = sorted(ps.lag_s)
    return {
        "log": str(spec.log), "speed": spec.speed, "origin_lat_deg": origin[0], "origin_lon_deg": origin[1],
        "log_lines": lstats.lines, "log_stamps": lstats.stamps, "log_backwards": lstats.backwards,
        "log_bad_tag_block": lstats.bad_tag_block, "log_bad_pghp": lstats.bad_pghp,
        "span_s": items[-1][0], "lines_sent": ps.lines, "datagrams": ps.datagrams, "bytes": ps.bytes,
        "send_errors": ps.send_errors,
        "lag_s_median": lag[len(lag) // 2] if lag else None, "lag_s_max": lag[-1] if lag else None,
        "sim_s": t_sim, "wall_s": wall_s, "t_start_s": pacer.t_start if pacer else None,
        "service": {"nmea_datagrams": svc.stats.nmea_datagrams, "nmea": svc.nmea_stats(),
                    "tracks": dict(svc.tracks.stats), "rejections": rejections(svc),
                    "decisions": svc.stats.decisions, "setpoints": svc.stats.setpoints,
                    "actions": actions, "engagements": svc.guidance.stats.engagements,
                    "resumes": svc.guidance.stats.resumes, "exit_code": svc.exit_code},
        "vessels": len(pacer.closest) if pacer else 0,
        "closest": [{"mmsi": m, "range_m": round(c.range_m, 1), "t_s": round(c.t_s, 1), "reports": c.reports}
                    for m, c in closest[:20]],
    }


def format_summary(s: dict) -> str:
    sv = s["service"]
    lines = [
        f"replay {s['log']} at {s['speed']:g}x: {s['lines_sent']} lines in {s['datagrams']} datagrams over "
        f"{s['span_s']:.1f} s of log ({s['sim_s']:.1f} s plant, {s['wall_s']:.1f} s wall); pacing lag median "
        f"{s['lag_s_median'] or 0:.3f} s, max {s['lag_s_max'] or 0:.3f} s",
        f"own ship at {s['origin_lat_deg']:.5f}, {s['origin_lon_deg']:.5f}; {s['vessels']} vessels reported",
        f"service: {sv['nmea_datagrams']} datagrams, {sv['nmea'].get('positions', 0)} positions, "
        f"{sv['tracks'].get('positions', 0)} track updates, {sv['decisions']} decisions {sv['actions']}, "
        f"{sv['setpoints']} setpoints, {sv['engagements']} engagements, {sv['resumes']} resumes",
        f"rejections: {sv['rejections'] or 'none'}",
    ]
    if s["closest"]:
        lines.append("closest approach (own ship truth vs dead-reckoned reports): " + ", ".join(
            f"{c['mmsi']} {c['range_m']:.0f} m" for c in s["closest"][:5]))
    return "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="usv-colav replay", description="Pace a recorded NMEA AIS log into the "
                                "service (UDP, loopback) against the SITL plant.")
    p.add_argument("log", help="NMEA 0183 log with tag-block c:, $PGHP or leading UNIX times")
    p.add_argument("--speed", type=float, default=1.0, help="1 = real time (default), 10 = ten times faster")
    p.add_argument("--lat", type=float, help="own ship start latitude (default: the traffic's median)")
    p.add_argument("--lon", type=float, help="own ship start longitude")
    p.add_argument("--course", type=float, default=0.0, help="own ship mission course, degrees (default 0)")
    p.add_argument("--cruise-mps", type=float, default=5.0, help="own ship mission speed (default 5 m/s)")
    p.add_argument("--distance-m", type=float, default=3000.0, help="mission leg length (default 3000 m)")
    p.add_argument("--config", help="service configuration (default: built-in defaults)")
    p.add_argument("--out", default="runs/replay", help="run directory (default runs/replay)")
    p.add_argument("--duration", type=float, help="replay only the first S seconds of the log")
    p.add_argument("--max-gap-s", type=float, default=60.0, help="shorten silences longer than this (default 60)")
    p.add_argument("--lines-per-s", type=float, help="pace of a log without times")
    p.add_argument("--start-after-s", type=float, default=5.0, help="plant seconds before the first line")
    p.add_argument("--tail-s", type=float, default=10.0, help="plant seconds after the last line")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    a = build_parser().parse_args(argv)
    if (a.lat is None) != (a.lon is None):
        print("usv-colav replay: give both --lat and --lon, or neither", file=sys.stderr)
        return 2
    spec = ReplaySpec(log=Path(a.log), out=Path(a.out), speed=a.speed, lat_deg=a.lat, lon_deg=a.lon,
                      course_deg=a.course, cruise_mps=a.cruise_mps, distance_m=a.distance_m,
                      config=Path(a.config) if a.config else None, duration_s=a.duration, max_gap_s=a.max_gap_s,
                      lines_per_s=a.lines_per_s, start_after_s=a.start_after_s, tail_s=a.tail_s)
    from service.cli import setup_logging

    setup_logging("WARNING")
    try:
        summary = asyncio.run(run_replay(spec))
    except (FileNotFoundError, ValueError) as exc:
        print(f"usv-colav replay: {exc}", file=sys.stderr)
        return 2
    sys.stdout.write(format_summary(summary))
    sys.stdout.write(f"written: {spec.out / 'replay.json'}\n")
    return 0 if summary["service"]["exit_code"] == 0 else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
