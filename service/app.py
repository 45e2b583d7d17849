"""The avoidance daemon: asyncio wiring of link, tracks, decision core, guidance and Zenoh.

Shaped like uvicorn's server: **startup** (records, Zenoh, MAVLink link, NMEA UDP listener, a
warm-up of ``decide()``), **main loop** (the decision cycle on autopilot time), **bounded shutdown**
(SIGINT/SIGTERM or :meth:`ColavService.request_stop`: stop commanding, hand control back to the mode
the service took it from, close Zenoh - all within ``guidance.shutdown_timeout_s`` wall seconds).

Data flow per cycle (paper Fig 6: sensors -> collision avoidance -> tracking controller, re-planned
every cycle as in Fig 7)::

    MAVLink telemetry --> AutopilotClock, OwnShipEstimator --+
    AIS_VESSEL / NMEA / Zenoh tracks_in --> TrackTable ------+--> decide() --> Guidance --> commands
                                                                               |           (MAVLink)
                                                      decisions.jsonl, Zenoh <-+

* The cycle is scheduled in autopilot time (``decision.rate_hz``): each incoming stamped message
  (GLOBAL_POSITION_INT, ATTITUDE, SYSTEM_TIME) advances the clock; when a period has passed, the
  decision task wakes.  By default ``decide()`` runs inline on the event loop (a few ms; the GIL
  hand-over to a worker thread cost more than it saved, see docs/bench_service_loop.md): reads wait
  for the call to return, which delays a message arriving mid-decision by the decide() time.
  ``decision.run_in_thread = true`` puts it on one worker thread so the link keeps reading.
* Every stamped message also ticks the guidance (setpoint streaming in autopilot time); a wall-time
  ticker drives command timeouts and the link watchdog's view when telemetry stops.
* Every decision is appended to ``<records.dir>/decisions.jsonl`` (one JSON object per line: own
  ship, targets, the decision, the guidance state and the commanded setpoint) - the input of
  ``usv-colav report``.  The file rotates by size (``records.max_file_mb``, ``records.backups``;
  ``service.records``).

The class is split along its responsibilities: this module (start-up, the main loop, the decision
cycle, the return-to-leg probe, bounded shutdown), ``service.app_inputs`` (the MAVLink / NMEA / Zenoh
input handlers) and ``service.app_outputs`` (command execution, decisions.jsonl, Zenoh messages).

For tests and the lead's end-to-end runs the service is constructible with injected parts::

    svc = ColavService(cfg, decide_fn=fake_decide)      # or link=/publisher= fakes
    task = asyncio.create_task(svc.run())
    ...; svc.request_stop(); await task
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import dataclasses
import functools
import inspect
import logging
import math
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from protocols.netutil import cancel_and_wait
from protocols.nmea import AisIngest
from service.clock import AutopilotClock, CycleScheduler
from service.cyclelog import decide_inputs
from service.config import ROVER_MODE_NAMES, ColavConfig
from service.decision.types import Decision, DecisionSettings, OwnShip, Target
from service.guidance import (
    DecisionMade, Guidance, ShutdownRequested, State, Tick, VelocitySetpoint, settings_from_config,
)
from service.link import AutopilotLink
from service.modewatch import ModeWatch
from service.operator import Notices
from service.ownship import OwnShipEstimator
from service.publish import NullPublisher, ZenohPublisher
from service.records import RotatingJsonl
from service.plausibility import OwnShipGate, rejections, write_rejections
from service.trackpolicy import notice_texts, table_from_config
from service.tracks import TrackTable, within_range
from service.app_inputs import InputHandlers, NmeaProtocol
from service.app_outputs import Outputs, utc_iso as _utc_iso, version as _version
from service.app_return import ReturnToLeg

log = logging.getLogger("usv_colav.app")

DecideFn = Callable[[OwnShip, list, DecisionSettings], Decision]


@dataclass
class ServiceStats:
    cycles: int = 0
    decisions: int = 0
    decide_errors: int = 0
    no_own_ship: int = 0
    busy_skips: int = 0              # a cycle came due while the previous one was pending or running
    late_cycles: int = 0             # ... while the previous one was still running (it runs late)
    lost_cycles: int = 0             # ... while one was already pending (coalesced: one cycle lost)
    records_written: int = 0
    record_errors: int = 0
    record_rotations: int = 0        # decisions file rotated by size (records.max_file_mb)
    record_rotate_errors: int = 0    # ... rotations the file system refused (logged; the log goes on)
    publish_errors: int = 0
    nmea_datagrams: int = 0
    nmea_events: int = 0
    external_tracks: int = 0
    ais_vessel: int = 0
    reboots: int = 0
    setpoints: int = 0
    mode_commands: int = 0
    statustexts: int = 0
    speed_clamped: int = 0           # decisions above WP_SPEED (the autopilot would clamp)
    mission_advances: int = 0        # hand-backs past the leg's waypoint: next item made current
    slow_approach_cycles: int = 0    # cycles on a slowed course for the last waypoint (way not yet clear)
    stand_on_arrivals: int = 0       # cycles standing on, slowed, abreast of the last waypoint (Rule 17(a)(ii))
    return_avoid_cycles: int = 0     # cycles avoiding from the way back to the last waypoint (not clear)
    bow_crossing_holds: int = 0      # cycles holding the avoidance course: the way back crosses a bow (Rule 15)
    port_return_waits: int = 0       # cycles the return to the leg waited for a vessel crossing from port (Rule 17(c))
    waypoint_stops: int = 0          # cycles stopped at the last waypoint, a speed reduction held (Rule 8(e))
    decide_time_ms_max: float = 0.0
    decide_time_ms_sum: float = 0.0




WARM_UP_SLOW_S = 8.0   # loading cached kernels takes ~1 s (6 s on a machine loaded 6x); compiling 8-40 s
COMPILING_NOTE = ("still warming up: compiling the decision kernels once for this machine (cold numba "
                  "cache), ~8 s on 2 idle cores, up to ~40 s when they are busy; cached afterwards "
                  "('make venv' and 'usv-colav warm-up' do it ahead)")


def _kernels_cold() -> bool:
    """``service.decision.kernels_cold()``; False when that cannot be told (then the timeout says it)."""
    try:
        from service import decision

        return decision.kernels_cold()
    except Exception:  # pragma: no cover - a look at numba's cache failed: the slow warm-up still says it
        log.exception("event=warm_up_cache_check_failed")
        return False


class ColavService(InputHandlers, Outputs, ReturnToLeg):
    """The daemon.  ``await run()`` until :meth:`request_stop` (or a signal, if installed)."""

    def __init__(self, config: ColavConfig, *, decide_fn: DecideFn | None = None,
                 link: AutopilotLink | None = None, publisher=None,
                 wall: Callable[[], float] = time.monotonic, utc: Callable[[], float] = time.time,
                 install_signals: bool = False, warm_up: bool = True) -> None:
        self.cfg = config
        if decide_fn is None:
            from service.decision import decide as decide_fn  # noqa: N813
        self.decide_fn: DecideFn = decide_fn
        self.wall = wall
        self.utc = utc
        self.install_signals = install_signals
        self.warm_up = warm_up
        self.stats = ServiceStats()
        self.settings = config.decision_settings()      # the own hull in the clearance
        self._clamped_settings: tuple | None = None   # ((settings, WP_SPEED), clamped settings)
        self.clock = AutopilotClock()
        self.scheduler = CycleScheduler(1.0 / config.decision.rate_hz)
        v = config.vessel
        origin = (v.origin_lat_deg, v.origin_lon_deg) if v.origin_lat_deg is not None else None
        self.ownship = OwnShipEstimator(v.length_m, v.beam_m, origin=origin, max_speed_mps=v.max_speed_mps,
                                        max_accel_mps2=v.max_accel_mps2, noise_m=v.fix_noise_m)
        self._own_gate = OwnShipGate()
        self.tracks: TrackTable = table_from_config(config, self.ownship.frame)
        self.guidance = Guidance(settings_from_config(config.guidance, config.mavlink, ROVER_MODE_NAMES))
        self.modewatch = ModeWatch(config.guidance.mode_confirm_s)   # heartbeats to believe (issue 10)
        self.notices = Notices()                                     # rate-limited operator texts
        self.link = link if link is not None else AutopilotLink(
            config.mavlink, on_message=self._on_mavlink, on_event=self._on_link_event, wall=wall)
        if link is not None and getattr(link, "_on_message", None) is None:
            link._on_message = self._on_mavlink
            link._on_event = self._on_link_event
        if publisher is not None:
            self.publisher = publisher
        elif config.zenoh.enabled:
            self.publisher = ZenohPublisher(config.zenoh, v.name, on_external=self._on_external)
        else:
            self.publisher = NullPublisher()
        self._ais: dict[Any, AisIngest] = {}
        self._nmea_transport: asyncio.DatagramTransport | None = None
        self.nmea_port: int | None = None
        self._stop = asyncio.Event()
        self._cycle_due = asyncio.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._executor: concurrent.futures.ThreadPoolExecutor | None = None
        self._records: RotatingJsonl | None = None
        self._records_cfg = config.records
        self.records_dir: Path | None = Path(config.records.dir) if config.records.dir else None
        self.decisions_path: Path | None = (self.records_dir / config.records.decisions_file
                                            if self.records_dir else None)
        self.seq = 0
        self.started = asyncio.Event()
        self.stopped = asyncio.Event()
        self.last_decision: Decision | None = None
        self.last_own: OwnShip | None = None
        self.last_setpoint: VelocitySetpoint | None = None
        self.reference: tuple[float, float] | None = None   # (course_rad, speed_mps) of the mission
        # encounter memory between decisions (service.decision.memory): passed to decide() and taken
        # back from Decision.memory every cycle; a decide_fn without a ``memory`` parameter is stateless
        self.memory = None
        self.leg = None                      # the mission leg at takeover (service.returnleg)
        self._nav: tuple | None = None       # last NAV_CONTROLLER_OUTPUT in AUTO:
        #                                      (t_s, wp_dist_m, target_bearing_rad, nav_bearing_rad)
        self._mission_item: tuple | None = None   # last MISSION_CURRENT in AUTO: (t_s, seq, total)
        self._leg_item: tuple | None = None       # (seq, total) of the leg's waypoint at takeover
        self._advanced_from: int | None = None    # the item last advanced past (once per item)
        self._intent: tuple | None = None    # (t_s, course_rad, turning_rad): the course AUTO is turning to,
        #                                      used while the course over ground is more than turning_rad off
        #                                      (INTENT_TURNING_RAD from NAV_CONTROLLER_OUTPUT; 0 after a hand-back)
        self._slowing = False                # the last cycle flew a slowed approach to the last waypoint
        self._arrived_stand_on = False       # ... or stood on, slowed, abreast of it (``_stand_on_arrival``)
        self._on_track = True
        self._to_waypoint = False            # the return course is straight for the leg's waypoint
        self._steady = False                 # ... and the boat's course is on it (app_return.STEADY_RAD)
        self._inputs: dict | None = None     # the decide() call whose decision was taken (service.cyclelog)
        try:
            self._decide_has_memory = "memory" in inspect.signature(self.decide_fn).parameters
        except (TypeError, ValueError):
            self._decide_has_memory = False
        self._status_dirty = True
        self._last_state = self.guidance.state
        self._last_reason = self.guidance.reason
        self._tasks: list[asyncio.Task] = []
        self._deciding = False
        self.exit_code = 0

    # -- public control ---------------------------------------------------------------------------
    def request_stop(self) -> None:
        """Ask the service to stop (safe from any thread and from signal handlers)."""
        loop = self._loop
        if loop is not None and not loop.is_closed():
            try:
                loop.call_soon_threadsafe(self._stop.set)
                return
            except RuntimeError:
                pass
        self._stop.set()

    def now_s(self) -> float:
        t = self.clock.now_s
        return 0.0 if t is None else t

    def status_dict(self) -> dict:
        """The service's state for an embedder (docs/service.md): the Zenoh status's facts and more
        (``state_since_s`` as the status says it: ``Outputs._state_since_s``)."""
        g = {**self.guidance.status(), "state_since_s": self._state_since_s()}
        return {"vessel": self.cfg.vessel.name, "autopilot_time_s": self.clock.now_s,
                "link_up": bool(self.link.alive), "guidance": g, "tracks": len(self.tracks),
                "stats": dataclasses.asdict(self.stats), "link": self.link.stats.as_dict(),
                "publish": self.publisher.stats.as_dict(), "tracks_stats": dict(self.tracks.stats),
                "clock_rate": self.clock.rate, "wp_speed_mps": self.link.wp_speed_mps,
                "guided_speed_limit_mps": getattr(self.link, "guided_speed_limit_mps", None)}

    # -- lifecycle --------------------------------------------------------------------------------
    async def run(self) -> int:
        self._loop = asyncio.get_running_loop()
        try:
            await self._startup()
        except Exception as exc:
            log.error("event=startup_failed error=%r", exc)
            self.exit_code = 1
            await self._shutdown(handback=False)
            return self.exit_code
        self.started.set()
        log.info("event=started vessel=%s mavlink=%s nmea_port=%s zenoh=%s records=%s version=%s "
                 "safety_radius_m=%.1f hull_radius_m=%.1f", self.cfg.vessel.name, self.cfg.mavlink.url,
                 self.nmea_port, self.cfg.zenoh.enabled, self.decisions_path, _version(),
                 self.settings.safety_radius_m, self.cfg.vessel.hull_radius_m)
        try:
            await self._main_loop()
        finally:
            await self._shutdown(handback=True)
        return self.exit_code

    async def _startup(self) -> None:
        if self.install_signals:
            for sig in (signal.SIGINT, signal.SIGTERM):
                try:
                    self._loop.add_signal_handler(sig, self.request_stop)
                except (NotImplementedError, RuntimeError):  # pragma: no cover - non-POSIX
                    signal.signal(sig, lambda *_: self.request_stop())
        if self.decisions_path is not None:
            rc = self._records_cfg
            self._records = RotatingJsonl(self.decisions_path, int(rc.max_file_mb * 1e6), rc.backups).open()
        self._executor = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="decide")
        try:   # Zenoh first: subscribers can join while the kernels warm up, before the first decision
            await self.publisher.start()
        except Exception as exc:  # Zenoh is best-effort
            log.warning("event=zenoh_start_failed error=%r", exc)
        if self.warm_up:
            cold = await self._loop.run_in_executor(self._executor, _kernels_cold)
            if cold:     # numba's on-disk cache is cold: say what takes so long, before it does
                log.warning("event=warm_up_compiling note=%r", COMPILING_NOTE)
            fut = self._loop.run_in_executor(self._executor, self._warm_up)
            try:
                await asyncio.wait_for(asyncio.shield(fut), WARM_UP_SLOW_S)
            except asyncio.TimeoutError:   # slow all the same (a loaded machine): say so once
                if not cold:
                    log.warning("event=warm_up_compiling note=%r", COMPILING_NOTE)
                await fut
        await self.link.start()
        hp = self.cfg.ais.nmea_host_port
        if hp is not None:
            tr, _ = await self._loop.create_datagram_endpoint(lambda: NmeaProtocol(self), local_addr=hp)
            self._nmea_transport = tr
            self.nmea_port = tr.get_extra_info("sockname")[1]

    def _warm_up(self) -> None:
        """The first decide() compiles/loads its kernels (~1 s); do it before the boat needs it."""
        try:
            from service.decision import decide, warmup

            # the kernels are shared: warm them even when decide() is wrapped (benchmarks, tests)
            log.info("event=warm_up seconds=%.2f", warmup(self.settings))
            if self.decide_fn is not decide:
                own = OwnShip(0.0, 0.0, 0.0, 3.0)
                self.decide_fn(own, [Target("warmup", 500.0, 5.0, math.pi, 3.0)], self.settings)
        except Exception:
            log.exception("event=warm_up_failed")

    async def _main_loop(self) -> None:
        loop = self._loop
        self._tasks = [loop.create_task(self._decision_task(), name="decision"),
                       loop.create_task(self._ticker_task(), name="ticker")]
        if not isinstance(self.publisher, NullPublisher):   # Zenoh off: no messages to build
            self._tasks.append(loop.create_task(self._publish_task(), name="publish"))
        stop = loop.create_task(self._stop.wait())
        try:
            done, _ = await asyncio.wait([stop, *self._tasks], return_when=asyncio.FIRST_COMPLETED)
            for t in done:
                if t is not stop and t.exception() is not None:
                    log.error("event=task_failed task=%s error=%r", t.get_name(), t.exception())
                    self.exit_code = 1
        finally:
            stop.cancel()

    async def _shutdown(self, handback: bool) -> None:
        t0 = self.wall()
        timeout = self.cfg.guidance.shutdown_timeout_s
        log.info("event=stopping state=%s", self.guidance.state.value)
        if handback and self.link is not None:
            self._execute(self.guidance.handle(ShutdownRequested(self.now_s(), self.wall())))
            while not self.guidance.handback_done and self.wall() - t0 < timeout:
                await asyncio.sleep(0.02)
                self._execute(self.guidance.handle(Tick(self.now_s(), self.wall())))
            if not self.guidance.handback_done:
                log.warning("event=handback_timeout state=%s", self.guidance.state.value)
                self.link.send_statustext("COLAV: stopped, hand-back unconfirmed", 2)
        await cancel_and_wait(self._tasks)
        self._tasks = []
        if self._nmea_transport is not None:
            self._nmea_transport.close()
        try:
            self._publish_status(force=True)
            remaining = max(0.5, timeout - (self.wall() - t0))
            await asyncio.wait_for(self.publisher.close(min(remaining, 3.0)), remaining + 0.5)
        except Exception as exc:
            log.warning("event=zenoh_close_failed error=%r", exc)
        try:
            await self.link.close()
        except Exception as exc:
            log.warning("event=link_close_failed error=%r", exc)
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)
        write_rejections(self.records_dir, self)
        if self._records is not None:
            self._records.close()
            self._records = None
        self.stopped.set()
        n = max(1, self.stats.decisions)
        log.info("event=stopped wall_s=%.2f state=%s cycles=%d decisions=%d skipped_periods=%d busy=%d "
                 "decide_ms_mean=%.1f decide_ms_max=%.1f autopilot_s=%.1f rate=%.1f setpoints=%d "
                 "engagements=%d resumes=%d overrides=%d link_bad_bytes=%d", self.wall() - t0,
                 self.guidance.state.value, self.stats.cycles, self.stats.decisions,
                 self.scheduler.stats.skipped, self.stats.busy_skips, self.stats.decide_time_ms_sum / n,
                 self.stats.decide_time_ms_max, self.now_s(), self.clock.rate, self.stats.setpoints,
                 self.guidance.stats.engagements, self.guidance.stats.resumes, self.guidance.stats.overrides,
                 self.link.stats.bad_bytes)

    # -- tasks ----------------------------------------------------------------------------------------
    async def _decision_task(self) -> None:
        while True:
            await self._cycle_due.wait()
            self._cycle_due.clear()
            await self._cycle()

    async def _ticker_task(self) -> None:
        """Wall-time tick: command timeouts and retries when telemetry is quiet."""
        while True:
            await asyncio.sleep(0.05)
            if not self.guidance.tick_idle:              # (else the Tick would return [] and change nothing)
                self._execute(self.guidance.handle(Tick(self.now_s(), self.wall())))
            self._track_state()
            self._execute(self.notices.link_tick(self.wall()))
            if self.notices.check_due(self.now_s()):      # bursts of rejected input, once a minute
                self._execute(self.notices.rejections(rejections(self), self.now_s()))

    # -- the decision cycle ----------------------------------------------------------------------------
    def _effective_settings(self) -> DecisionSettings:
        wp = getattr(self.link, "guided_speed_limit_mps", None)
        s = self.settings
        if wp is not None and wp > s.min_speed_mps and wp < s.max_speed_mps:
            # Rover clamps guided speed to WP_SPEED; the same (frozen) object while neither changes, so
            # decide() validates it once (validate_settings remembers settings by identity)
            key = (s, float(wp))
            if self._clamped_settings is None or self._clamped_settings[0] != key:
                self._clamped_settings = (key, dataclasses.replace(s, max_speed_mps=float(wp)))
            return self._clamped_settings[1]
        return s

    async def _cycle(self) -> None:
        t_s = self.now_s()
        self.stats.cycles += 1
        own = self.ownship.state_at(t_s)
        self._execute(self._own_gate.check(own is not None, self.guidance.commanding))
        if own is None:
            self.stats.no_own_ship += 1
            return
        actual_own = own
        self.tracks.maybe_prune(t_s)     # at 1 Hz: tracks() skips stale reports by itself
        self._execute(notice_texts(self.tracks.pop_notices()))
        views = [v for v in self.tracks.tracks(t_s, geodetic=False)     # lat/lon: not used here
                 if within_range(v, own.north_m, own.east_m, self.cfg.tracks.max_range_m,
                                 self.settings.safety_radius_m)]
        targets = [v.to_target() for v in views]
        settings = self._effective_settings()
        own, back = self._reference_own(own, targets)
        self._deciding = True
        try:
            decision, used = await self._decide_with_return(own, back, targets, settings, t_s, actual_own)
            self._inputs = decide_inputs(used, targets, settings) if self._records is not None else None
        except Exception as exc:
            self.stats.decide_errors += 1
            log.error("event=decide_failed error=%r n_targets=%d", exc, len(targets))
            return
        finally:
            self._deciding = False
        self.stats.decisions += 1
        if self._decide_has_memory:
            self.memory = getattr(decision, "memory", None)
        self.tracks.note_assessments(decision.assessments, self.settings.dcpa_threshold_m, t_s)
        ms = decision.compute_time_s * 1000.0
        self.stats.decide_time_ms_max = max(self.stats.decide_time_ms_max, ms)
        self.stats.decide_time_ms_sum += ms
        wp = getattr(self.link, "guided_speed_limit_mps", None)
        if wp is not None and decision.speed_mps > wp + 1e-6:
            self.stats.speed_clamped += 1
        self.last_decision, self.last_own = decision, actual_own
        t_now = self.now_s()
        before = self.guidance.state
        self._execute(self.guidance.handle(DecisionMade(t_now, self.wall(), decision, on_track=self._on_track)))
        after = self.guidance.state
        if before is State.TRANSIT and after is State.ENGAGING:
            self._take_leg(own, t_s)          # the course decided about: mid-turn, the one AUTO turns to
        elif before is State.AVOID and after is State.RESUMING:
            self._note_hand_back(actual_own, t_s)
        self._track_state()
        seq = self.seq
        self.seq += 1
        publish = not isinstance(self.publisher, NullPublisher)
        if self._records is not None or publish:       # (lockstep campaigns: neither, nothing to format)
            latlon = self.ownship.frame.to_geodetic(own.north_m, own.east_m) if self.ownship.frame else (None, None)
            utc_iso = _utc_iso(self.utc())
            self._record(seq, t_s, actual_own, latlon, views, decision, utc_iso)
            if publish:
                self._publish_decision(decision, actual_own, seq, t_s, utc_iso, latlon)
        log.debug("event=decision seq=%d t_s=%.2f action=%s course_deg=%.1f speed_mps=%.2f state=%s targets=%d ms=%.1f",
                  seq, t_s, decision.action.value, math.degrees(decision.course_rad), decision.speed_mps,
                  self.guidance.state.value, len(targets), ms)

    async def _call_decide(self, own: OwnShip, targets: list, settings: DecisionSettings, t_s: float) -> Decision:
        fn = self.decide_fn
        if self._decide_has_memory:
            fn = functools.partial(self.decide_fn, memory=self.memory, now_s=t_s)
        return await self._run_decide(fn, own, targets, settings)

    async def _run_decide(self, fn, own: OwnShip, targets: list, settings: DecisionSettings):
        """``fn(own, targets, settings)`` on the decision worker thread (``decision.run_in_thread``) or
        inline (``_call_decide``, ``ReturnToLeg._call_unless_remembered``)."""
        if self.cfg.decision.run_in_thread:
            return await self._loop.run_in_executor(self._executor, fn, own, targets, settings)
        return fn(own, targets, settings)   # ~1-5 ms: inline is cheaper than a GIL hand-off (switch interval 5 ms)

def _finite(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


async def run_service(cfg: ColavConfig) -> int:
    """Run the daemon with signal handlers until SIGINT/SIGTERM (the CLI's ``run``)."""
    svc = ColavService(cfg, install_signals=True)
    return await svc.run()


__all__ = ["ColavService", "ServiceStats", "run_service"]
