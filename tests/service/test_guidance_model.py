"""Guidance as a model (issue 12): random sequences of heartbeats, ACKs (accepted, IN_PROGRESS,
denied), operator mode changes, threats, clears, timeouts and shutdowns, checked step by step
against a reference transition table written from the guidance docstring, and against the
invariants an operator relies on:

* never commands (SET_MODE, setpoints) after an operator override, until the operator puts the
  autopilot back in an engage mode;
* on shutdown, from any state: hands back (SET_MODE to the prior mode) or says why not, and is
  never left holding the helm;
* never stands down on a heartbeat that it caused (GUIDED while engaging or handing back, the old
  mode while the autopilot has not applied GUIDED yet).

Stand-down may need the operator's mode in more than one heartbeat (confirmation by the stream):
the model allows up to ``GRACE`` consecutive operator heartbeats before it insists on OVERRIDE.
"""

from __future__ import annotations

from dataclasses import dataclass

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
from test_guidance import dec, keep_past  # noqa: E402

from service.decision.types import Action  # noqa: E402
from service.guidance import (  # noqa: E402
    MAV_CMD_DO_SET_MODE, MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_IN_PROGRESS, CommandAck, DecisionMade,
    Guidance, GuidanceSettings, Heartbeat, SetMode, ShutdownRequested, State, StatusText, Tick, VelocitySetpoint,
)

AUTO, GUIDED, HOLD, MANUAL = 10, 15, 4, 0
S = State
ACTIVE = {S.ENGAGING, S.AVOID, S.RESUMING}
GRACE = 3            # operator heartbeats the service may take to confirm a stand-down
RETRIES = 1
TIMEOUT_S = 1.0


@dataclass
class Pending:
    mode: int
    attempt: int
    sent_wall: float
    acked: bool = False


class Model:
    """The reference: (state, event) -> (next state, commands), from the guidance docstring."""

    def __init__(self):
        self.state = S.STANDBY
        self.mode = None
        self.prev_mode = None
        self.armed = False
        self.prior = None
        self.pending: Pending | None = None
        self.shutting_down = False
        self.seen_guided = False     # GUIDED shown since this engagement began

    def eligible(self):
        return self.mode == AUTO and self.armed

    def request(self, mode, wall, attempt=1):
        self.pending = Pending(mode, attempt, wall)
        return [("set_mode", mode, attempt)]

    def confirmed(self):
        self.pending = None
        if self.state is S.ENGAGING:
            self.state = S.AVOID
        elif self.state is S.RESUMING:
            self.state = S.TRANSIT

    def retry_or_fail(self, wall):
        p = self.pending
        if p.attempt <= RETRIES:
            return self.request(p.mode, wall, p.attempt + 1)
        self.pending = None
        self.state = S.TRANSIT if self.state is S.ENGAGING else S.OVERRIDE   # refused engage / failed resume
        return []

    def override(self):
        self.pending = None
        self.state = S.OVERRIDE

    # each returns (expected SET_MODEs, "operator" flag: this heartbeat is an operator stand-down)
    def heartbeat(self, mode, armed):
        self.prev_mode, self.mode, self.armed = self.mode, mode, armed
        st = self.state
        if st in (S.STANDBY, S.OVERRIDE):
            if self.eligible() and not self.shutting_down:
                self.state = S.TRANSIT
            return [], False
        if st is S.TRANSIT:
            if not self.eligible():
                self.state = S.STANDBY
            return [], False
        if not armed:
            return [], True
        p = self.pending
        if st is S.ENGAGING:
            if mode == GUIDED:                       # ours
                self.seen_guided = True
                if p is not None and p.acked:
                    self.confirmed()
                return [], False
            if mode == self.prior and not self.seen_guided:
                return [], False                     # not applied yet: ours to wait for
            return [], True
        if st is S.AVOID:
            return [], mode != GUIDED
        # RESUMING
        target = p.mode if p is not None else self.prior
        if mode == target:
            if p is not None and p.acked:
                self.confirmed()
            return [], False
        return [], mode != GUIDED                    # GUIDED: still ours, the hand-back is under way

    def ack(self, result, wall):
        p = self.pending
        if p is None:
            return []
        if result == MAV_RESULT_ACCEPTED:
            p.acked = True
            if self.mode == p.mode:
                self.confirmed()
            return []
        if result == MAV_RESULT_IN_PROGRESS:
            return []
        return self.retry_or_fail(wall)

    def tick(self, wall):
        p = self.pending
        if p is not None and wall - p.sent_wall >= TIMEOUT_S:
            if self.mode == p.mode:
                self.confirmed()
                return []
            return self.retry_or_fail(wall)
        return []

    def decision(self, threat, clear, wall):
        if self.shutting_down:
            return []
        if self.state is S.TRANSIT and threat:
            self.prior = self.mode
            self.state = S.ENGAGING
            self.seen_guided = False
            return self.request(GUIDED, wall)
        if self.state is S.AVOID and clear:
            self.state = S.RESUMING
            return self.request(self.prior, wall)
        return []

    def shutdown(self, wall):
        if self.shutting_down:
            return []
        self.shutting_down = True
        if self.state in (S.ENGAGING, S.AVOID):
            self.state = S.RESUMING
            return self.request(self.prior, wall)
        return []


