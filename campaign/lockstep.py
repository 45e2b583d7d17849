"""Lockstep mode: the real service against the plant on one virtual clock, no sockets, no sleeps.

What runs is the service's own code, unchanged: :class:`service.app.ColavService` with its
:class:`service.link.AutopilotLink` (heartbeat and watchdog loops, stream requests, WP_SPEED read,
COMMAND_ACK waits), track table, ``decide()``, guidance state machine and command execution; and the
plant's :class:`sim.plant.Plant` with its :class:`sim.mavlink_vehicle.MavlinkVehicle`.  They meet
where they meet on a boat - MAVLink bytes (both sides encode and parse every frame with the dialect's
codec) and NMEA ``!AIVDM`` datagrams - but through an in-memory endpoint instead of a socket, and on
the virtual clock of :class:`campaign.vclock.VirtualTimeLoop`, so a 300 s encounter costs only the
CPU it takes.  Zenoh publishing is off (a ``NullPublisher``; the records it would carry are not
needed to score a run); decision records are optional.

Differences from ``full`` mode (both are tested to give the same encounter outcomes on the canonical
scenarios): zero transport latency (replies arrive in the same instant of plant time instead of a
fraction of a step later) and wall-clock timeouts run on plant time (as at 1x).
"""

from __future__ import annotations

import asyncio
import math
import time
from asyncio.futures import _set_result_unless_cancelled
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from campaign.truth import GroundTruth, TruthSampler
from campaign.vclock import VirtualTimeLoop
from protocols.mavlink.endpoints import Endpoint, parse_url
from service.app import ColavService
from service.config import ColavConfig
from service.guidance_events import ACTIVE_STATES
from service.link import AutopilotLink
from service.publish import NullPublisher
from sim.mavlink_vehicle import MavlinkVehicle
from sim.plant import Plant
from sim.runner import UDP_MAX_DATAGRAM
from sim.runner_util import nmea_datagrams

UNIX_EPOCH_S = 1.8e9            # the plant's and the service's UTC at t = 0 (any fixed value)
NMEA_PEER = ("127.0.0.1", 10110)


class MemoryEndpoint(Endpoint):
    """The service's end of an in-memory MAVLink link to the vehicle (one peer: the autopilot)."""

    def __init__(self, url: str, on_data, to_plant) -> None:
        super().__init__(parse_url(url), on_data)
        self._to_plant = to_plant

    @property
    def peer_count(self) -> int:
        return 0 if self._closed else 1

    def send(self, data: bytes) -> None:
        if self._closed:
            return
        self.stats.bytes_out += len(data)
        # delivered on the next loop pass, as a transport would (no re-entrancy into the plant)
        asyncio.get_running_loop().call_soon(self._to_plant, bytes(data))

    def deliver(self, data: bytes) -> None:
        if not self._closed:
            self._deliver(data, "plant")

    async def close(self) -> None:
        self._closed = True


@dataclass
class LockstepResult:
    truth: GroundTruth
    wall_s: float
    sim_s: float
    service: dict

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.inf


#: a service still steering when the mission is complete has this long to hand back before the run stops
HELM_GRACE_S = 120.0


