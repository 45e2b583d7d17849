"""MAVLink link to the autopilot, as a companion computer, on the shared ``protocols.mavlink`` layer.

* Transport: :func:`protocols.mavlink.endpoints.open_endpoint` (pymavlink-style connection strings:
  ``tcp:HOST:PORT``, ``tcpin:``, ``udpin:``, ``udpout:``, ``/dev/ttyX,BAUD``); framing by one
  :class:`~protocols.mavlink.codec.MavCodec` per peer.  No blocking receive; bad bytes are counted by
  the codecs and never raise.
* Identity: our own sysid/compid (default 1/191 = MAV_COMP_ID_ONBOARD_COMPUTER), HEARTBEAT out at
  1 Hz as MAV_TYPE_ONBOARD_CONTROLLER / MAV_AUTOPILOT_INVALID.
* The autopilot is learned from its HEARTBEAT (autopilot != MAV_AUTOPILOT_INVALID, type surface boat
  or ground rover; or pinned with ``target_system``/``target_component``).  Its heartbeat is watched in
  wall time: lost after ``heartbeat_timeout_s``; the endpoint is reopened after ``reopen_after_s``
  (TCP clients also reconnect by themselves).
* On every (re)connect: MAV_CMD_SET_MESSAGE_INTERVAL for each configured stream (GLOBAL_POSITION_INT,
  ATTITUDE, VFR_HUD, SYSTEM_TIME, HEARTBEAT, AIS_VESSEL - ArduPilot sends AIS_VESSEL only when asked),
  and PARAM_REQUEST_READ of WP_SPEED (Rover clamps guided speed to it).
* Commands: COMMAND_LONG and await COMMAND_ACK with timeout and retries (``confirmation`` counts the
  retries, as the MAVLink command protocol asks); mode change confirmed by the ACK *and* the
  heartbeat's custom_mode; STATUSTEXT (chunked at 50 chars with id/chunk_seq, ASCII);
  SET_POSITION_TARGET_GLOBAL_INT velocity setpoints (type_mask 3527 = velocity only,
  MAV_FRAME_GLOBAL_INT, ``vx = v cos(course)``, ``vy = v sin(course)`` in NED from the compass course).

Every message from the autopilot's system is handed to ``on_message(msg, wall_s)``; everything is
counted in :class:`LinkStats`.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from typing import Callable

from protocols.mavlink import mav
from protocols.mavlink.codec import MavCodec
from protocols.mavlink.endpoints import Endpoint, open_endpoint, parse_url
from protocols.mavlink.signing import signer_from_config
from protocols.netutil import cancel_and_wait
from service.linkstats import (  # noqa: F401
    LinkStats, ascii_text, set_mode_confirmed, silence_reason, statustext_chunks, velocity_ned, warn_silent,
)

log = logging.getLogger("usv_colav.link")

VELOCITY_ONLY_TYPE_MASK = 3527   # ignore position (1|2|4), accel (64|128|256), yaw (1024), yaw rate (2048)
AUTOPILOT_TYPES = frozenset({mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_TYPE_GROUND_ROVER})
# what only the pinned autopilot (sysid *and* compid) may tell us (issue 10, build 4)
AUTOPILOT_ONLY = frozenset({"HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "SYSTEM_TIME",
                            "HOME_POSITION", "COMMAND_ACK", "PARAM_VALUE", "AIS_VESSEL"})
NO_AUTOPILOT_REPEAT_S = 30.0    # the "no autopilot" WARNING repeats this often while it lasts

OnMessage = Callable[[object, float], None]
OnLinkEvent = Callable[[str], None]


class AutopilotLink:
    """One MAVLink link to one autopilot.  ``await start()``, then use; ``await close()`` at the end."""

    def __init__(self, cfg, *, on_message: OnMessage | None = None, on_event: OnLinkEvent | None = None,
                 wall: Callable[[], float] = time.monotonic, opener=open_endpoint) -> None:
        self.cfg = cfg
        # ``opener(url, on_data) -> Endpoint`` (awaitable): the transport; injected by the campaign's
        # lockstep runner (an in-memory endpoint on a virtual clock), sockets otherwise
        self._opener = opener
        self.url = cfg.url
        parse_url(self.url)
        self.system_id = cfg.system_id
        self.component_id = cfg.component_id
        self._on_message = on_message
        self._on_event = on_event
        self.wall = wall
        self.stats = LinkStats()
        # MAVLink 2 signing (mavlink.signing.key_file): everything we send is signed, unsigned or badly
        # signed input is dropped and counted by reason (protocols.mavlink.signing)
        self.signer = signer_from_config(getattr(cfg, "signing", None))
        self._tx = MavCodec(self.system_id, self.component_id, self.signer)
        self._rx: dict[str, MavCodec] = {}
        self._retired_bad = 0
        self.endpoint: Endpoint | None = None
        self.target_system: int = cfg.target_system
        self.target_component: int = cfg.target_component
        self._pinned = cfg.target_system != 0
        self.alive = False
        self.last_heartbeat_wall: float | None = None
        self.custom_mode: int | None = None
        self.base_mode: int = 0
        self.vehicle_type: int | None = None
        self.wp_speed_mps: float | None = None
        self.params: dict[str, float] = {}
        self.stream_results: dict[str, int | None] = {}
        self._ack_waiters: dict[int, list[asyncio.Future]] = {}
        self._cmd_locks: dict[int, asyncio.Lock] = {}
        self._param_waiters: dict[str, list[asyncio.Future]] = {}
        self._mode_waiters: list[tuple[int, asyncio.Future]] = []
        self._tasks: list[asyncio.Task] = []
        self._connect_task: asyncio.Task | None = None
        self._statustext_id = 0
        self._closed = False
        self._started = False
        self.connected_event = asyncio.Event()
        self._started_wall: float | None = None
        self._warned_wall: float | None = None

    # -- lifecycle ----------------------------------------------------------------------------------
    async def start(self) -> None:
        try:
            self.endpoint = await self._opener(self.url, self._on_data)
        except OSError as exc:
            if parse_url(self.url).kind != "serial":
                raise
            # a USB serial adapter may enumerate after the companion computer boots: keep running
            # (no link) and let the watchdog reopen it every reopen_after_s
            self.endpoint = None
            log.warning("event=link_open_failed url=%s error=%s retry_every_s=%.0f", self.url, exc,
                        self.cfg.reopen_after_s)
        loop = asyncio.get_running_loop()
        self._tasks = [loop.create_task(self._heartbeat_loop(), name="link heartbeat"),
                       loop.create_task(self._watchdog_loop(), name="link watchdog")]
        self._started = True
        self._started_wall = self.wall()
        log.info("event=link_open url=%s sysid=%d compid=%d signing=%s", self.url, self.system_id,
                 self.component_id, "off" if self.signer is None else
                 f"on link_id={self.signer.state.link_id} allow_unsigned={self.signer.allow_unsigned}")

    async def close(self) -> None:
        self._closed = True
        await cancel_and_wait([*self._tasks, self._connect_task])
        for waiters in list(self._ack_waiters.values()) + list(self._param_waiters.values()):
            for f in waiters:
                if not f.done():
                    f.cancel()
        for _, f in self._mode_waiters:
            if not f.done():
                f.cancel()
        if self.endpoint is not None:
            await self.endpoint.close()
        log.info("event=link_closed url=%s", self.url)

    @property
    def guided_speed_limit_mps(self) -> float | None:
        """Rover's clamp on guided speed (``Mode::get_speed_default``): WP_SPEED, or CRUISE_SPEED if 0."""
        wp = self.wp_speed_mps
        if wp is None:
            return None
        if wp > 0:
            return wp
        cruise = self.params.get("CRUISE_SPEED")
        return cruise if cruise is not None and cruise > 0 else None

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def local_port(self) -> int:
        return self.endpoint.local_port if self.endpoint is not None else 0

    # -- receive ------------------------------------------------------------------------------------
    def _on_data(self, data: bytes, peer: str) -> None:
        codec = self._rx.get(peer)
        if codec is None:
            if len(self._rx) > 64:  # udpin peers come and go; do not grow without bound
                for k in list(self._rx)[:32]:
                    self._retired_bad += self._rx.pop(k).stats.bad_data
            codec = self._rx[peer] = MavCodec(self.system_id, self.component_id, self.signer)
        msgs = codec.feed(data)
        self.stats.bad_bytes = self._retired_bad + sum(c.stats.bad_data for c in self._rx.values())
        now = self.wall()
        for msg in msgs:
            try:
                self._dispatch(msg, now)
            except Exception:
                self.stats.handler_errors += 1
                log.exception("event=handler_error type=%s", msg.get_type())

    def _dispatch(self, msg, now: float) -> None:
        src_sys, src_comp = msg.get_srcSystem(), msg.get_srcComponent()
        if src_sys == self.system_id and src_comp == self.component_id:
            self.stats.own_echoes += 1
            return
        mtype = msg.get_type()
        if mtype == "HEARTBEAT" and self._is_autopilot_heartbeat(msg):
            self._on_autopilot_heartbeat(msg, now)
        if self.target_system == 0 or src_sys != self.target_system:
            self.stats.foreign_messages += 1
            return
        if mtype in AUTOPILOT_ONLY and src_comp != self.target_component:
            # another component of the autopilot's system (a camera, a second companion, a forger)
            # never speaks for the own ship, its mode, our ACKs or parameters
            self.stats.foreign_component += 1
            return
        self.stats.messages_in += 1
        self.stats.by_type[mtype] = self.stats.by_type.get(mtype, 0) + 1
        if mtype == "COMMAND_ACK":
            self._on_ack(msg)
        elif mtype == "PARAM_VALUE":
            self._on_param(msg)
        if self._on_message is not None:
            self._on_message(msg, now)

    def _is_autopilot_heartbeat(self, msg) -> bool:
        if self._pinned:
            return (msg.get_srcSystem() == self.target_system
                    and (msg.get_srcComponent() == self.target_component if self.target_component
                         else msg.autopilot != mav.MAV_AUTOPILOT_INVALID))
        return msg.autopilot != mav.MAV_AUTOPILOT_INVALID and msg.type in AUTOPILOT_TYPES

    def _on_autopilot_heartbeat(self, msg, now: float) -> None:
        # pinned once: configured, or learned from the first autopilot heartbeat and kept for the
        # life of the process (a link loss does not let another "autopilot" take its place)
        if self.target_system == 0:
            self.target_system = msg.get_srcSystem()
        if self.target_component == 0:
            self.target_component = msg.get_srcComponent()
            log.info("event=autopilot_pinned sysid=%d compid=%d", self.target_system, self.target_component)
        if msg.get_srcSystem() != self.target_system or msg.get_srcComponent() != self.target_component:
            self.stats.other_autopilot += 1
            return
        self.stats.autopilot_heartbeats += 1
        self.last_heartbeat_wall = now
        self.custom_mode = int(msg.custom_mode)
        self.base_mode = int(msg.base_mode)
        self.vehicle_type = int(msg.type)
        for want, fut in list(self._mode_waiters):
            if want == self.custom_mode and not fut.done():
                fut.set_result(True)
        if not self.alive:
            self.alive = True
            self.stats.link_up += 1
            self.connected_event.set()
            self.send_heartbeat()   # announce ourselves at once (the 1 Hz loop may have sent into nothing)
            log.info("event=autopilot_up sysid=%d compid=%d type=%d mode=%d", self.target_system,
                     self.target_component, msg.type, msg.custom_mode)
            self._emit("up")
            if not self._closed and self._started:
                if self._connect_task is not None and not self._connect_task.done():
                    self._connect_task.cancel()   # a request round of a previous connection
                self._connect_task = asyncio.get_running_loop().create_task(
                    self._on_connect(), name="link on-connect")

    def _on_ack(self, msg) -> None:
        self.stats.acks_in += 1
        if msg.result == mav.MAV_RESULT_IN_PROGRESS:
            return
        waiters = self._ack_waiters.pop(msg.command, None)
        if not waiters:
            self.stats.acks_unmatched += 1
            return
        for f in waiters:
            if not f.done():
                f.set_result(int(msg.result))

    def _on_param(self, msg) -> None:
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("ascii", "ignore")
        name = name.rstrip("\x00")
        # only an answer to our own request, from the autopilot component (issue 10, finding 6: an
        # unrequested WP_SPEED = 0.5 from another component capped all avoidance at 0.5 m/s)
        if msg.get_srcComponent() != self.target_component or not self._param_waiters.get(name) \
                or not math.isfinite(float(msg.param_value)):
            self.stats.params_rejected += 1
            log.debug("event=param_rejected name=%s compid=%d", name[:16], msg.get_srcComponent())
            return
        self.params[name] = float(msg.param_value)
        if name == "WP_SPEED":
            self.wp_speed_mps = float(msg.param_value)
        for f in self._param_waiters.pop(name, []):
            if not f.done():
                f.set_result(float(msg.param_value))

    def _emit(self, event: str) -> None:
        if self._on_event is not None:
            try:
                self._on_event(event)
            except Exception:
                self.stats.handler_errors += 1
                log.exception("event=link_event_handler_error")

    # -- periodic tasks -------------------------------------------------------------------------------
    async def _heartbeat_loop(self) -> None:
        while not self._closed:
            try:
                self.send_heartbeat()
            except Exception:   # never let the 1 Hz heartbeat die
                self.stats.handler_errors += 1
                log.exception("event=heartbeat_failed")
            await asyncio.sleep(self.cfg.heartbeat_period_s)

    async def _watchdog_loop(self) -> None:
        period = min(0.2, self.cfg.heartbeat_timeout_s / 4.0)
        since_reopen = self.wall()
        while not self._closed:
            await asyncio.sleep(period)
            now = self.wall()
            last = self.last_heartbeat_wall
            if self.alive and last is not None and now - last > self.cfg.heartbeat_timeout_s:
                self.alive = False
                self.connected_event.clear()
                self.stats.link_lost += 1
                log.warning("event=autopilot_lost silent_s=%.1f", now - last)
                self._emit("lost")
            silent = now - (last if last is not None else since_reopen)
            if not self.alive:
                self._warn_silent(now)
            if not self.alive and silent > self.cfg.reopen_after_s and now - since_reopen > self.cfg.reopen_after_s:
                try:
                    await self._reopen()
                except Exception:
                    self.stats.handler_errors += 1
                    log.exception("event=link_reopen_error")
                since_reopen = self.wall()

    def _warn_silent(self, now: float) -> None:
        warn_silent(self, now, NO_AUTOPILOT_REPEAT_S)

    def silence_reason(self) -> str:
        """Why no autopilot is heard, as far as this side can tell (``service.linkstats``)."""
        return silence_reason(self)

    async def _reopen(self) -> None:
        self.stats.reopens += 1
        log.info("event=link_reopen url=%s", self.url)
        old = self.endpoint
        self.endpoint = None
        if old is not None:
            try:
                await old.close()
            except Exception:
                log.exception("event=link_close_failed")
        for c in self._rx.values():
            self._retired_bad += c.stats.bad_data
        self._rx.clear()
        try:
            self.endpoint = await self._opener(self.url, self._on_data)
        except OSError as exc:
            log.warning("event=link_reopen_failed url=%s error=%s", self.url, exc)

    async def _on_connect(self) -> None:
        """Stream requests and parameter reads on every (re)connect."""
        try:
            await self.request_streams()
            if self.cfg.request_wp_speed:
                wp = await self.read_param("WP_SPEED")
                if wp is not None and wp <= 0:   # Rover: WP_SPEED 0 = use CRUISE_SPEED
                    await self.read_param("CRUISE_SPEED")
        except asyncio.CancelledError:
            raise
        except Exception:
            self.stats.handler_errors += 1
            log.exception("event=on_connect_failed")

    # -- send -----------------------------------------------------------------------------------------
    def send(self, msg) -> None:
        ep = self.endpoint
        if ep is None:
            return
        ep.send(self._tx.encode(msg))

    def send_fields(self, cls: type, args: tuple) -> None:
        """``send(cls(*args))``: the same frame (``MavCodec.encode_fields``), without the message
        object where the codec's fast path packs it."""
        ep = self.endpoint
        if ep is None:
            return
        ep.send(self._tx.encode_fields(cls, args))

    def send_heartbeat(self) -> None:
        # (heartbeat_encode's message: its mavlink_version default 3)
        self.send_fields(mav.MAVLink_heartbeat_message, (
            mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE, 3))
        self.stats.heartbeats_out += 1

    def send_statustext(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        chunks = statustext_chunks(text)
        if len(chunks) == 1:
            self.send(self._tx.mav.statustext_encode(severity, chunks[0].encode("ascii"), 0, 0))
        else:
            self._statustext_id = self._statustext_id % 65535 + 1
            for i, c in enumerate(chunks):
                self.send(self._tx.mav.statustext_encode(severity, c.encode("ascii"), self._statustext_id, i))
        self.stats.statustexts_out += 1

    def send_velocity_setpoint(self, course_rad: float, speed_mps: float, time_boot_ms: int = 0) -> None:
        """SET_POSITION_TARGET_GLOBAL_INT, velocity only (type_mask 3527), MAV_FRAME_GLOBAL_INT."""
        vx, vy = velocity_ned(course_rad, speed_mps)
        self.send_fields(mav.MAVLink_set_position_target_global_int_message, (
            int(time_boot_ms) & 0xFFFFFFFF, self.target_system, self.target_component,
            mav.MAV_FRAME_GLOBAL_INT, VELOCITY_ONLY_TYPE_MASK, 0, 0, 0.0, vx, vy, 0.0,
            0.0, 0.0, 0.0, 0.0, 0.0))
        self.stats.setpoints_out += 1

    def send_command_long(self, command: int, params=(), confirmation: int = 0) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self._tx.mav.command_long_encode(
            self.target_system, self.target_component, command, confirmation, *[float(x) for x in p[:7]]))
        self.stats.commands_sent += 1

    def send_set_mode(self, custom_mode: int, confirmation: int = 0) -> None:
        """MAV_CMD_DO_SET_MODE(custom mode enabled, custom_mode), fire and forget (ACK via on_message)."""
        self.send_command_long(mav.MAV_CMD_DO_SET_MODE,
                               (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode), confirmation)
        self.stats.mode_requests += 1

    async def command(self, command: int, params=(), *, timeout_s: float | None = None,
                      retries: int | None = None) -> int | None:
        """COMMAND_LONG, await its COMMAND_ACK; returns MAV_RESULT, or None after all retries time out.

        COMMAND_ACK names only the command id, so commands with the same id are serialised (one in
        flight per id, as the MAVLink command protocol expects)."""
        lock = self._cmd_locks.get(command)
        if lock is None:
            lock = self._cmd_locks[command] = asyncio.Lock()
        async with lock:
            return await self._command_locked(command, params, timeout_s, retries)

    async def _command_locked(self, command: int, params, timeout_s, retries) -> int | None:
        timeout_s = self.cfg.command_timeout_s if timeout_s is None else timeout_s
        retries = self.cfg.command_retries if retries is None else retries
        loop = asyncio.get_running_loop()
        for attempt in range(retries + 1):
            fut = loop.create_future()
            self._ack_waiters.setdefault(command, []).append(fut)
            if attempt:
                self.stats.command_retries += 1
            if command == mav.MAV_CMD_DO_SET_MODE:
                self.stats.mode_requests += 1
            self.send_command_long(command, params, confirmation=min(attempt, 255))
            try:
                return await asyncio.wait_for(fut, timeout_s)
            except asyncio.TimeoutError:
                self.stats.command_timeouts += 1
                lst = self._ack_waiters.get(command)
                if lst and fut in lst:
                    lst.remove(fut)
                    if not lst:
                        self._ack_waiters.pop(command, None)
        return None

    async def set_mode(self, custom_mode: int, *, timeout_s: float | None = None,
                       retries: int | None = None) -> bool:
        """Change mode; True once COMMAND_ACK accepted *and* a heartbeat shows ``custom_mode``."""
        return await set_mode_confirmed(self, custom_mode, timeout_s, retries)

    async def request_streams(self) -> dict[str, int | None]:
        """MAV_CMD_SET_MESSAGE_INTERVAL(msg id, interval us) for every configured stream (-1 us: stop it)."""
        async def one(name: str, rate_hz: float) -> tuple[str, int | None]:
            msg_id = getattr(mav, f"MAVLINK_MSG_ID_{name}")
            self.stats.stream_requests += 1
            interval_us = -1 if rate_hz < 0 else 1e6 / rate_hz          # -1: MAVLink's "stop sending"
            res = await self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, interval_us, 0, 0, 0, 0, 0))
            if res == mav.MAV_RESULT_ACCEPTED:
                self.stats.stream_requests_ok += 1
            return name, res

        pairs = [(n, r) for n, r in self.cfg.stream_rates_hz.items() if r != 0]
        results = await asyncio.gather(*(one(n, r) for n, r in pairs))
        self.stream_results = dict(results)
        log.info("event=streams_requested %s", " ".join(f"{n}={r}" for n, r in results))
        return self.stream_results

    async def read_param(self, name: str, *, timeout_s: float | None = None,
                         retries: int | None = None) -> float | None:
        """PARAM_REQUEST_READ by name; await the PARAM_VALUE."""
        timeout_s = self.cfg.command_timeout_s if timeout_s is None else timeout_s
        retries = self.cfg.command_retries if retries is None else retries
        loop = asyncio.get_running_loop()
        for _ in range(retries + 1):
            fut = loop.create_future()
            self._param_waiters.setdefault(name, []).append(fut)
            self.send(self._tx.mav.param_request_read_encode(
                self.target_system, self.target_component, name.encode("ascii"), -1))
            self.stats.param_reads += 1
            try:
                value = await asyncio.wait_for(fut, timeout_s)
                log.info("event=param name=%s value=%s", name, value)
                return value
            except asyncio.TimeoutError:
                lst = self._param_waiters.get(name)
                if lst and fut in lst:
                    lst.remove(fut)
        return None

    async def wait_connected(self, timeout_s: float) -> bool:
        try:
            await asyncio.wait_for(self.connected_event.wait(), timeout_s)
            return True
        except asyncio.TimeoutError:
            return False


__all__ = ["AutopilotLink", "LinkStats", "velocity_ned", "statustext_chunks", "ascii_text",
           "VELOCITY_ONLY_TYPE_MASK"]
