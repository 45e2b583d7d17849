"""asyncio runner for the SITL plant: clock, MAVLink endpoints, AIS over UDP, records, end of scenario.

The plant (:class:`sim.plant.Plant`) is pure and stepped in fixed steps of ``step_s`` of simulated
time; :class:`sim.mavlink_vehicle.MavlinkVehicle` turns it into an ArduPilot-Rover-like MAVLink peer.
This module is the only place with sockets and clocks:

* **Time.**  ``speedup = 1`` is real time, ``speedup = X`` runs X times faster, ``speedup = None``
  (``"max"`` on the CLI) runs as fast as possible while still yielding to the event loop after every
  step.  Every rate and timeout (telemetry, mission retries, the GUIDED 3 s timeout, AIS schedules)
  is on simulated time, so the behaviour does not depend on the speed-up; only the wall-clock
  latency of a peer's reply, measured in simulated time, grows with it.  The loop never blocks: it
  steps while the simulated clock is behind ``speedup x wall time`` (at most ``MAX_BATCH_WALL_S`` of
  work per batch; if it falls further behind it re-anchors and counts an overrun) and sleeps on the
  loop until the next step is due.
* **MAVLink.**  Any number of endpoints (``tcpin:``, ``tcp:``, ``udpin:``, ``udpout:``, serial) from
  :mod:`protocols.mavlink.endpoints`.  Endpoint *i* is the vehicle's link *i* (an ArduPilot SERIALn
  port): its own stream rates, replies to what came in on it, broadcasts (STATUSTEXT, ...) and what
  the vehicle routes to it from the other links (:mod:`sim.mav_routing`); each peer has its own
  parser.  Replies to incoming messages are flushed at once, not at the next step.
* **AIS.**  The plant's AIS schedule (``plant.ais_due``) yields reports; their NMEA 0183 ``!AIVDM``
  lines go out as UDP datagrams (``ais_udp=(host, port)``, one or more ``\\r\\n``-terminated lines per
  datagram, at most ~1 kB each) and their AIS_VESSEL fields go to the vehicle (sent on MAVLink only
  at the requested interval, or always with ``ais_vessel_always``).
* **Records.**  Ground-truth JSON lines (``log_path``, at the scenario's ``record_rate_hz``) and the
  end-of-run JSON summary (``summary_path``) through :mod:`sim.records`; the run statistics (minimum
  separation per target, ...) are sampled every ``record_sample_s`` (default 0.1 s) of simulated
  time: the minimum separation is then exact to within (closing speed x 0.05 s).

In-process use (tests, end-to-end runs of the service)::

    async with start_plant("config/scenarios/head_on.toml", speedup=50,
                           mavlink=["tcpin:127.0.0.1:0"], ais_udp=("127.0.0.1", port)) as h:
        url = h.client_urls[0]          # "tcp:127.0.0.1:<free port>"
        await h.wait_sim_time(10.0, timeout_s=5.0)
        ...
    # leaving the block stops the plant, closes every socket and writes the summary
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from pathlib import Path
from typing import Any, AsyncIterator, Callable, Iterable, Sequence

from protocols.mavlink.endpoints import Endpoint, EndpointSpec, open_endpoint, parse_url

from sim.mavlink_vehicle import MavlinkVehicle
from sim.runner_util import (  # noqa: F401  (parse_*, RunnerStats and _nmea_lines_of are imported from here)
    RunnerStats, _AisUdpProtocol, _chunks, _client_url, _nmea_lines_of, _open_recorder, _summary_of,
    _write_json, nmea_datagrams, parse_hostport, parse_speedup,
)

log = logging.getLogger(__name__)

DEFAULT_MAVLINK = ("tcpin:127.0.0.1:5760",)
MAX_BATCH_WALL_S = 0.02        # at most this much stepping before yielding to the loop
MAX_MODE_SLICE_S = 0.001       # "max" speed: yield to the loop at least this often (wall time)
UDP_MAX_DATAGRAM = 1024        # AIS datagrams and MAVLink-over-UDP chunks stay below this


class PlantRunner:
    """Runs one scenario: plant + MAVLink vehicle + endpoints + AIS UDP + records."""

    def __init__(self, scenario: Any, *, speedup: float | str | None = 1.0,
                 mavlink: Sequence[str | EndpointSpec] = DEFAULT_MAVLINK,
                 ais_udp: str | tuple[str, int] | None = None,
                 log_path: str | Path | None = None, summary_path: str | Path | None = None,
                 system_id: int = 1, component_id: int = 1, ais_vessel_always: bool = False,
                 step_s: float | None = None, duration_s: float | None = None,
                 seed: int | None = 0, plant: Any = None,
                 record_sample_s: float = 0.1, wait_for_client_s: float | None = None,
                 signing_key: bytes | None = None, signing_allow_unsigned: bool = False) -> None:
        from sim.plant import Plant
        from sim.scenario import load_scenario

        if isinstance(scenario, (str, Path)):
            scenario = load_scenario(scenario)
        self.scenario = scenario
        info = getattr(scenario, "scenario", None)
        self.step_s = float(step_s if step_s is not None else getattr(info, "step_s", 0.05))
        if not self.step_s > 0:
            raise ValueError("step_s must be > 0")
        self.duration_s = float(duration_s if duration_s is not None else getattr(info, "duration_s", math.inf))
        self.speedup = parse_speedup(speedup)
        self.mavlink_specs = [parse_url(u) if isinstance(u, str) else u for u in mavlink]
        self.ais_udp = parse_hostport(ais_udp) if ais_udp is not None else None
        self.log_path = Path(log_path) if log_path else None
        self.summary_path = Path(summary_path) if summary_path else None
        if plant is None:
            import numpy as np

            plant = Plant(scenario, step_s=self.step_s, rng=np.random.default_rng(seed))
        self.plant = plant
        self.vehicle = MavlinkVehicle(plant, system_id=system_id, component_id=component_id,
                                      ais_vessel_always=ais_vessel_always,
                                      signing_key=signing_key, signing_allow_unsigned=signing_allow_unsigned,
                                      links=range(len(self.mavlink_specs)))
        self.vehicle.register_param("SIM_SPEEDUP", lambda: -1.0 if self.speedup is None else self.speedup,
                                    self._set_speedup)
        self.endpoints: list[Endpoint] = []
        self.stats = RunnerStats()
        self.summary: dict | None = None
        self.done = asyncio.Event()
        self._stop = asyncio.Event()
        self._ais_transport: asyncio.DatagramTransport | None = None
        self._recorder: Any = None
        self._task: asyncio.Task | None = None
        self._waiters: list[tuple[float, asyncio.Future]] = []
        self._step_hooks: list[Callable[[Any], None]] = []
        self._pred_futures: set[asyncio.Future] = set()
        # ground-truth statistics (min separations) are sampled every record_sample_s of sim time
        self._record_every = max(1, int(round(float(record_sample_s) / self.step_s)))
        self._closed = False
        # like ArduPilot SITL ("Waiting for connection"): do not start the clock until a MAVLink peer
        # is connected (bounded: after this many wall seconds the run starts anyway)
        self.wait_for_client_s = wait_for_client_s
        self._repace = False
        self.error: BaseException | None = None     # set if the run task died (see start_plant)

    # ----------------------------------------------------------------------------- properties
    @property
    def t_s(self) -> float:
        return float(self.plant.t_s)

    @property
    def ports(self) -> list[int]:
        """Local port of every MAVLink endpoint, in the order given (free ports resolved)."""
        return [ep.local_port for ep in self.endpoints]

    @property
    def client_urls(self) -> list[str]:
        """A connection string a local peer uses to reach each endpoint (e.g. ``tcp:127.0.0.1:P``)."""
        return [_client_url(ep) for ep in self.endpoints]

    def add_step_hook(self, fn: Callable[[Any], None]) -> None:
        """Call ``fn(runner)`` after every plant step (tests: sample the ground truth)."""
        self._step_hooks.append(fn)

    # ------------------------------------------------------------------------------- lifecycle
    async def start(self) -> None:
        """Open the endpoints, the AIS socket and the records (the plant does not move yet)."""
        loop = asyncio.get_running_loop()
        try:
            for i, spec in enumerate(self.mavlink_specs):
                ep = await open_endpoint(spec, self._make_on_data(i))
                self.endpoints.append(ep)
            if self.ais_udp is not None:
                tr, _ = await loop.create_datagram_endpoint(lambda: _AisUdpProtocol(self),
                                                            remote_addr=self.ais_udp)
                self._ais_transport = tr
            self._recorder = _open_recorder(self.scenario, self.plant, self.log_path)
        except BaseException:
            await self._close_io()
            raise
        self._flush()

    def _make_on_data(self, index: int) -> Callable[[bytes, str], None]:
        def on_data(data: bytes, peer: str) -> None:
            self.vehicle.receive(data, f"{index}/{peer}", link=index)
            self._flush()
        return on_data

    def _set_speedup(self, value: float) -> bool:
        """SIM_SPEEDUP (as ArduPilot SITL): > 0 sets the factor, -1 = as fast as possible."""
        if value == -1.0:
            self.speedup = None
        elif value > 0 and math.isfinite(value):
            self.speedup = float(value)
        else:
            return False
        self._repace = True
        return True

    def request_stop(self) -> None:
        self._stop.set()

    async def run(self) -> dict | None:
        """Step until the end of the scenario (or :meth:`request_stop`); returns the summary."""
        loop = asyncio.get_running_loop()
        if self.wait_for_client_s:
            await self._wait_for_client(self.wait_for_client_s)
        wall_start = loop.time()
        sim_start = self.t_s
        try:
            await self._run_loop()
        finally:
            self.stats.wall_s += loop.time() - wall_start
            self.stats.sim_s += self.t_s - sim_start
            self.summary = self._finish()
            self.done.set()
            for _, fut in self._waiters:
                if not fut.done():
                    fut.set_result(False)
            for fut in list(self._pred_futures):
                if not fut.done():
                    fut.set_result(False)
        return self.summary

    async def _wait_for_client(self, timeout_s: float) -> bool:
        """Hold the clock until some endpoint has a peer, a stop is requested, or ``timeout_s``."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while loop.time() < deadline and not self._stop.is_set():
            if any(ep.peer_count > 0 for ep in self.endpoints):
                return True
            await asyncio.sleep(0.01)
        log.warning("no MAVLink peer after %.1f s: starting anyway", timeout_s)
        return False

    def _at_end(self) -> bool:
        return self.t_s + 1e-9 >= self.duration_s or self._stop.is_set()

    async def _run_loop(self) -> None:
        """Alternate between paced and max stepping when SIM_SPEEDUP changes mid-run."""
        while not self._at_end():
            self._repace = False
            if self.speedup is None:
                await self._run_max()
            else:
                await self._run_paced(self.speedup)

    async def _run_max(self) -> None:
        loop = asyncio.get_running_loop()
        while not self._at_end() and not self._repace:
            t0 = loop.time()
            while not self._at_end():
                self._step()
                if loop.time() - t0 >= MAX_MODE_SLICE_S:
                    break
            await asyncio.sleep(0)   # let the peers' bytes in (replies go out at once)

    async def _run_paced(self, speedup: float) -> None:
        loop = asyncio.get_running_loop()
        wall0, sim0 = loop.time(), self.t_s
        step = self.step_s
        while not self._at_end() and not self._repace:
            now = loop.time()
            target = sim0 + (now - wall0) * speedup
            batch_start = now
            while self.t_s + 0.5 * step <= target and not self._at_end():
                self._step()
                if loop.time() - batch_start > MAX_BATCH_WALL_S:
                    if self.t_s + step < target:   # still behind: drop the debt, keep real-time pacing
                        self.stats.overruns += 1
                        wall0, sim0 = loop.time(), self.t_s
                    break
            delay = (self.t_s + step - sim0) / speedup - (loop.time() - wall0)
            if self._stop.is_set():
                break
            try:
                await asyncio.wait_for(self._stop.wait(), timeout=max(delay, 0.0)) if delay > 0.002 \
                    else await asyncio.sleep(0)
            except asyncio.TimeoutError:
                pass

    def _step(self) -> None:
        self.plant.step(self.step_s)
        self.stats.steps += 1
        reports = self.plant.ais_due(self.t_s)
        if reports:
            reports = list(reports)
            self.stats.ais_reports += len(reports)
            self._send_ais_udp(reports)
            self.vehicle.push_ais(reports)
        self.vehicle.update()
        self._flush()
        if self._recorder is not None and self.stats.steps % self._record_every == 0:
            try:
                self._recorder.step(self.plant)
            except Exception:
                log.exception("record writer failed; logging disabled")
                self._recorder = None
        for hook in self._step_hooks:
            hook(self)
        if self._waiters:
            t = self.t_s
            keep = []
            for when, fut in self._waiters:
                if fut.done():
                    continue
                if t + 1e-9 >= when:
                    fut.set_result(True)
                else:
                    keep.append((when, fut))
            self._waiters = keep

    def _flush(self) -> None:
        """Each endpoint gets its own link's frames (telemetry at that link's rates, replies to its
        peers, broadcasts, frames routed to it from other links)."""
        for index, frames in self.vehicle.drain_links().items():
            if not isinstance(index, int) or index >= len(self.endpoints):
                continue
            ep = self.endpoints[index]
            if ep.spec.kind in ("udpin", "udpout"):
                for chunk in _chunks(frames, UDP_MAX_DATAGRAM):
                    ep.send(chunk)
            else:
                ep.send(b"".join(frames))

    def _send_ais_udp(self, reports: Iterable[Any]) -> None:
        tr = self._ais_transport
        if tr is None:
            return
        for dgram in nmea_datagrams(reports, UDP_MAX_DATAGRAM):
            try:
                tr.sendto(dgram)
                self.stats.ais_datagrams += 1
            except Exception:
                self.stats.ais_send_errors += 1

    def _finish(self) -> dict | None:
        summary = None
        rec = self._recorder
        self._recorder = None
        if rec is not None:
            try:
                summary = rec.close(self.plant)
            except Exception:
                log.exception("closing the record writer failed")
        if summary is None:
            summary = _summary_of(self.scenario, self.plant)
        if isinstance(summary, dict):
            summary.setdefault("runner", {
                "steps": self.stats.steps, "overruns": self.stats.overruns,
                "sim_s": round(self.stats.sim_s, 3), "wall_s": round(self.stats.wall_s, 3),
                "speedup": self.speedup if self.speedup is not None else "max",
                "ais_reports": self.stats.ais_reports, "ais_datagrams": self.stats.ais_datagrams,
                "mavlink_in": self.vehicle.stats.messages_in, "mavlink_out": self.vehicle.stats.messages_out,
                "mavlink_rejected": dict(self.vehicle.stats.rejected),
                "codec": self.vehicle.codec_stats,
            })
        if self.summary_path is not None and summary is not None:
            _write_json(self.summary_path, summary)
        return summary

    async def _close_io(self) -> None:
        for ep in self.endpoints:
            try:
                await ep.close()
            except Exception:
                log.exception("closing %s failed", ep.spec.url)
        self.endpoints = []
        if self._ais_transport is not None:
            self._ais_transport.close()
            self._ais_transport = None

    async def stop(self, timeout_s: float = 5.0) -> dict | None:
        """Stop stepping (if a run task is going), close every socket; returns the summary."""
        self.request_stop()
        if self._task is not None and not self._task.done():
            try:
                await asyncio.wait_for(asyncio.shield(self._task), timeout_s)
            except (asyncio.TimeoutError, Exception):
                self._task.cancel()
                with contextlib.suppress(BaseException):
                    await self._task
        if not self._closed:
            self._closed = True
            await self._close_io()
        if self._task is not None and self._task.done() and not self._task.cancelled():
            exc = self._task.exception()
            if exc is not None and self.error is None:
                log.error("the plant run failed: %r", exc)
                self.error = exc
        return self.summary

    def start_background(self) -> asyncio.Task:
        """Run :meth:`run` as a task (used by :func:`start_plant`)."""
        self._task = asyncio.get_running_loop().create_task(self.run(), name="sim plant")
        return self._task

    # -------------------------------------------------------------------------- test helpers
    async def wait_sim_time(self, t_s: float, timeout_s: float = 10.0) -> bool:
        """Wait (bounded in wall time) until the simulated clock reaches ``t_s``; False on timeout
        or if the run ended first."""
        if self.t_s + 1e-9 >= t_s:
            return True
        if self.done.is_set():
            return False
        fut = asyncio.get_running_loop().create_future()
        self._waiters.append((float(t_s), fut))
        try:
            return await asyncio.wait_for(fut, timeout_s)
        except asyncio.TimeoutError:
            return False

    async def wait_for(self, predicate: Callable[[], bool], *, sim_timeout_s: float = 60.0,
                       wall_timeout_s: float = 10.0) -> bool:
        """Wait until ``predicate()`` holds, checking after every plant step; bounded in both
        simulated and wall time."""
        if predicate():
            return True
        if self.done.is_set():
            return False
        loop = asyncio.get_running_loop()
        deadline_sim = self.t_s + sim_timeout_s
        deadline_wall = loop.time() + wall_timeout_s
        fut = loop.create_future()

        def hook(_r: Any) -> None:
            if fut.done():
                return
            try:
                ok = predicate()
            except Exception as exc:   # surface the test's bug
                fut.set_exception(exc)
                return
            if ok:
                fut.set_result(True)
            elif self.t_s >= deadline_sim:
                fut.set_result(False)

        self._step_hooks.append(hook)
        self._pred_futures.add(fut)
        try:
            return await asyncio.wait_for(fut, max(deadline_wall - loop.time(), 0.0))
        except asyncio.TimeoutError:
            return False
        finally:
            self._step_hooks.remove(hook)
            self._pred_futures.discard(fut)