class LockstepRun:
    """One scenario, plant + service, on a virtual clock.  ``LockstepRun(sc, cfg).run()``."""

    def __init__(self, scenario: Any, config: ColavConfig, *, seed: int = 0, sample_s: float = 0.1,
                 duration_s: float | None = None, stop_after_mission_s: float | None = 10.0) -> None:
        self.scenario = scenario
        # NMEA is fed in memory: the service must not bind its UDP port
        self.nmea = config.ais.nmea_udp is not None
        self.cfg = config.model_copy(update={"ais": config.ais.model_copy(update={"nmea_udp": None})})
        self.seed = seed
        info = scenario.scenario
        self.step_s = info.step_s
        self.duration_s = float(duration_s if duration_s is not None else info.duration_s)
        self.sample_every = max(1, int(round(sample_s / self.step_s)))
        # the run ends this long after the mission is complete (nothing is left to score: the boat
        # holds at the last waypoint) - if the service has handed back by then, else up to
        # HELM_GRACE_S after it ("never handed back" means it, not "the run stopped first");
        # None = run the scenario's whole duration
        self.stop_after_mission_s = stop_after_mission_s
        self.plant: Plant | None = None
        self.vehicle: MavlinkVehicle | None = None
        self.svc: ColavService | None = None
        self._ep: MemoryEndpoint | None = None

    # -- wiring ------------------------------------------------------------------------------------
    async def _open(self, url: str, on_data) -> MemoryEndpoint:
        self._ep = MemoryEndpoint(url, on_data, self._to_plant)
        return self._ep

    def _to_plant(self, data: bytes) -> None:
        self.vehicle.receive(data, "svc")
        self._flush()                                  # replies go out at once (as the runner does)

    def _flush(self) -> None:
        frames = self.vehicle.drain_frames()
        if frames and self._ep is not None:
            self._ep.deliver(b"".join(frames))

    def _send_nmea(self, reports) -> None:
        for dgram in nmea_datagrams(reports, UDP_MAX_DATAGRAM):    # the datagrams the runner sends
            self.svc._on_nmea(dgram, NMEA_PEER)

    # -- run ---------------------------------------------------------------------------------------
    async def _main(self) -> None:
        loop = asyncio.get_running_loop()
        self.plant = plant = Plant(self.scenario, step_s=self.step_s, rng=np.random.default_rng(self.seed))
        self.vehicle = MavlinkVehicle(plant, unix_epoch_s=UNIX_EPOCH_S)
        link = AutopilotLink(self.cfg.mavlink, wall=loop.time, opener=self._open)
        self.svc = svc = ColavService(self.cfg, link=link, publisher=NullPublisher(), wall=loop.time,
                                     utc=lambda: UNIX_EPOCH_S + loop.time(), warm_up=False)
        nmea = self.nmea
        self.sampler = sampler = TruthSampler(plant)
        sampler.sample()
        task = loop.create_task(svc.run(), name="service")
        await asyncio.sleep(0)
        await asyncio.sleep(0)                  # startup opens the link: the plant clock starts now
        t0 = loop.time()
        steps = 0
        create_future, call_later = loop.create_future, loop.call_later
        n_end = int(round(self.duration_s / self.step_s))
        try:
            while steps < n_end and not task.done():
                plant.step(self.step_s)
                steps += 1
                reports = plant.ais_due(plant.t_s)
                if reports:
                    if nmea:
                        self._send_nmea(reports)
                    self.vehicle.push_ais(reports)
                self.vehicle.update()
                self._flush()
                if steps % self.sample_every == 0:
                    sampler.sample()
                    done = sampler.t_mission_complete_s
                    if (done is not None and self.stop_after_mission_s is not None
                            and plant.t_s >= done + self.stop_after_mission_s
                            and (svc.guidance.state not in ACTIVE_STATES or plant.t_s >= done + HELM_GRACE_S)):
                        break
                delay = t0 + steps * self.step_s - loop.time()
                if delay > 0:
                    # asyncio.sleep(delay)'s own body, inline: the same timer, future and cancel (no
                    # coroutine of its own every plant step)
                    fut = create_future()
                    h = call_later(delay, _set_result_unless_cancelled, fut, None)
                    try:
                        await fut
                    except BaseException:
                        h.cancel()
                        raise
                    # (woken by the timer itself: it has run, so sleep()'s h.cancel() would only mark a
                    # spent handle cancelled - nothing the loop looks at again)
                else:
                    await asyncio.sleep(0)
        finally:
            svc.request_stop()
            # the hand-back happens on plant time: keep the plant stepping while the service stops
            for _ in range(int(10.0 / self.step_s)):
                if task.done():
                    break
                plant.step(self.step_s)
                self.vehicle.update()
                self._flush()
                await asyncio.sleep(self.step_s)
            await task

    def run(self) -> LockstepResult:
        loop = VirtualTimeLoop()
        w0 = time.perf_counter()
        try:
            loop.run_until_complete(self._main())
        finally:
            loop.close()
        wall = time.perf_counter() - w0
        svc = self.svc
        service = {"decisions": svc.stats.decisions, "setpoints": svc.stats.setpoints,
                   "engagements": svc.guidance.stats.engagements, "resumes": svc.guidance.stats.resumes,
                   "overrides": svc.guidance.stats.overrides, "decide_ms_max": round(svc.stats.decide_time_ms_max, 3),
                   "decide_ms_mean": round(svc.stats.decide_time_ms_sum / max(1, svc.stats.decisions), 3),
                   "mission_advances": svc.stats.mission_advances, "slow_approach_cycles": svc.stats.slow_approach_cycles,
                   "port_return_waits": svc.stats.port_return_waits, "return_avoid_cycles": svc.stats.return_avoid_cycles,
                   "bow_crossing_holds": svc.stats.bow_crossing_holds, "stand_on_arrivals": svc.stats.stand_on_arrivals,
                   "waypoint_stops": svc.stats.waypoint_stops,
                   "exit_code": svc.exit_code}
        truth = self.sampler.truth(self.scenario, meta={"mode": "lockstep", "seed": self.seed})
        return LockstepResult(truth, wall, float(self.plant.t_s), service)


def scenario_hull(scenario: Any) -> dict[str, float]:
    """The own hull the scenario gives (``own_ship.length_m`` / ``beam_m``, only those it sets: a
    field left to the plant's default is not the operator's boat), as ``vessel`` config keys."""
    own = scenario.own_ship
    return {k: getattr(own, k) for k in ("length_m", "beam_m") if k in own.model_fields_set}


def lockstep_config(base: ColavConfig, scenario: Any, *, radius_factor: float = 1.2,
                    records_dir: str | Path | None = None) -> ColavConfig:
    """The service configuration ``make demo`` uses, for lockstep: the safety radius 20 % above the
    scenario's collision radius, kept from the own hull the scenario gives (``own_ship.length_m`` /
    ``beam_m``, where set; else the configuration's), no Zenoh, NMEA fed in memory, records only when
    asked."""
    upd = {
        "vessel": base.vessel.model_copy(update=scenario_hull(scenario)),
        "decision": base.decision.model_copy(update={
            "safety_radius_m": scenario.scenario.safety_radius_m * radius_factor}),
        "zenoh": base.zenoh.model_copy(update={"enabled": False}),
        "records": base.records.model_copy(update={"dir": str(records_dir) if records_dir else None}),
    }
    return base.model_copy(update=upd)


__all__ = ["LockstepRun", "LockstepResult", "MemoryEndpoint", "lockstep_config", "scenario_hull"]
