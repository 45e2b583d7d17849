"""The service's inputs (a mixin of :class:`service.app.ColavService`): MAVLink messages from the pinned
autopilot (clock, own ship, heartbeats through the mode watch, ACKs, AIS_VESSEL, the AUTO waypoint),
NMEA datagrams and Zenoh ``tracks_in``.  Every handler is called on the event loop."""

from __future__ import annotations

import asyncio
import logging
import math

from protocols.nmea import AisIngest
from service.app_return import INTENT_TURNING_RAD, NAV_FRESH_S
from service.guidance import AutopilotReboot, CommandAck, Heartbeat, State, Tick

log = logging.getLogger("usv_colav.app")

STAMPED = frozenset({"GLOBAL_POSITION_INT", "ATTITUDE", "SYSTEM_TIME"})


class NmeaProtocol(asyncio.DatagramProtocol):
    def __init__(self, svc) -> None:
        self.svc = svc

    def datagram_received(self, data: bytes, addr) -> None:
        self.svc._on_nmea(data, addr)

    def error_received(self, exc) -> None:  # pragma: no cover - ICMP noise
        log.debug("event=nmea_socket_error error=%r", exc)


class InputHandlers:
    """MAVLink / NMEA / Zenoh input handlers of the service (state lives on the service)."""

    def _on_link_event(self, event: str) -> None:
        self._status_dirty = True
        self._execute(self.notices.link_event(event, self.wall()))
        if event == "lost":
            log.warning("event=autopilot_lost state=%s", self.guidance.state.value)

    def _on_mavlink(self, msg, wall_s: float) -> None:
        mtype = msg.get_type()
        if mtype in STAMPED:
            if self.clock.observe_boot_ms(msg.time_boot_ms, wall_s):
                self.stats.reboots += 1
                self.ownship.reset()
                self.tracks.clear_own_ship()
                self.scheduler.reset()
                log.warning("event=autopilot_reboot epoch=%d state=%s", self.clock.epoch,
                            self.guidance.state.value)
                self._on_reboot(wall_s)
            t_s = self.now_s()
            self._believe(self.modewatch.tick(t_s), t_s, wall_s)
            self._feed_ownship(msg, t_s)
            if self.scheduler.due(t_s):
                if self._deciding or self._cycle_due.is_set():   # previous cycle still running / pending
                    self.stats.busy_skips += 1
                    if self._cycle_due.is_set():
                        self.stats.lost_cycles += 1
                    else:
                        self.stats.late_cycles += 1
                self._cycle_due.set()
            if not self.guidance.tick_idle:
                self._execute(self.guidance.handle(Tick(t_s, wall_s)))
            return
        if mtype == "HEARTBEAT":
            if msg.get_srcComponent() == self.link.target_component:
                from protocols.mavlink import mav

                armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
                t_s = self.now_s()
                self.modewatch.heartbeat(t_s, int(msg.custom_mode), armed, self.guidance.pending_mode)
                self._believe(self.modewatch.believed, t_s, wall_s)
        elif mtype == "COMMAND_ACK":
            self._execute(self.guidance.handle(CommandAck(self.now_s(), wall_s, int(msg.command), int(msg.result))))
            self._track_state()
        elif mtype == "AIS_VESSEL":
            if self.cfg.ais.mavlink_ais:
                self.stats.ais_vessel += 1
                self.tracks.update_ais_vessel_msg(msg, self.now_s())
        elif mtype in ("VFR_HUD", "HOME_POSITION"):
            self._feed_ownship(msg, self.now_s())
        elif mtype == "NAV_CONTROLLER_OUTPUT":
            # the waypoint the autopilot steers for (AUTO): where the leg ends (service.returnleg)
            if msg.get_srcComponent() == self.link.target_component and self.guidance.state is State.TRANSIT:
                self._nav = (self.now_s(), float(msg.wp_dist), math.radians(float(msg.target_bearing)),
                             math.radians(float(msg.nav_bearing)))
                it = self._intent       # the course handed back on holds for its NAV_FRESH_S (turning onto it)
                if it is None or it[2] > 0.0 or self.now_s() - it[0] > NAV_FRESH_S:
                    self._intent = (self.now_s(), self._nav[3], INTENT_TURNING_RAD)
        elif mtype == "MISSION_CURRENT":
            # the item AUTO is on and the mission's length (MAVLink: "on the last item seq == total"; 0 =
            # not supported): what the hand-back may advance past (service.app_return)
            if msg.get_srcComponent() == self.link.target_component and self.guidance.state is State.TRANSIT:
                self._mission_item = (self.now_s(), int(msg.seq), int(getattr(msg, "total", 0) or 0))
        elif mtype == "STATUSTEXT":
            log.info("event=autopilot_statustext severity=%d text=%r", msg.severity, msg.text)

    def _believe(self, state, t_s: float, wall_s: float) -> None:
        """Hand the believed (mode, armed) to guidance (every heartbeat, and when time confirms one)."""
        if state is not None:
            self._execute(self.guidance.handle(Heartbeat(t_s, wall_s, state[0], state[1])))
            self._track_state()
            g = self.guidance
            self._execute(self.notices.unsteered(g.state is State.OVERRIDE, g.mode == g.s.guided_mode))

    def _on_reboot(self, wall_s: float) -> None:
        """A reboot, not an operator action: stand down saying so; the rebooted state counts at once."""
        self._execute(self.guidance.handle(AutopilotReboot(self.now_s(), wall_s)))
        self._believe(self.modewatch.reboot(), self.now_s(), wall_s)

    def _feed_ownship(self, msg, t_s: float) -> None:
        """Own-ship message; when it fixes the local frame (first GLOBAL_POSITION_INT or
        HOME_POSITION), hand the frame to the track table and log its origin."""
        had_frame = self.ownship.frame is not None
        fix = self.ownship.fix
        self.ownship.handle(msg, t_s)
        if self.ownship.fix is not fix and self.ownship.fix is not None:   # an accepted fix
            f = self.ownship.fix
            self.tracks.set_own_ship(f.t_s, f.north_m, f.east_m, f.v_north_mps, f.v_east_mps)
        if not had_frame and self.ownship.frame is not None:
            self.tracks.set_frame(self.ownship.frame)
            log.info("event=frame_origin source=%s lat=%.7f lon=%.7f", self.ownship.origin_source,
                     self.ownship.frame.origin_lat_deg, self.ownship.frame.origin_lon_deg)

    def _on_nmea(self, data: bytes, addr) -> None:
        self.stats.nmea_datagrams += 1
        key = (addr[0], addr[1]) if isinstance(addr, tuple) else addr
        ingest = self._ais.get(key)
        if ingest is None:
            if len(self._ais) >= 32:
                self._ais.pop(next(iter(self._ais)))
            ingest = self._ais[key] = AisIngest(position_gate=self.tracks.admits)   # far: not decoded
        try:
            events = ingest.feed(data, self.now_s())
            self.stats.nmea_events += len(events)
            self.tracks.feed(events, "nmea")
        except Exception:
            log.exception("event=nmea_failed")

    def _on_external(self, tracks, wall_s: float) -> None:
        now_s = self.now_s()
        utc = self.utc()
        for tr in tracks:
            if self.tracks.update_external_stamped(tr, now_s, utc):
                self.stats.external_tracks += 1

    def nmea_stats(self) -> dict:
        out: dict[str, int] = {}
        for ing in self._ais.values():
            for k, v in ing.stats.items():
                out[k] = out.get(k, 0) + v
        return out


__all__ = ["InputHandlers", "NmeaProtocol", "STAMPED"]
