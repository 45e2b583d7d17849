"""Guidance: what an operator must be able to rely on (issue 12).

Heartbeat races while handing back, an operator switching back to AUTO while the service asks for
GUIDED, a shutdown from every state, IN_PROGRESS / DENIED acknowledgements.  The tests are written
in terms of what the operator sees: after the operator's mode is seen in the autopilot's heartbeats
(a few of them: the stand-down may be confirmed by the heartbeat stream), the service sends no more
SET_MODE or setpoints; a shutdown always hands the helm back or says why.
"""

from __future__ import annotations

import math
import os
import sys

from service.decision.types import Action
from service.guidance import (
    MAV_CMD_DO_SET_MODE, MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_IN_PROGRESS, SetMode,
    ShutdownRequested, State, StatusText, VelocitySetpoint,
)

sys.path.insert(0, os.path.dirname(__file__))
from test_guidance import AUTO, GUIDED, HOLD, Harness, dec, keep_past, of  # noqa: E402

OPERATOR_HEARTBEATS = 3   # heartbeats showing the operator's mode before we expect silence


def commands(out):
    """The commands that move the boat (mode changes and setpoints), not status texts."""
    return [c for c in out if isinstance(c, (SetMode, VelocitySetpoint))]


def transit(**kw):
    h = Harness(**kw)
    h.hb(AUTO, True)
    assert h.g.state is State.TRANSIT
    return h


def avoiding(**kw):
    h = transit(**kw)
    h.engage()
    return h


def resuming(**kw):
    """AVOID -> RESUMING: SET_MODE AUTO sent, not yet confirmed."""
    h = avoiding(**kw)
    out = []
    for _ in range(10):
        out += h.decide(keep_past())
        if h.g.state is State.RESUMING:
            break
    assert h.g.state is State.RESUMING
    assert of(out, SetMode) == [SetMode(AUTO, "AUTO", 1)]
    return h


def silent_after_operator(h, mode, n=OPERATOR_HEARTBEATS, ticks=40):
    """The operator's mode shown in ``n`` heartbeats; then ticks (past every timeout) and, unless
    the operator chose an engage mode (AUTO: the service watches again and may take over on a new
    threat, by design), a threat decision: everything the service sends from then on (must be
    nothing that moves the boat)."""
    for _ in range(n):
        h.tick(0.05)
        h.hb(mode)
    later = []
    for _ in range(ticks):
        later += h.tick(0.1, dwall=0.5)
        h.hb(mode)
    if mode != AUTO:
        later += h.decide(dec())
    return later


# -- RESUMING: heartbeats that the service itself caused --------------------------------------------

def test_resuming_heartbeats_still_showing_guided_do_not_stand_down():
    """Handing back: the autopilot is still in GUIDED (our mode) until it applies SET_MODE AUTO.
    Those heartbeats are ours, not the operator's: the hand-back completes, no OVERRIDE."""
    h = resuming()
    for _ in range(5):
        h.hb(GUIDED)
        assert h.g.state is State.RESUMING
    assert h.g.stats.overrides == 0
    out = h.ack()
    assert h.g.state is State.RESUMING          # ACK, but the heartbeat still shows GUIDED
    out += h.hb(AUTO)
    assert h.g.state is State.TRANSIT and h.g.stats.resumes == 1 and h.g.stats.overrides == 0
    assert "COLAV: resumed AUTO" in [t.text for t in of(out, StatusText)]


def test_resuming_heartbeat_in_the_prior_mode_before_the_ack_waits_for_the_ack():
    """Race: the heartbeat shows AUTO before the COMMAND_ACK arrives: still resuming (no early
    claim), the ACK then completes it."""
    h = resuming()
    h.hb(AUTO)
    assert h.g.state is State.RESUMING and h.g.stats.resumes == 0
    h.ack()
    assert h.g.state is State.TRANSIT and h.g.stats.resumes == 1


def test_resuming_operator_takes_hold_stands_down():
    h = resuming()
    later = silent_after_operator(h, HOLD)
    assert h.g.state is State.OVERRIDE
    assert commands(later) == []


# -- ENGAGING: the operator switches back to AUTO -----------------------------------------------------

def test_engaging_operator_back_to_auto_after_guided_is_an_override():
    """GUIDED requested and seen, not yet acknowledged; the operator switches back to AUTO.  The
    service must not fight the operator by re-sending SET_MODE GUIDED."""
    h = transit()
    out = h.decide(dec())
    assert of(out, SetMode) == [SetMode(GUIDED, "GUIDED", 1)]
    h.hb(GUIDED)                                # the autopilot applied it, the ACK is late
    assert h.g.state is State.ENGAGING
    later = silent_after_operator(h, AUTO)
    assert commands(later) == []
    assert h.g.state is not State.ENGAGING and h.g.state is not State.AVOID
    assert h.g.stats.overrides == 1


def test_engaging_heartbeats_still_in_auto_are_not_an_override():
    """Before the autopilot applies GUIDED its heartbeats still show AUTO: ours to wait for."""
    h = transit()
    h.decide(dec())
    for _ in range(3):
        h.hb(AUTO)
        assert h.g.state is State.ENGAGING
    h.ack()
    h.hb(GUIDED)
    assert h.g.state is State.AVOID and h.g.stats.overrides == 0


