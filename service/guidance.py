"""Guidance: a pure state machine (events in, commands out, injected time), in the style of h11.

It decides *when* the service takes the helm and gives it back; *what* to steer comes from
``decide()`` (the decision core).  States::

    STANDBY --(armed, mode in engage modes)--> TRANSIT
    TRANSIT --(threat: Action.AVOID/EMERGENCY for N cycles)--> ENGAGING   [SetMode GUIDED]
    ENGAGING --(COMMAND_ACK accepted + heartbeat GUIDED)--> AVOID         [stream setpoints]
    AVOID --(every threat past CPA and opening, clear N cycles and T s)--> RESUMING [SetMode prior]
    RESUMING --(ACK + heartbeat in the prior mode)--> TRANSIT
    any active state --(operator takes another mode / disarms)--> OVERRIDE (latched)
    OVERRIDE / STANDBY --(armed, mode back in an engage mode)--> TRANSIT

* TRANSIT: the autopilot flies its mission; the service watches (paper Fig 6: the avoidance layer
  above the tracking controller).  Action.STAND_ON (COLREGS Rule 17(a)(i): keep course and speed)
  never takes over; the status says so.
* AVOID: GUIDED; velocity setpoints at ``setpoint_period_s`` (>= 2 Hz) from the latest decision, and
  each new decision (re-planned every cycle from the actual state, paper §5.1 / Fig 7) is sent at once.
  Action.EMERGENCY (no feasible manoeuvre) still commands the least-bad one.
* Resume hysteresis: only when the decision is KEEP, no assessment is at risk, and every target that
  was a threat during this avoidance is past its CPA and opening (TCPA < 0; COLREGS Rule 8(d): the
  action is kept "until the other vessel is finally past and clear"), for ``clear_cycles`` consecutive
  cycles *and* ``clear_time_s`` seconds.  After a resume, re-engagement needs ``reengage_cycles``
  consecutive threat cycles (a real threat, not one noisy cycle).
* Mode changes are confirmed by COMMAND_ACK (accepted) *and* the heartbeat's custom_mode; a denied
  ACK or a timeout (wall time) retries, up to ``mode_retries``.  If the heartbeat shows the mode but
  the ACK was lost, the timeout accepts the heartbeat.
* The operator wins: any mode the service did not set (MANUAL, HOLD, ...) or a disarm while engaging,
  avoiding or resuming stands the service down at once (no further commands) and latches OVERRIDE
  until the mode returns to an engage mode.
* Every state change emits a STATUSTEXT (e.g. ``COLAV: give-way head-on MMSI 123, alter 035``): ASCII,
  at most 50 characters, naming only a target that is a threat in that cycle (README: "STATUSTEXT").

Its vocabulary (states, events, commands, settings) is in ``service.guidance_events`` and its words
(STATUSTEXT) in ``service.guidance_text``; both are re-exported here.

Times: ``t_s`` is continuous autopilot time (service.clock) for cadence and hysteresis; ``wall_s``
is wall time for command timeouts.  Nothing here reads a clock or does I/O.
"""

from __future__ import annotations

import math

from protocols.ardupilot import ROVER_MODE_NAMES
from service.decision.types import Action, Decision, Role
from service.guidance_events import (  # noqa: F401  (re-exported: the state machine's vocabulary)
    ACTIVE_STATES, ROVER_GUIDED, SEVERITY_CRITICAL, SEVERITY_INFO, SEVERITY_NOTICE, SEVERITY_WARNING,
    AutopilotReboot, Command, CommandAck, DecisionMade, Event, GuidanceSettings, GuidanceStats, Heartbeat,
    SetMode, ShutdownRequested, State, StatusText, Tick, VelocitySetpoint, _Pending,
)
from service.guidance_text import (  # noqa: F401  (re-exported: the operator's words)
    HOLD_TEXT, STATUSTEXT_MAX, _ENC_TEXT, _ROLE_TEXT, _action_words, _clip, _primary, _primary_key, _target_label, describe,
)