class GuidanceMachine(RuleBasedStateMachine):
    def __init__(self):
        super().__init__()
        self.g = Guidance(GuidanceSettings(engage_cycles=1, reengage_cycles=1, clear_cycles=1, clear_time_s=0.0,
                                           mode_timeout_s=TIMEOUT_S, mode_retries=RETRIES, engage_backoff_s=0.0))
        self.m = Model()
        self.t = 0.0
        self.wall = 1000.0
        self.op_streak = 0          # consecutive operator heartbeats not yet honoured by the service
        self.overridden = False     # the operator has taken over (OVERRIDE seen)
        self.last_out: list = []
        self.heartbeat(AUTO, True)  # start watching (STANDBY -> TRANSIT is tested from every state below)

    # -- driving --------------------------------------------------------------------------------
    def _step(self, event, model_fn, *args):
        self.t += 0.1
        self.wall += 0.1
        ev = event(self.t, self.wall, *args) if args else event(self.t, self.wall)
        before = self.g.state
        out = self.g.handle(ev)
        self.last_out = out
        return before, out

    def _check_set_modes(self, out, want):
        got = [("set_mode", c.custom_mode, c.attempt) for c in out if isinstance(c, SetMode)]
        assert got == want, (got, want, self.g.state, self.m.state)

    def _check_common(self, out, before):
        assert self.g.state is self.m.state, (self.g.state, self.m.state)
        if any(isinstance(c, VelocitySetpoint) for c in out):   # streamed only while avoiding
            assert S.AVOID in (before, self.g.state)
        if self.g.state is S.OVERRIDE:
            self.overridden = True
        if self.overridden:
            if self.g.state is S.TRANSIT:
                self.overridden = False      # the operator gave the watch back (engage mode)
            else:
                assert not [c for c in out if isinstance(c, (SetMode, VelocitySetpoint))], out

    @rule(mode=st.sampled_from([AUTO, GUIDED, GUIDED, HOLD, MANUAL]), armed=st.sampled_from([True] * 5 + [False]),
          gate=st.integers(0, 2))
    def odd_heartbeat(self, mode, armed, gate):
        """A heartbeat in any mode, armed or not (a third of the draws: most heartbeats are steady)."""
        if gate == 0:
            self.heartbeat(mode, armed)

    def heartbeat(self, mode, armed):
        pre_model = (self.m.state, self.m.pending, self.m.prev_mode, self.m.mode, self.m.armed)
        before, out = self._step(Heartbeat, None, mode, armed)
        want, operator = self.m.heartbeat(mode, armed)
        if operator:
            # the operator took another mode (or disarmed) while the service was active
            self.op_streak += 1
            if self.g.state is S.OVERRIDE:
                self.m.override()
                self.op_streak = 0
            else:
                assert self.g.state is before, (before, self.g.state)
                assert self.op_streak < GRACE, "operator's mode seen in %d heartbeats, still active" % self.op_streak
                # not yet honoured: the model stays where it was
                self.m.state = pre_model[0]
                return
        else:
            self.op_streak = 0
            # never stands down on a heartbeat it caused
            assert not (before in ACTIVE and self.g.state is S.OVERRIDE), (before, mode, armed)
        self._check_set_modes(out, want)
        self._check_common(out, before)

    @rule()
    def steady_heartbeat(self):
        """The 1 Hz heartbeat, nothing changed (armed, in the mode the autopilot is in)."""
        self.heartbeat(self.g.mode if self.g.mode is not None else AUTO, True)

    @rule(ack_first=st.booleans(), in_progress=st.booleans())
    def autopilot_obeys(self, ack_first, in_progress):
        """The autopilot applies the last SET_MODE: ACK (maybe IN_PROGRESS first) and heartbeat."""
        p = self.g._pending
        if p is None:
            return
        if in_progress:
            self.ack(MAV_RESULT_IN_PROGRESS)
        if ack_first:
            self.ack(MAV_RESULT_ACCEPTED)
            self.heartbeat(p.mode, True)
        else:
            self.heartbeat(p.mode, True)
            self.ack(MAV_RESULT_ACCEPTED)

    @rule()
    def autopilot_applies_ack_late(self):
        """The autopilot applies the last SET_MODE; its ACK is late (or lost)."""
        p = self.g._pending
        if p is not None:
            self.heartbeat(p.mode, True)

    @rule(mode=st.sampled_from([AUTO, AUTO, HOLD, MANUAL]))
    def operator_takes(self, mode):
        """The operator switches mode on the RC or the GCS: every heartbeat from now shows it."""
        for _ in range(GRACE):
            self.heartbeat(mode, True)

    @rule(result=st.sampled_from([MAV_RESULT_ACCEPTED, MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS, MAV_RESULT_DENIED]))
    def ack(self, result):
        before, out = self._step(CommandAck, None, MAV_CMD_DO_SET_MODE, result)
        self._check_set_modes(out, self.m.ack(result, self.wall))
        self._check_common(out, before)

    @rule(dwall=st.sampled_from([0.1, 0.4, 1.2]))
    def tick(self, dwall):
        self.wall += dwall
        before, out = self._step(Tick, None)
        self._check_set_modes(out, self.m.tick(self.wall))
        self._check_common(out, before)

    @rule()
    def threat(self):
        self.decision("threat")

    @rule()
    def clear(self):
        self.decision("clear")

    @rule(kind=st.sampled_from(["threat", "emergency", "clear", "keep"]))
    def decision(self, kind):
        d = {"threat": dec(), "emergency": dec(Action.EMERGENCY), "clear": keep_past(), "keep": dec(Action.KEEP)}[kind]
        before, out = self._step(DecisionMade, None, d)
        # "keep" without assessments: the threat's track is gone -- clear too (nothing left at risk)
        self._check_set_modes(out, self.m.decision(kind in ("threat", "emergency"), kind in ("clear", "keep"),
                                                   self.wall))
        self._check_common(out, before)

    @precondition(lambda self: not self.m.shutting_down)
    @rule(now=st.integers(0, 5))
    def shutdown(self, now):
        if now:          # a shutdown ends the interesting part of a run: request it a sixth of the time
            return
        before, out = self._step(ShutdownRequested, None)
        want = self.m.shutdown(self.wall)
        self._check_set_modes(out, want)
        self._check_common(out, before)
        # hands back, or says why, from any state; never left holding the helm
        if before in (S.ENGAGING, S.AVOID):
            assert want and self.g.state is S.RESUMING
        elif before is S.RESUMING:
            assert self.g.state is S.RESUMING and self.g._pending is not None   # the hand-back goes on
        else:
            assert any(isinstance(c, StatusText) and "shutting down" in c.text for c in out)
            assert self.g.handback_done

    @invariant()
    def never_holds_the_helm_outside_avoid(self):
        assert self.g.commanding == (self.g.state is S.AVOID)

    @invariant()
    def shut_down_service_never_engages(self):
        if self.g.shutting_down:
            assert self.g.state is not S.ENGAGING and self.g.state is not S.AVOID


TestGuidanceModel = GuidanceMachine.TestCase
# USV_COLAV_MODEL_EXAMPLES: fewer runs for `make mutation` (each mutant re-runs this test)
TestGuidanceModel.settings = settings(max_examples=int(os.environ.get("USV_COLAV_MODEL_EXAMPLES", "300")), stateful_step_count=40, deadline=None,
                                      suppress_health_check=[HealthCheck.too_slow])


def test_the_model_checks_a_shutdown_while_handing_back():
    """The random runs seldom request a shutdown in RESUMING (a sixth of the shutdown draws, in a short
    state): this sequence makes the model's checks of it run every time - the hand-back goes on."""
    m = GuidanceMachine()
    m.threat()
    assert m.g.state is S.ENGAGING
    m.autopilot_obeys(ack_first=True, in_progress=False)
    assert m.g.state is S.AVOID
    m.clear()
    assert m.g.state is S.RESUMING
    m.shutdown(0)
    assert m.g.state is S.RESUMING and m.g.shutting_down
    m.never_holds_the_helm_outside_avoid()
    m.shut_down_service_never_engages()
    m.autopilot_obeys(ack_first=False, in_progress=True)
    assert m.g.state is S.TRANSIT and m.g.handback_done