def test_engaging_operator_takes_hold_stands_down():
    h = transit()
    h.decide(dec())
    later = silent_after_operator(h, HOLD)
    assert commands(later) == [] and h.g.state is State.OVERRIDE


def test_avoiding_operator_takes_auto_stands_down():
    h = avoiding()
    later = silent_after_operator(h, AUTO)
    assert commands(later) == []
    assert h.g.state is not State.AVOID and h.g.stats.overrides == 1


# -- acknowledgements -----------------------------------------------------------------------------

def test_in_progress_ack_waits_without_retrying():
    """MAV_RESULT_IN_PROGRESS: the autopilot is working on it; no retry, no failure; the final
    ACCEPTED + heartbeat confirms."""
    h = transit()
    h.decide(dec())
    out = h.ack(MAV_RESULT_IN_PROGRESS)
    assert of(out, SetMode) == [] and h.g.state is State.ENGAGING
    assert h.g.stats.mode_retries == 0 and h.g.stats.mode_failures == 0
    h.ack(MAV_RESULT_ACCEPTED)
    h.hb(GUIDED)
    assert h.g.state is State.AVOID


def test_in_progress_ack_then_silence_retries_after_the_timeout():
    h = transit()
    h.decide(dec())
    h.ack(MAV_RESULT_IN_PROGRESS)
    out = h.tick(0.1, dwall=1.1)
    assert of(out, SetMode) == [SetMode(GUIDED, "GUIDED", 2)]


def test_in_progress_does_not_count_as_accepted():
    """An IN_PROGRESS ACK followed by a GUIDED heartbeat is not yet confirmed (until the timeout
    accepts the heartbeat)."""
    h = transit()
    h.decide(dec())
    h.ack(MAV_RESULT_IN_PROGRESS)
    h.hb(GUIDED)
    assert h.g.state is State.ENGAGING
    h.tick(0.1, dwall=1.1)
    assert h.g.state is State.AVOID and h.g.stats.acks_missing == 1


def test_denied_ack_retries_then_gives_up_and_says_so():
    h = transit()
    h.decide(dec())
    sent = []
    for _ in range(3):
        out = h.ack(MAV_RESULT_DENIED)
        sent += of(out, SetMode)
    assert sent == [SetMode(GUIDED, "GUIDED", 2), SetMode(GUIDED, "GUIDED", 3)]
    assert h.g.state is State.TRANSIT
    texts = [t.text for t in of(out, StatusText)]
    assert texts == ["COLAV: GUIDED refused, avoid manually!"]


def test_ack_for_another_command_is_ignored():
    h = transit()
    h.decide(dec())
    h.ack(MAV_RESULT_ACCEPTED, command=MAV_CMD_DO_SET_MODE + 1)
    h.hb(GUIDED)
    assert h.g.state is State.ENGAGING


# -- shutdown from every state --------------------------------------------------------------------

def test_shutdown_during_engaging_hands_back_to_the_prior_mode():
    """SET_MODE GUIDED may already be applied: a shutdown while engaging must ask for AUTO back."""
    h = transit()
    h.decide(dec())
    h.hb(GUIDED)                                # applied, not acknowledged
    out = h.ev(ShutdownRequested(h.t, h.wall))
    assert of(out, SetMode) == [SetMode(AUTO, "AUTO", 1)]
    assert h.g.state is State.RESUMING and not h.g.handback_done
    h.ack()
    h.hb(AUTO)
    assert h.g.handback_done and h.g.mode == AUTO


def test_shutdown_while_resuming_keeps_the_hand_back_going():
    """Already handing back: no second SET_MODE, no status noise; the hand-back completes."""
    h = resuming()
    out = h.ev(ShutdownRequested(h.t, h.wall))
    assert commands(out) == [] and h.g.state is State.RESUMING and not h.g.handback_done
    assert h.decide(dec()) == []                # no re-engagement while shutting down
    h.ack()
    h.hb(AUTO)
    assert h.g.handback_done and h.g.state is State.TRANSIT


def test_shutdown_while_resuming_retries_a_lost_hand_back():
    h = resuming()
    h.ev(ShutdownRequested(h.t, h.wall))
    out = h.tick(0.1, dwall=1.1)
    assert of(out, SetMode) == [SetMode(AUTO, "AUTO", 2)]


def test_shutdown_from_avoid_sends_no_more_setpoints():
    h = avoiding()
    out = h.ev(ShutdownRequested(h.t, h.wall))
    assert of(out, SetMode) == [SetMode(AUTO, "AUTO", 1)]
    later = []
    for _ in range(10):
        later += h.tick(0.3)
    assert of(later, VelocitySetpoint) == []


def test_setpoint_streamed_at_the_configured_rate_while_avoiding():
    h = avoiding()
    sps = 0
    for _ in range(40):                         # 40 x 0.05 s = 2 s at 4 Hz
        sps += len(of(h.tick(0.05), VelocitySetpoint))
    assert 7 <= sps <= 9
    assert all(math.isclose(s.course_rad, math.radians(35.0)) for s in of(h.tick(0.3), VelocitySetpoint))


def test_emergency_decision_engages_with_a_critical_text():
    h = transit()
    out = h.decide(dec(Action.EMERGENCY))
    texts = of(out, StatusText)
    assert texts and texts[0].severity == 2 and "EMERGENCY" in texts[0].text
    assert of(out, SetMode) == [SetMode(GUIDED, "GUIDED", 1)]