# MAVLink constants (common.xml), repeated here so the state machine needs no pymavlink import.
MAV_CMD_DO_SET_MODE = 176
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4
MAV_RESULT_IN_PROGRESS = 5


class Guidance:
    """The guidance state machine.  Feed events with :meth:`handle`; it returns commands."""

    def __init__(self, settings: GuidanceSettings | None = None) -> None:
        self.s = settings or GuidanceSettings()
        self.state = State.STANDBY
        self.stats = GuidanceStats()
        self.mode: int | None = None          # autopilot's custom_mode from the last heartbeat
        self.armed = False
        self.prior_mode: int | None = None    # the mode to hand back to
        self.reason = "no heartbeat yet"
        self.shutting_down = False
        self.setpoint: VelocitySetpoint | None = None
        self._pending: _Pending | None = None
        self._threat_streak = 0
        self._clear_streak = 0
        self._clear_since_s: float | None = None
        self._returning = None                 # what the way back was last said to be: "return" / a hold
        self._episode_threats: set[str] = set()
        self._resumed_before = False
        self._blocked_until_s = -math.inf
        self._last_setpoint_s: float | None = None
        self._stand_on_ids: frozenset[str] = frozenset()
        self._primary: tuple | None = None
        self._parallel = False       # the last AVOID decision sailed the mission course (a parallel leg)
        self._stopping = False       # ... stopped at the mission's last waypoint (service.app_arrival)
        self.last_decision: Decision | None = None
        self.last_change_s: float | None = None

    # -- public views ---------------------------------------------------------------------------
    @property
    def commanding(self) -> bool:
        """True while the service holds the helm (velocity setpoints are being streamed)."""
        return self.state is State.AVOID

    @property
    def pending_mode(self) -> int | None:
        """The mode of the DO_SET_MODE awaiting confirmation (a heartbeat showing it is expected)."""
        return None if self._pending is None else self._pending.mode

    @property
    def handback_done(self) -> bool:
        """After a shutdown request: nothing of ours is left to undo."""
        return self.shutting_down and self.state not in ACTIVE_STATES

    def status(self) -> dict:
        d = self.last_decision
        return {
            "state": self.state.value, "reason": self.reason, "mode": self.s.name(self.mode),
            "armed": self.armed, "prior_mode": self.s.name(self.prior_mode) if self.prior_mode is not None else None,
            "stand_on": sorted(self._stand_on_ids),
            "setpoint_course_deg": None if self.setpoint is None else round(math.degrees(self.setpoint.course_rad), 2),
            "setpoint_speed_mps": None if self.setpoint is None else round(self.setpoint.speed_mps, 3),
            "last_action": None if d is None else d.action.value,
            "pending_mode": None if self._pending is None else self.s.name(self._pending.mode),
            "state_since_s": self.last_change_s,
        }

    # -- event dispatch -------------------------------------------------------------------------
    @property
    def tick_idle(self) -> bool:
        """A :class:`Tick` now would do nothing: no mode request awaits its timeout and no setpoint is
        repeated (``_on_tick``'s two conditions), so ``handle(Tick(..))`` would return ``[]`` and change
        no state.  The service's tick sources (every stamped message, the 20 Hz ticker) skip it then."""
        return self._pending is None and (self.state is not State.AVOID or self.setpoint is None)

    def handle(self, event: Event) -> list[Command]:
        out: list[Command] = []
        if type(event) is Tick:          # the most frequent (every stamped message and ticker pass)
            self._on_tick(event, out)
        elif isinstance(event, Heartbeat):
            self._on_heartbeat(event, out)
        elif isinstance(event, DecisionMade):
            self._on_decision(event, out)
        elif isinstance(event, CommandAck):
            self._on_ack(event, out)
        elif isinstance(event, Tick):
            self._on_tick(event, out)
        elif isinstance(event, ShutdownRequested):
            self._on_shutdown(event, out)
        elif isinstance(event, AutopilotReboot):
            if self.state in ACTIVE_STATES:     # our GUIDED context is gone: stand down, say why
                self._stand_down(event.t_s, "autopilot rebooted", out)
            else:
                out.append(StatusText("COLAV: autopilot rebooted", SEVERITY_WARNING))
        else:
            raise TypeError(f"unknown event {event!r}")
        return out

    # -- helpers ----------------------------------------------------------------------------------
    def _eligible(self) -> bool:
        return (self.mode in self.s.engage_modes) and (self.armed or not self.s.require_armed)

    def _goto(self, state: State, t_s: float, reason: str, out: list[Command], text: str | None,
              severity: int = SEVERITY_INFO) -> None:
        if state is not self.state:
            self.stats.transitions += 1
            self.last_change_s = t_s
        self.state = state
        self.reason = reason
        if text:
            out.append(StatusText(text, severity))

    def _request_mode(self, mode: int, wall_s: float, out: list[Command], attempt: int = 1) -> None:
        self._pending = _Pending(mode, attempt, wall_s)
        self.stats.mode_requests += 1
        if attempt > 1:
            self.stats.mode_retries += 1
        out.append(SetMode(mode, self.s.name(mode), attempt))

    def _emit_setpoint(self, t_s: float, out: list[Command]) -> None:
        if self.setpoint is None:
            return
        out.append(self.setpoint)
        self._last_setpoint_s = t_s
        self.stats.setpoints += 1

    def _stand_down(self, t_s: float, why: str, out: list[Command]) -> None:
        """The operator took control: stop everything at once, latch."""
        self._pending = None
        self.setpoint = None
        self._last_setpoint_s = None
        self._reset_counters()
        self.stats.overrides += 1
        self._goto(State.OVERRIDE, t_s, why, out, _clip(f"COLAV: {why}, standing down"), SEVERITY_WARNING)

    def _reset_counters(self) -> None:
        self._threat_streak = 0
        self._clear_streak = 0
        self._clear_since_s = None
        self._returning = None
        self._episode_threats = set()

    def _confirmed(self, t_s: float, out: list[Command]) -> None:
        p = self._pending
        assert p is not None
        self._pending = None
        if self.state is State.ENGAGING:
            self.stats.engagements += 1
            sp = self.setpoint
            text = (f"COLAV: GUIDED, steering {int(round(math.degrees(sp.course_rad))) % 360:03d}"
                    f" at {sp.speed_mps:.1f} m/s" if sp is not None else "COLAV: GUIDED")
            self._goto(State.AVOID, t_s, "avoiding", out, _clip(text))
            self._emit_setpoint(t_s, out)
        elif self.state is State.RESUMING:
            self.stats.resumes += 1
            self._resumed_before = True
            self.setpoint = None
            self._reset_counters()
            name = self.s.name(p.mode)
            self._goto(State.TRANSIT, t_s, f"resumed {name}", out, _clip(f"COLAV: resumed {name}"))

    def _mode_failed(self, t_s: float, out: list[Command]) -> None:
        p = self._pending
        assert p is not None
        self._pending = None
        self.stats.mode_failures += 1
        name = self.s.name(p.mode)
        if self.state is State.ENGAGING:
            self.setpoint = None
            self._reset_counters()
            self._blocked_until_s = t_s + self.s.engage_backoff_s
            self._goto(State.TRANSIT, t_s, f"{name} refused", out,
                       _clip(f"COLAV: {name} refused, avoid manually!"), SEVERITY_CRITICAL)
        elif self.state is State.RESUMING:
            self.setpoint = None
            self._reset_counters()
            self.stats.overrides += 1
            self._goto(State.OVERRIDE, t_s, f"resume {name} failed", out,
                       _clip(f"COLAV: resume {name} failed, take control"), SEVERITY_CRITICAL)

    # -- handlers ---------------------------------------------------------------------------------
    def _on_heartbeat(self, ev: Heartbeat, out: list[Command]) -> None:
        prev_mode = self.mode
        self.mode = int(ev.custom_mode)
        self.armed = bool(ev.armed)
        st = self.state
        if st in (State.STANDBY, State.OVERRIDE):
            if self._eligible() and not self.shutting_down:
                self._reset_counters()
                name = self.s.name(self.mode)
                self._goto(State.TRANSIT, ev.t_s, f"watching in {name}", out,
                           _clip(f"COLAV: active, watching in {name}"))
            elif st is State.STANDBY:
                self.reason = "disarmed" if not self.armed else f"mode {self.s.name(self.mode)} not an engage mode"
            return
        if st is State.TRANSIT:
            if not self._eligible():
                why = "disarmed" if not self.armed else f"mode {self.s.name(self.mode)}"
                self._reset_counters()
                self._goto(State.STANDBY, ev.t_s, why, out, _clip(f"COLAV: standby ({why})"))
            return
        # active states: the operator wins
        if not self.armed and self.s.require_armed:
            self._stand_down(ev.t_s, "disarmed", out)
            return
        p = self._pending
        if st is State.ENGAGING:
            if self.mode == self.s.guided_mode:
                if p is not None and p.acked:
                    self._confirmed(ev.t_s, out)
            elif self.mode != self.prior_mode or (prev_mode == self.s.guided_mode):
                self._stand_down(ev.t_s, f"operator took {self.s.name(self.mode)}", out)
        elif st is State.AVOID:
            if self.mode != self.s.guided_mode:
                self._stand_down(ev.t_s, f"operator took {self.s.name(self.mode)}", out)
        elif st is State.RESUMING:
            target = p.mode if p is not None else self.prior_mode
            if self.mode == target:
                if p is not None and p.acked:
                    self._confirmed(ev.t_s, out)
            elif self.mode != self.s.guided_mode:
                self._stand_down(ev.t_s, f"operator took {self.s.name(self.mode)}", out)

    def _on_ack(self, ev: CommandAck, out: list[Command]) -> None:
        p = self._pending
        if ev.command != MAV_CMD_DO_SET_MODE or p is None:
            return
        if ev.result == MAV_RESULT_ACCEPTED:
            p.acked = True
            if self.mode == p.mode:
                self._confirmed(ev.t_s, out)
        elif ev.result == MAV_RESULT_IN_PROGRESS:
            return
        else:  # denied / failed / unsupported / temporarily rejected: retry now
            self._retry_or_fail(ev.t_s, ev.wall_s, out)

    def _retry_or_fail(self, t_s: float, wall_s: float, out: list[Command]) -> None:
        p = self._pending
        assert p is not None
        if p.attempt <= self.s.mode_retries:
            self._request_mode(p.mode, wall_s, out, attempt=p.attempt + 1)
        else:
            self._mode_failed(t_s, out)

    def _on_tick(self, ev: Tick, out: list[Command]) -> None:
        p = self._pending
        if p is not None and ev.wall_s - p.sent_wall_s >= self.s.mode_timeout_s:
            if self.mode == p.mode:          # the heartbeat shows it; the ACK was lost
                self.stats.acks_missing += 1
                self._confirmed(ev.t_s, out)
            else:
                self._retry_or_fail(ev.t_s, ev.wall_s, out)
        if self.state is State.AVOID and self.setpoint is not None:
            if self._last_setpoint_s is None or ev.t_s - self._last_setpoint_s >= self.s.setpoint_period_s - 1e-9 \
                    or ev.t_s < self._last_setpoint_s:
                self._emit_setpoint(ev.t_s, out)

    def _on_shutdown(self, ev: ShutdownRequested, out: list[Command]) -> None:
        if self.shutting_down:
            return
        self.shutting_down = True
        if self.state in (State.ENGAGING, State.AVOID) and self.prior_mode is not None:
            self.setpoint = None
            name = self.s.name(self.prior_mode)
            self._goto(State.RESUMING, ev.t_s, f"shutdown, back to {name}", out,
                       _clip(f"COLAV: shutting down, back to {name}"), SEVERITY_NOTICE)
            self._request_mode(self.prior_mode, ev.wall_s, out)
        elif self.state is State.RESUMING:
            return
        else:
            self._goto(self.state, ev.t_s, "shut down", out, "COLAV: shutting down", SEVERITY_NOTICE)

    def _on_decision(self, ev: DecisionMade, out: list[Command]) -> None:
        d = ev.decision
        self.last_decision = d
        self.stats.decisions += 1
        threat = d.action in (Action.AVOID, Action.EMERGENCY)
        if d.action is Action.EMERGENCY:
            self.stats.emergency_cycles += 1
        if self.shutting_down:
            return
        st = self.state
        # stand-on bookkeeping (any state): COLREGS Rule 17(a)(i), keep course and speed
        if d.action is Action.STAND_ON:
            self.stats.stand_on_cycles += 1
            ids = frozenset(a.target_id for a in d.assessments if a.risk and a.role is Role.STAND_ON)
            if ids != self._stand_on_ids and st is State.TRANSIT:
                a = _primary(d, ids)
                who = _target_label(a.target_id) if a is not None else "target"
                out.append(StatusText(_clip(f"COLAV: stand-on {who}, keep course"), SEVERITY_NOTICE))
                self.reason = f"stand-on {who}, keep course and speed (Rule 17)"
            self._stand_on_ids = ids
        elif st is not State.AVOID:
            self._stand_on_ids = frozenset()
            if st is State.TRANSIT and self.reason.startswith("stand-on"):
                self.reason = f"watching in {self.s.name(self.mode)}"

        if st is State.TRANSIT:
            if threat:
                self._threat_streak += 1
                need = self.s.reengage_cycles if self._resumed_before else self.s.engage_cycles
                if self._threat_streak >= need and ev.t_s >= self._blocked_until_s:
                    self.prior_mode = self.mode
                    self.setpoint = VelocitySetpoint(d.course_rad, d.speed_mps)
                    self._episode_threats = {a.target_id for a in d.assessments if a.risk}
                    self._clear_streak, self._clear_since_s = 0, None
                    self._returning = None
                    self._primary = _primary_key(d)
                    self._parallel = self._stopping = False
                    sev = SEVERITY_CRITICAL if d.action is Action.EMERGENCY else SEVERITY_WARNING
                    self._goto(State.ENGAGING, ev.t_s, "engaging", out, describe(d), sev)
                    self._request_mode(self.s.guided_mode, ev.wall_s, out)
            else:
                self._threat_streak = 0
            return
        if st is State.ENGAGING:
            self.setpoint = VelocitySetpoint(d.course_rad, d.speed_mps)
            self._episode_threats |= {a.target_id for a in d.assessments if a.risk}
            return
        if st is State.AVOID:
            self.setpoint = VelocitySetpoint(d.course_rad, d.speed_mps)
            self._episode_threats |= {a.target_id for a in d.assessments if a.risk}
            key = _primary_key(d)
            commitment = (d.extra or {}).get("commitment")
            parallel = commitment == "parallel"
            stopping = (d.extra or {}).get("hold") == "waypoint_stop"
            if threat and commitment in ("changed", "unending"):
                # the committed manoeuvre no longer clears: side or kind changed - say so (issue: commitment)
                sev = SEVERITY_CRITICAL if d.action is Action.EMERGENCY else SEVERITY_WARNING
                out.append(StatusText(_clip(f"COLAV: plan changed, {_action_words(d)}"), sev))
            elif threat and parallel and not self._parallel:
                # back on the mission course, every vessel passing outside the risk gate (decide's parallel
                # leg, still avoiding: past and clear comes later)
                course_deg = int(round(math.degrees(d.course_rad))) % 360
                out.append(StatusText(_clip(f"COLAV: passing clear, parallel {course_deg:03d}"), SEVERITY_INFO))
            elif threat and stopping and not self._stopping:
                # a speed reduction held on the leg has reached the last waypoint: stopped there (Rule 8(e))
                out.append(StatusText("COLAV: stopping at the last waypoint", SEVERITY_INFO))
            elif threat and (key != self._primary or self._parallel and not parallel):
                sev = SEVERITY_CRITICAL if d.action is Action.EMERGENCY else SEVERITY_WARNING
                out.append(StatusText(describe(d), sev))
            if threat:
                self._primary, self._parallel, self._stopping = key, parallel, stopping
            self._emit_setpoint(ev.t_s, out)     # re-planned every cycle (paper Fig 7)
            clear = self._is_clear(d)
            if clear:
                self._clear_streak += 1
                if self._clear_since_s is None:
                    self._clear_since_s = ev.t_s
                if not ev.on_track:
                    # past and clear, steering back onto the leg before handing back (service.returnleg);
                    # the clear count runs on: on the leg (or abreast of its waypoint) the helm goes back
                    # at once if it has been clear long enough - not ``clear_time_s`` later, by when the
                    # boat has run 25 m past the waypoint it was making for (random-0-0002)
                    # the way back may be held off: the avoidance course on while returning would cross
                    # a bow (Rule 15), the parallel leg while a vessel crosses from port (Rule 17(c));
                    # the operator hears which, and "returning" only once the boat does (HOLD_TEXT)
                    hold = (d.extra or {}).get("hold")
                    said = hold if hold in HOLD_TEXT else "return"
                    if self._returning != said:
                        self._returning = said
                        if said == "return":
                            self.reason = "clear, returning to track"
                        else:
                            self.reason = f"clear, holding {math.degrees(d.course_rad) % 360.0:03.0f}: {HOLD_TEXT[said]}"
                        out.append(StatusText(_clip(f"COLAV: {self.reason}"), SEVERITY_INFO))
                elif (self._clear_streak >= self.s.clear_cycles
                        and ev.t_s - self._clear_since_s >= self.s.clear_time_s
                        and self.prior_mode is not None):
                    name = self.s.name(self.prior_mode)
                    self.setpoint = None
                    self._goto(State.RESUMING, ev.t_s, f"clear, resuming {name}", out,
                               _clip(f"COLAV: clear, resuming {name}"))
                    self._request_mode(self.prior_mode, ev.wall_s, out)
            else:
                self._clear_streak = 0
                self._clear_since_s = None
            return
        # RESUMING / STANDBY / OVERRIDE: decisions are recorded, nothing is commanded

    def _is_clear(self, d: Decision) -> bool:
        """Every encounter of this episode finally past and clear; nothing at risk now (Rule 8(d)).

        With the decision core's encounter memory (``d.memory``) "past and clear" is its judgement
        (``service.decision.memory.past_and_clear``: every remembered encounter released, and an
        encounter whose track vanished stays remembered for a grace period); without it (a stateless
        ``decide_fn``) every threat of the episode must be past its CPA (TCPA < 0)."""
        if d.action is not Action.KEEP:
            return False
        if any(a.risk or a.in_cone and a.tcpa_s > 0 for a in d.assessments):
            return False
        mem = getattr(d, "memory", None)
        if mem is not None:
            return not mem.active
        by_id = {a.target_id: a for a in d.assessments}
        for tid in self._episode_threats:
            a = by_id.get(tid)
            if a is not None and not (a.tcpa_s < 0.0):
                return False
        return True


