"""Fixtures for protocol-level tests of the SITL plant (and, reused by the lead, of the service).

* :func:`scenario_dict` / :func:`make_scenario` — a small programmatic scenario (own ship at the
  origin, a few waypoints, optional targets), so the tests do not depend on the shipped TOMLs.
* :class:`MavClient` — a raw pymavlink-codec client over one of our asyncio endpoints
  (``protocols.mavlink``), with bounded waits: ``await c.wait_msg("HEARTBEAT", timeout_s=2)``.
* ``plant`` — an async fixture: a plant sped up (``PLANT_SPEEDUP``) on a free loopback TCP port and a
  free UDP port, in-process, via :func:`sim.runner.start_plant`; stopped (sockets closed) on teardown.
* ``gcs`` — a :class:`MavClient` connected to ``plant``'s TCP endpoint.

Every wait is bounded in wall time; nothing listens beyond 127.0.0.1.
"""

from __future__ import annotations

import asyncio
import os
from typing import Any, Callable

import pytest

os.environ.setdefault("MAVLINK20", "1")

from protocols.mavlink import mav  # noqa: E402
from protocols.mavlink.codec import MavCodec  # noqa: E402
from protocols.mavlink.endpoints import open_endpoint  # noqa: E402

PLANT_SPEEDUP = 20.0
ORIGIN = (38.90, 121.60)


def scenario_dict(*, mode: str = "HOLD", armed: bool = False, duration_s: float = 600.0,
                  targets: list[dict] | None = None, waypoints: list[tuple[float, float]] | None = None,
                  course_deg: float = 0.0, speed_mps: float = 0.0) -> dict:
    wps = waypoints if waypoints is not None else [(200.0, 0.0), (200.0, 200.0)]
    return {
        "scenario": {"name": "h4-test", "duration_s": duration_s, "safety_radius_m": 50.0,
                     "origin_lat_deg": ORIGIN[0], "origin_lon_deg": ORIGIN[1]},
        "own_ship": {"north_m": 0.0, "east_m": 0.0, "course_deg": course_deg, "speed_mps": speed_mps,
                     "cruise_speed_mps": 5.0, "length_m": 8.45, "beam_m": 2.71, "armed": armed,
                     "mode": mode, "waypoints": [{"north_m": n, "east_m": e} for n, e in wps]},
        "targets": targets or [],
    }


def make_scenario(**kw: Any):
    from sim.scenario import parse_scenario

    return parse_scenario(scenario_dict(**kw))


def target(name: str = "TGT1", mmsi: int = 412000001, north_m: float = 800.0, east_m: float = 0.0,
           course_deg: float = 180.0, speed_mps: float = 5.0, ais_class: str = "A") -> dict:
    return {"name": name, "mmsi": mmsi, "north_m": north_m, "east_m": east_m, "course_deg": course_deg,
            "speed_mps": speed_mps, "length_m": 40.0, "beam_m": 8.0, "ais_class": ais_class}


class MavClient:
    """A GCS-like test peer: our codec over one of our endpoints; every message received is kept."""

    def __init__(self, system_id: int = 255, component_id: int = 190) -> None:
        self.codec = MavCodec(system_id, component_id)
        self.ep = None
        self.received: list[Any] = []
        self._event = asyncio.Event()

    @classmethod
    async def connect(cls, url: str, *, system_id: int = 255, component_id: int = 190,
                      timeout_s: float = 3.0, hello: bool = True) -> "MavClient":
        c = cls(system_id, component_id)
        c.ep = await open_endpoint(url, c._on_data)
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while not c.ep.connected and loop.time() < deadline:
            await asyncio.sleep(0.01)
        if hello:   # UDP listeners learn their peers from what they hear
            c.send(c.codec.mav.heartbeat_encode(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0))
        return c

    def _on_data(self, data: bytes, peer: str) -> None:
        msgs = self.codec.feed(data)
        if msgs:
            self.received.extend(msgs)
            self._event.set()

    @property
    def mav(self):
        return self.codec.mav

    def send(self, msg: Any) -> None:
        self.ep.send(self.codec.encode(msg))

    def send_raw(self, data: bytes) -> None:
        self.ep.send(data)

    def command_long(self, command: int, *params: float, target_system: int = 1,
                     target_component: int = 1) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(target_system, target_component, command, 0, *p))

    def command_int(self, command: int, *, frame: int = 0, p1: float = 0, p2: float = 0, p3: float = 0,
                    p4: float = 0, x: int = 0, y: int = 0, z: float = 0, target_system: int = 1,
                    target_component: int = 1) -> None:
        self.send(self.mav.command_int_encode(target_system, target_component, frame, command, 0, 0,
                                              p1, p2, p3, p4, x, y, z))

    def clear(self) -> None:
        self.received.clear()

    def of_type(self, mtype: str) -> list[Any]:
        return [m for m in self.received if m.get_type() == mtype]

    async def wait_msg(self, mtype: str, cond: Callable[[Any], bool] | None = None, *,
                       timeout_s: float = 3.0, since: int = 0) -> Any | None:
        """First message of ``mtype`` (after index ``since``) satisfying ``cond``; None on timeout."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        idx = since
        while True:
            while idx < len(self.received):
                m = self.received[idx]
                idx += 1
                if m.get_type() == mtype and (cond is None or cond(m)):
                    return m
            left = deadline - loop.time()
            if left <= 0:
                return None
            self._event.clear()
            try:
                await asyncio.wait_for(self._event.wait(), min(left, 0.2))
            except asyncio.TimeoutError:
                pass

    async def ack(self, command: int, *, timeout_s: float = 3.0, since: int = 0) -> Any | None:
        return await self.wait_msg("COMMAND_ACK", lambda m: m.command == command, timeout_s=timeout_s,
                                   since=since)

    async def close(self) -> None:
        if self.ep is not None:
            await self.ep.close()


@pytest.fixture
def scenario():
    """Default test scenario: own ship disarmed in HOLD at the origin, two waypoints, no targets."""
    return make_scenario()


@pytest.fixture
async def plant(scenario):
    """A sped-up plant on a free TCP port (index 0) and a free UDP port (index 1)."""
    from sim.runner import start_plant

    async with start_plant(scenario, speedup=PLANT_SPEEDUP,
                           mavlink=["tcpin:127.0.0.1:0", "udpin:127.0.0.1:0"]) as handle:
        yield handle


@pytest.fixture
async def gcs(plant):
    c = await MavClient.connect(plant.client_urls[0])
    try:
        yield c
    finally:
        await c.close()


@pytest.fixture
def mk_scenario():
    """``mk_scenario(mode=..., armed=..., targets=[mk_target(...)], waypoints=[(n, e), ...])``."""
    return make_scenario


@pytest.fixture
def mk_target():
    return target


@pytest.fixture
async def connect():
    """``c = await connect(url)`` -> a :class:`MavClient`; every client is closed on teardown."""
    clients: list[MavClient] = []

    async def _connect(url: str, **kw: Any) -> MavClient:
        c = await MavClient.connect(url, **kw)
        clients.append(c)
        return c

    try:
        yield _connect
    finally:
        for c in clients:
            await c.close()
