"""The service's outputs (a mixin of :class:`service.app.ColavService`): executing guidance commands on
the link (setpoints, SET_MODE - first advancing the mission past a passed waypoint, service.app_return -,
rate-limited STATUSTEXT), the decisions.jsonl record, the Zenoh
decision / tracks / status messages, and state-change logging."""

from __future__ import annotations

import asyncio
import datetime as _dt
import functools
import json
import logging

from service.cyclelog import decision_record
from service.decision.types import Decision
from service.guidance import SetMode, StatusText, VelocitySetpoint
from service.plausibility import status_counters
from service.trackpolicy import rejection_counters

log = logging.getLogger("usv_colav.app")


@functools.cache
def version() -> str:
    try:
        from importlib.metadata import version as _v

        return _v("usv-colav")
    except Exception:
        return "0+unknown"


def utc_iso(t: float) -> str:
    return _dt.datetime.fromtimestamp(t, _dt.timezone.utc).isoformat(timespec="milliseconds")


class Outputs:
    """Command execution, records and Zenoh publishing of the service (state lives on the service)."""

    async def _publish_task(self) -> None:
        """Track table at tracks_rate_hz, status at status_rate_hz (wall time: for consumers)."""
        zc = self.cfg.zenoh
        next_tracks = next_status = self.wall()
        while True:
            await asyncio.sleep(0.05)
            now = self.wall()
            try:
                if now >= next_tracks:
                    next_tracks = now + 1.0 / zc.tracks_rate_hz
                    if self.tracks.frame is not None:
                        self.publisher.put_tracks(self.tracks.to_msg(self.now_s(), self.cfg.vessel.name,
                                                                     utc_iso(self.utc())))
                if now >= next_status or self._status_dirty:
                    next_status = now + 1.0 / zc.status_rate_hz
                    self._publish_status()
            except Exception:
                self.stats.publish_errors += 1
                log.exception("event=publish_failed")

    def _state_since_s(self) -> float | None:
        """The autopilot time the guidance entered its state (the status's ``state_since_s``): none while
        that time is not known yet - a heartbeat, which carries no time_boot_ms, can move the guidance
        before the first stamped message (the status and ``status_dict`` both)."""
        return None if self.clock.now_s is None else self.guidance.last_change_s

    def _publish_status(self, force: bool = False) -> None:
        from protocols.schemas import StatusMsg

        self._status_dirty = False
        g = self.guidance
        counters = {
            "cycles": self.stats.cycles, "decide_errors": self.stats.decide_errors,
            "link_bad_bytes": self.link.stats.bad_bytes, "link_lost": self.link.stats.link_lost,
            "setpoints": self.stats.setpoints, "mode_commands": self.stats.mode_commands,
            "nmea_datagrams": self.stats.nmea_datagrams, "tracks_in_rejected": self.publisher.stats.rejected_in,
            "tracks_in_received": self.publisher.stats.received_in,
            "overrides": g.stats.overrides, "engagements": g.stats.engagements, "resumes": g.stats.resumes,
            **rejection_counters(self.tracks), **status_counters(self),
        }
        try:
            msg = StatusMsg(vessel=self.cfg.vessel.name, autopilot_time_s=self.clock.now_s,
                            utc_iso=utc_iso(self.utc()), state=g.state.value,
                            state_since_s=self._state_since_s(),
                            link_up=bool(self.link.alive),
                            autopilot_mode=None if g.mode is None else g.s.name(g.mode),
                            armed=g.armed if g.mode is not None else None, engaged=g.commanding,
                            zenoh_up=self.publisher.session_up, n_tracks=len(self.tracks),
                            counters={k: int(v) for k, v in counters.items()}, message=g.reason[:512],
                            version=version()[:32])
            self.publisher.put_status(msg)
        except Exception:
            self.stats.publish_errors += 1
            log.exception("event=status_build_failed")

    def _publish_decision(self, decision, own, seq, t_s, utc_iso, latlon) -> None:
        try:
            from protocols.schemas import decision_msg_from

            self.publisher.put_decision(decision_msg_from(
                decision, own, vessel=self.cfg.vessel.name, seq=seq, autopilot_time_s=t_s,
                state=self.guidance.state.value, utc_iso=utc_iso, own_lat_deg=latlon[0], own_lon_deg=latlon[1]))
        except Exception as exc:
            self.stats.publish_errors += 1
            log.warning("event=decision_msg_failed error=%r", exc)

    def _record(self, seq, t_s, own, latlon, views, decision: Decision, utc_iso: str) -> None:
        if self._records is None:
            return
        frame = self.ownship.frame
        rec = decision_record(
            seq=seq, t_s=t_s, boot_ms=self.clock.boot_ms_at(t_s), utc_iso=utc_iso, state=self.guidance.state.value,
            mode=self.guidance.s.name(self.guidance.mode), own=own, latlon=latlon, views=views, decision=decision,
            commanded=self.guidance.setpoint if self.guidance.commanding else None,
            safety_radius_m=self.settings.safety_radius_m, reference=self.reference,
            origin=None if frame is None else [frame.origin_lat_deg, frame.origin_lon_deg], inputs=self._inputs)
        try:
            self._records.write(json.dumps(rec, separators=(",", ":")) + "\n")
            self.stats.records_written += 1
        except Exception as exc:
            self.stats.record_errors += 1
            log.warning("event=record_failed error=%r", exc)
        finally:
            self.stats.record_rotations = self._records.rotations
            self.stats.record_rotate_errors = self._records.rotate_errors

    # -- commands ---------------------------------------------------------------------------------------
    def _execute(self, cmds) -> None:
        for c in cmds:
            try:
                if isinstance(c, VelocitySetpoint) and (self._own_gate.blocked or
                                                        self.ownship.state_at(self.now_s()) is None):
                    self._own_gate.withheld += 1       # no plausible own ship: not commanding
                    continue
                if isinstance(c, VelocitySetpoint):
                    self.link.send_velocity_setpoint(c.course_rad, c.speed_mps, self.clock.boot_ms_at(self.now_s()))
                    self.last_setpoint = c
                    self.stats.setpoints += 1
                elif isinstance(c, SetMode) and self.modewatch.suspect:
                    self.modewatch.stats.commands_withheld += 1   # never fight an unconfirmed mode
                    log.info("event=set_mode_withheld mode=%s reason=unconfirmed_heartbeat", c.name)
                elif isinstance(c, SetMode):
                    self._advance_past_waypoint(c)
                    self.link.send_set_mode(c.custom_mode, confirmation=min(c.attempt - 1, 255))
                    self.stats.mode_commands += 1
                    log.info("event=set_mode mode=%s attempt=%d", c.name, c.attempt)
                elif isinstance(c, StatusText):
                    if not self.notices.allow(c.text, self.now_s()):
                        continue                       # rate-limited (service.operator)
                    self.link.send_statustext(c.text, c.severity)
                    self.stats.statustexts += 1
                    log.info("event=statustext severity=%d text=%r", c.severity, c.text)
            except Exception:
                log.exception("event=command_failed command=%r", c)

    def _track_state(self) -> None:
        st = self.guidance.state
        if self.guidance.reason != self._last_reason:
            self._last_reason = self.guidance.reason
            self._status_dirty = True
        if st is not self._last_state:
            log.info("event=state_change from=%s to=%s reason=%r", self._last_state.value, st.value,
                     self.guidance.reason)
            self._last_state = st
            self._status_dirty = True


__all__ = ["Outputs", "utc_iso", "version"]