def settings_from_config(g, mavlink=None, mode_names: dict | None = None) -> GuidanceSettings:
    """Build :class:`GuidanceSettings` from ``service.config.GuidanceConfig`` (+ MavlinkConfig)."""
    rate = getattr(mavlink, "setpoint_rate_hz", 4.0) if mavlink is not None else 4.0
    return GuidanceSettings(
        engage_modes=g.engage_mode_numbers, require_armed=g.require_armed,
        engage_cycles=g.engage_cycles, reengage_cycles=g.reengage_cycles,
        clear_cycles=g.clear_cycles, clear_time_s=g.clear_time_s, mode_timeout_s=g.mode_timeout_s,
        mode_retries=g.mode_retries, engage_backoff_s=g.engage_backoff_s,
        setpoint_period_s=1.0 / rate,
        mode_names=dict(mode_names) if mode_names else dict(ROVER_MODE_NAMES),
    )


__all__ = [
    "Guidance", "GuidanceSettings", "State", "Heartbeat", "DecisionMade", "CommandAck", "Tick",
    "ShutdownRequested", "AutopilotReboot", "SetMode", "VelocitySetpoint", "StatusText", "describe", "settings_from_config",
    "MAV_CMD_DO_SET_MODE", "MAV_RESULT_ACCEPTED", "MAV_RESULT_DENIED",
]
