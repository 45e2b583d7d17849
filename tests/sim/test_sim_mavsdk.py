"""MAVSDK (4.x native binding) as an independent MAVLink client of the SITL plant: it discovers the
autopilot over TCP, sees position and heading, arms, uploads a mission with mission_raw, starts it,
and the plant follows it in AUTO (sped up).  Every MAVSDK call is bounded with ``wait_for``."""

from __future__ import annotations

import asyncio
import math

import pytest

from protocols.geo import deg_to_e7
from sim.runner import start_plant

mavsdk_asyncio = pytest.importorskip("mavsdk.asyncio", reason="mavsdk 4.x (native binding) not installed")

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402
from mavsdk.plugins.mission_raw import MissionItem  # noqa: E402


async def _first(agen, pred, timeout_s: float):
    async def run():
        async for x in agen:
            if pred(x):
                return x
    try:
        return await asyncio.wait_for(run(), timeout_s)
    finally:
        await agen.aclose()


async def test_mavsdk_connects_arms_uploads_and_the_plant_follows(mk_scenario):
    sc = mk_scenario(waypoints=[], course_deg=30.0)
    async with start_plant(sc, speedup=10, mavlink=["tcpin:127.0.0.1:0"]) as h:
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(cfg) as m:
            await asyncio.wait_for(m.add_any_connection(f"tcpout://127.0.0.1:{h.ports[0]}"), 5.0)
            system = await m.first_autopilot(timeout_s=5.0)
            assert system is not None
            assert await system.get_system_id() == 1
            tel = TelemetryAsync(system)
            pos = await _first(tel.subscribe_position(), lambda p: math.isfinite(p.latitude_deg), 5.0)
            lat0, lon0 = h.plant.frame.to_geodetic(h.plant.own.north_m, h.plant.own.east_m)
            assert pos.latitude_deg == pytest.approx(lat0, abs=2e-5)
            assert pos.longitude_deg == pytest.approx(lon0, abs=2e-5)
            hd = await _first(tel.subscribe_heading(), lambda x: math.isfinite(x.heading_deg), 5.0)
            assert hd.heading_deg == pytest.approx(30.0, abs=2.0)

            await asyncio.wait_for(ActionAsync(system).arm(), 10.0)
            assert h.plant.autopilot.armed
            armed = await _first(tel.subscribe_armed(), lambda a: a, 5.0)
            assert armed is True

            pts = [(0.0, 0.0), (60.0, 0.0), (60.0, 60.0)]
            items = []
            for seq, (n, e) in enumerate(pts):
                lat, lon = h.plant.frame.to_geodetic(n, e)
                items.append(MissionItem(seq, 0 if seq == 0 else 6, 16, 1 if seq == 0 else 0, 1,
                                         0.0, 0.0, 0.0, 0.0, deg_to_e7(lat), deg_to_e7(lon), 0.0, 0))
            mr = MissionRawAsync(system)
            await asyncio.wait_for(mr.upload_mission(items), 15.0)
            mission = h.plant.autopilot.mission
            assert len(mission) == 3
            assert (mission[2].north_m, mission[2].east_m) == (pytest.approx(60.0, abs=0.05),
                                                              pytest.approx(60.0, abs=0.05))
            down = await asyncio.wait_for(mr.download_mission(), 15.0)
            assert [(i.seq, i.x, i.y, i.command) for i in down] == [(i.seq, i.x, i.y, 16) for i in items]

            await asyncio.wait_for(mr.start_mission(), 10.0)
            assert h.plant.autopilot.mode == "AUTO"
            done = await h.wait_for(lambda: h.plant.autopilot.mission_complete,
                                    sim_timeout_s=200.0, wall_timeout_s=30.0)
            assert done, f"mission not complete at t={h.t_s:.1f} s, own={h.plant.own}"
            own = h.plant.own
            assert math.hypot(own.north_m - 60.0, own.east_m - 60.0) < 15.0
            # MAVSDK sees the move too
            pos2 = await _first(tel.subscribe_position(), lambda p: math.isfinite(p.latitude_deg), 5.0)
            n2, e2 = h.plant.frame.to_ned(pos2.latitude_deg, pos2.longitude_deg)
            assert math.hypot(n2 - 60.0, e2 - 60.0) < 25.0
        assert h.vehicle.stats.handler_errors == 0
