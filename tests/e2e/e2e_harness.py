"""End-to-end harness: the real plant and the real service, in one process, over loopback sockets.

The plant (``sim.runner.start_plant``) runs sped up; the service (``service.app.ColavService``) follows
the vehicle's clock (time_boot_ms), so nothing here waits in real time beyond the scenario's sim time
divided by the speed-up.  They share no objects: MAVLink over TCP, AIS as AIS_VESSEL on that link and/or
NMEA over UDP, Zenoh over tcp/127.0.0.1 with scouting off.  Every wait is bounded.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
from dataclasses import dataclass, field
from types import SimpleNamespace
from pathlib import Path
from typing import Any, Awaitable, Callable


from campaign.lockstep import scenario_hull
from protocols.netutil import free_port

from service.app import ColavService
from service.config import load_config
from sim.runner import start_plant
from sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "config" / "scenarios"
E2E_SPEEDUP = 25.0
ROVER_AUTO, ROVER_GUIDED, ROVER_HOLD = 10, 15, 4


@dataclass
class Run:
    scenario: Any
    summary: dict
    decisions: list[dict]
    service: ColavService
    modes: list[tuple[float, int]] = field(default_factory=list)   # (sim t, custom_mode) on change
    truth: list[dict] = field(default_factory=list)

    def target_summary(self, name: str) -> dict:
        for t in self.summary["targets"]:
            if t.get("name") == name or str(t.get("mmsi")) in name:
                return t
        raise KeyError(name)

    @property
    def min_separation_m(self) -> float:
        return min(t["min_separation_m"] for t in self.summary["targets"])

    def avoid_decisions(self) -> list[dict]:
        return [d for d in self.decisions if d["commanded"] is not None]

    def max_course_change_deg(self) -> float:
        """Signed largest commanded course alteration relative to the course when avoidance began."""
        cmds = self.avoid_decisions()
        if not cmds:
            return 0.0
        return max((d["decision"]["delta_course_deg"] for d in cmds), key=abs)


def service_overrides(scenario, *, mav_url: str, nmea: str | None, records_dir: Path,
                      zenoh_listen: list[str] | None = None, mavlink_ais: bool = True,
                      extra: dict | None = None) -> dict:
    sc = scenario.scenario
    own = scenario.own_ship
    ov: dict = {
        # the plant's hull where the scenario gives one (as the demo and the lockstep campaign do)
        "vessel": {"name": "e2e", **scenario_hull(scenario)},
        "mavlink": {"url": mav_url, "heartbeat_timeout_s": 2.0, "command_timeout_s": 0.5},
        "ais": {"nmea_udp": nmea or "", "mavlink_ais": mavlink_ais},
        "zenoh": {"enabled": zenoh_listen is not None, "listen": zenoh_listen or [], "connect": [],
                  "multicast_scouting": False, "gossip_scouting": False},
        # the service plans with a margin over the plant's collision radius
        "decision": {"safety_radius_m": sc.safety_radius_m * 1.2,
                     "max_speed_mps": max(own.cruise_speed_mps, 1.0)},
        "records": {"dir": str(records_dir)},
    }
    for section, values in (extra or {}).items():
        ov.setdefault(section, {}).update(values)
    return ov


async def run_closed_loop(scenario_path: str | Path, tmp_path: Path, *, speedup: float = E2E_SPEEDUP,
                          nmea: bool = True, mavlink_ais: bool = True, zenoh_listen: list[str] | None = None,
                          extra: dict | None = None, tap: bool = False,
                          during: Callable[[Any], Awaitable[None]] | None = None,
                          wall_timeout_s: float | None = None, plant_kw: dict | None = None,
                          gcs_link: bool = False) -> Run:
    """Run the scenario to its end with the service in the loop; ``during(ctx)`` (ctx.plant, ctx.svc,
    ctx.tap, ctx.nmea_port) runs concurrently for tests that interfere (operator, garbage, ...).
    ``gcs_link``: the plant has a second MAVLink endpoint (``ctx.plant.ports[1]``) for a GCS, which
    the plant routes to and from the service's link as ArduPilot does."""
    scenario = load_scenario(scenario_path) if not hasattr(scenario_path, "scenario") else scenario_path
    nmea_port = free_port(socket.SOCK_DGRAM) if nmea else None
    wall_timeout_s = wall_timeout_s or (scenario.scenario.duration_s / speedup) * 5 + 30
    modes: list[tuple[float, int]] = []
    links = ("tcpin:127.0.0.1:0",) * (2 if gcs_link else 1)
    async with start_plant(scenario, speedup=speedup, mavlink=links, wait_for_client_s=30.0,
                           ais_udp=(f"127.0.0.1:{nmea_port}" if nmea_port else None),
                           log_path=tmp_path / "truth.jsonl", **(plant_kw or {})) as plant:
        relay = await TcpTap(plant.ports[0]).start() if tap else None
        port = relay.port if relay else plant.ports[0]
        cfg = load_config(None, **service_overrides(
            scenario, mav_url=f"tcp:127.0.0.1:{port}",
            nmea=f"127.0.0.1:{nmea_port}" if nmea_port else None, records_dir=tmp_path,
            zenoh_listen=zenoh_listen, mavlink_ais=mavlink_ais, extra=extra))
        svc = ColavService(cfg)

        def watch_mode(r: Any) -> None:
            m = r.plant.autopilot.custom_mode
            if not modes or modes[-1][1] != m:
                modes.append((round(r.t_s, 2), m))

        plant.add_step_hook(watch_mode)
        task = asyncio.create_task(svc.run())
        try:
            await asyncio.wait_for(svc.started.wait(), 20)
            if during is not None:
                ctx = SimpleNamespace(plant=plant, svc=svc, tap=relay, nmea_port=nmea_port, modes=modes)
                await asyncio.wait_for(during(ctx), wall_timeout_s)
            await asyncio.wait_for(plant.done.wait(), wall_timeout_s)
        finally:
            svc.request_stop()
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(task, 15)
            if not task.done():
                task.cancel()
            if relay is not None:
                await relay.close()
        summary = plant.summary
    decisions = [json.loads(line) for line in (tmp_path / "decisions.jsonl").read_text().splitlines()
                 if line.strip()] if (tmp_path / "decisions.jsonl").exists() else []
    assert summary is not None, "the plant wrote no summary"
    assert task.done() and task.exception() is None, "the service did not stop cleanly"
    return Run(scenario, summary, decisions, svc, modes)