# --------------------------------------------------------------------------- context manager
@contextlib.asynccontextmanager
async def start_plant(scenario: Any, *, speedup: float | str | None = 20.0,
                      mavlink: Sequence[str] = ("tcpin:127.0.0.1:0",),
                      ais_udp: str | tuple[str, int] | None = None, **kwargs: Any
                      ) -> AsyncIterator[PlantRunner]:
    """Start a plant in this process (free ports with ``:0``) and yield its runner as the handle:
    ``.ports``, ``.client_urls``, ``.plant``, ``.vehicle``, ``.stats``, ``.done``, ``.summary``,
    ``await .wait_sim_time(t)``, ``await .wait_for(pred)``, ``await .stop()``.  Leaving the block
    stops the plant and closes every socket (bounded); if the plant's run task died meanwhile, that
    error is raised (as a RuntimeError from it) when the block is left normally."""
    runner = PlantRunner(scenario, speedup=speedup, mavlink=mavlink, ais_udp=ais_udp, **kwargs)
    await runner.start()
    runner.start_background()
    try:
        yield runner
    except BaseException:
        await runner.stop()
        raise
    await runner.stop()
    if runner.error is not None:      # the plant died under the test: do not pass silently
        raise RuntimeError("the plant run task failed") from runner.error


__all__ = ["PlantRunner", "RunnerStats", "start_plant", "parse_speedup", "parse_hostport"]