def heading_change_deg(a_deg: float, b_deg: float) -> float:
    """Signed b - a in (-180, 180]; + = clockwise (to starboard)."""
    return (b_deg - a_deg + 180.0) % 360.0 - 180.0


# ------------------------------------------------------------------------------------------ peers
class Gcs:
    """A GCS-like MAVLink peer (sysid 255) on one of the plant's endpoints: keeps what it hears."""

    def __init__(self) -> None:
        from protocols.mavlink.codec import MavCodec

        self.codec = MavCodec(255, 190)
        self.ep = None
        self.received: list = []

    @classmethod
    async def connect(cls, url: str, timeout_s: float = 3.0) -> "Gcs":
        from protocols.mavlink.endpoints import open_endpoint

        g = cls()
        g.ep = await open_endpoint(url, lambda d, p: g.received.extend(g.codec.feed(d)))
        for _ in range(int(timeout_s / 0.01)):
            if g.ep.connected:
                break
            await asyncio.sleep(0.01)
        if g.ep.connected:
            g.heartbeat()
        return g

    def heartbeat(self) -> None:
        from protocols.mavlink import mav

        self.send(self.codec.mav.heartbeat_encode(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                                                  mav.MAV_STATE_ACTIVE))

    def send(self, msg) -> None:
        self.ep.send(self.codec.encode(msg))

    def set_mode(self, custom_mode: int, target_system: int = 1) -> None:
        from protocols.mavlink import mav

        self.send(self.codec.mav.set_mode_encode(target_system, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                                 custom_mode))

    async def close(self) -> None:
        if self.ep is not None:
            await self.ep.close()


class TcpTap:
    """A TCP relay between the service (client) and the plant (server) that can inject bytes towards
    the service, as a noisy telemetry radio would, or drop everything while ``paused``."""

    def __init__(self, upstream_port: int) -> None:
        self.upstream_port = upstream_port
        self.server: asyncio.base_events.Server | None = None
        self.port = 0
        self._to_client: list[asyncio.StreamWriter] = []
        self._tasks: set[asyncio.Task] = set()
        self.paused = False      # True: everything is dropped both ways (a radio out of range)

    async def start(self) -> "TcpTap":
        self.server = await asyncio.start_server(self._client, "127.0.0.1", 0)
        self.port = self.server.sockets[0].getsockname()[1]
        return self

    async def _client(self, cr: asyncio.StreamReader, cw: asyncio.StreamWriter) -> None:
        ur, uw = await asyncio.open_connection("127.0.0.1", self.upstream_port)
        self._to_client.append(cw)

        async def pipe(r, w):
            try:
                while data := await r.read(65536):
                    if self.paused:
                        continue
                    w.write(data)
                    await w.drain()
            except (ConnectionError, asyncio.CancelledError):
                pass
            finally:
                w.close()

        for coro in (pipe(cr, uw), pipe(ur, cw)):
            t = asyncio.create_task(coro)
            self._tasks.add(t)
            t.add_done_callback(self._tasks.discard)

    def inject(self, data: bytes) -> None:
        for w in self._to_client:
            if not w.is_closing():
                w.write(data)

    async def close(self) -> None:
        for t in list(self._tasks):
            t.cancel()
        for w in self._to_client:
            w.close()
        if self.server is not None:
            self.server.close()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self.server.wait_closed(), 2)


async def wait_until(pred: Callable[[], bool], timeout_s: float, step_s: float = 0.02) -> bool:
    """Poll ``pred`` until it holds or ``timeout_s`` of wall time have passed (deadline-bounded, so a
    loaded machine does not stretch it)."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while loop.time() < deadline:
        if pred():
            return True
        await asyncio.sleep(step_s)
    return pred()


def assert_safe_and_completed(run) -> None:
    """Plant ground truth: no target inside the scenario's radius, the mission done, AUTO at the end."""
    s = run.summary
    for t in s["targets"]:
        assert t["min_separation_m"] >= s["safety_radius_m"], (
            f"{t['name']}: min separation {t['min_separation_m']} m < {s['safety_radius_m']} m")
    assert s["collisions"] == 0
    assert s["mission_complete"], f"mission not completed: {s}"
    assert s["final_mode"] == "AUTO", f"final mode {s['final_mode']}, modes {run.modes}"


async def open_zenoh_peer(endpoint: str, tries: int = 100):
    """A Zenoh peer session connected to ``endpoint`` (scouting off); the service's listener is up a
    moment after it starts, so connect with retries.  The caller closes it."""
    import zenoh

    from protocols.zenoh_cfg import make_config

    for _ in range(tries - 1):
        try:
            return zenoh.open(make_config(mode="peer", connect=[endpoint], listen=[]))
        except Exception:
            await asyncio.sleep(0.05)
    return zenoh.open(make_config(mode="peer", connect=[endpoint], listen=[]))
