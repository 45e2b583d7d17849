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

import pytest

from service.decision.types import Action
from service.guidance import (
    MAV_CMD_DO_SET_MODE, MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_IN_PROGRESS, SetMode,
    ShutdownRequested, State, StatusText, Tick, VelocitySetpoint,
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
    assert h.g.stats.setpoints == sps + 1        # + the one sent on confirmation
    assert all(math.isclose(s.course_rad, math.radians(35.0)) for s in of(h.tick(0.3), VelocitySetpoint))


def test_emergency_decision_engages_with_a_critical_text():
    h = transit()
    out = h.decide(dec(Action.EMERGENCY))
    texts = of(out, StatusText)
    assert texts and texts[0].severity == 2 and "EMERGENCY" in texts[0].text
    assert of(out, SetMode) == [SetMode(GUIDED, "GUIDED", 1)]
    assert h.g.stats.emergency_cycles == 1


# -- what the operator sees: texts, severities, reasons, status, counters ------------------------

def texts(out):
    return [(t.text, t.severity) for t in of(out, StatusText)]


def test_refused_takeover_is_reported_critically_and_backs_off():
    h = transit(engage_backoff_s=4.0)
    h.decide(dec())
    t_fail = None
    for _ in range(3):
        out = h.ack(MAV_RESULT_DENIED)
        t_fail = h.t
    assert texts(out) == [("COLAV: GUIDED refused, avoid manually!", 2)]
    assert h.g.state is State.TRANSIT and h.g.reason == "GUIDED refused"
    assert h.g.status()["state_since_s"] == t_fail
    st = h.g.status()
    assert st["state"] == "transit" and st["setpoint_course_deg"] is None and st["pending_mode"] is None
    assert (h.g.stats.mode_failures, h.g.stats.mode_requests, h.g.stats.mode_retries, h.g.stats.overrides) == (1, 3, 2, 0)
    # backs off: no new takeover for engage_backoff_s, then it tries again
    assert of(h.decide(dec(), dt=1.0), SetMode) == []
    assert of(h.decide(dec(), dt=2.0), SetMode) == []
    assert of(h.decide(dec(), dt=1.1), SetMode) == [SetMode(GUIDED, "GUIDED", 1)]


def test_failed_hand_back_tells_the_operator_to_take_control():
    h = resuming(mode_retries=1)
    out = []
    for _ in range(2):
        out = h.ack(MAV_RESULT_DENIED)
    assert texts(out) == [("COLAV: resume AUTO failed, take control", 2)]
    assert h.g.state is State.OVERRIDE and h.g.reason == "resume AUTO failed"
    assert h.g.status()["state_since_s"] == h.t
    assert (h.g.stats.mode_failures, h.g.stats.overrides, h.g.stats.resumes) == (1, 1, 0)
    st = h.g.status()
    assert st["setpoint_course_deg"] is None and st["setpoint_speed_mps"] is None and st["pending_mode"] is None
    assert commands(h.decide(dec())) == []


def test_shutdown_texts_and_reasons():
    h = avoiding()
    out = h.ev(ShutdownRequested(h.t, h.wall))
    assert texts(out) == [("COLAV: shutting down, back to AUTO", 5)]
    assert h.g.reason == "shutdown, back to AUTO" and h.g.status()["state_since_s"] == h.t
    st = h.g.status()
    assert st["state"] == "resuming" and st["pending_mode"] == "AUTO" and st["setpoint_course_deg"] is None
    h2 = transit()
    out = h2.ev(ShutdownRequested(h2.t, h2.wall))
    assert texts(out) == [("COLAV: shutting down", 5)] and h2.g.reason == "shut down"
    assert h2.ev(ShutdownRequested(h2.t, h2.wall)) == []          # said once


def test_status_while_avoiding_tells_everything():
    h = avoiding()
    st = h.g.status()
    assert st == {"state": "avoid", "reason": "avoiding", "mode": "GUIDED", "armed": True, "prior_mode": "AUTO",
                  "stand_on": [], "setpoint_course_deg": 35.0, "setpoint_speed_mps": 5.0, "last_action": "avoid",
                  "pending_mode": None, "state_since_s": h.t}
    assert (h.g.stats.engagements, h.g.stats.transitions, h.g.stats.decisions) == (1, 3, 1)
    assert h.g.commanding and not h.g.handback_done


def test_status_before_any_heartbeat():
    from service.guidance import Guidance
    g = Guidance()
    assert g.status() == {"state": "standby", "reason": "no heartbeat yet", "mode": "?", "armed": False,
                          "prior_mode": None, "stand_on": [], "setpoint_course_deg": None,
                          "setpoint_speed_mps": None, "last_action": None, "pending_mode": None,
                          "state_since_s": None}


def test_settings_from_config_maps_every_field():
    from service.config import GuidanceConfig, MavlinkConfig
    from service.guidance import settings_from_config
    g = GuidanceConfig(engage_modes=["AUTO", "RTL"], require_armed=False, engage_cycles=2, reengage_cycles=3,
                       clear_cycles=4, clear_time_s=6.5, mode_timeout_s=0.7, mode_retries=5, engage_backoff_s=8.0)
    s = settings_from_config(g, MavlinkConfig(url="tcp:127.0.0.1:9", setpoint_rate_hz=5.0), {10: "AUTO", 11: "RTL"})
    assert s.engage_modes == frozenset({10, 11}) and s.require_armed is False
    assert (s.engage_cycles, s.reengage_cycles, s.clear_cycles) == (2, 3, 4)
    assert (s.clear_time_s, s.mode_timeout_s, s.mode_retries, s.engage_backoff_s) == (6.5, 0.7, 5, 8.0)
    assert s.setpoint_period_s == 0.2 and s.mode_names == {10: "AUTO", 11: "RTL"}
    d = settings_from_config(GuidanceConfig())
    assert d.setpoint_period_s == 0.25 and d.mode_names[15] == "GUIDED" and d.engage_modes == frozenset({10})


# -- details an operator reads or relies on (mutation survivors, docs/testing.md) --------------------

def test_statustext_never_longer_than_the_mavlink_field():
    from service.guidance import STATUSTEXT_MAX, _clip
    assert _clip("x" * 50) == "x" * 50
    assert _clip("x" * 51) == "x" * 49 + "~" and len(_clip("y" * 200)) == STATUSTEXT_MAX
    from service.decision.types import Encounter, Role
    from test_guidance import assess
    d = dec(assessments=(assess("radar:" + "r" * 40, enc=Encounter.CROSSING_GIVE_WAY, role=Role.GIVE_WAY),))
    from service.guidance import describe
    assert len(describe(d)) <= STATUSTEXT_MAX


def test_describe_keeps_the_encounter_word_when_the_text_fits_exactly():
    from service.guidance import STATUSTEXT_MAX, describe
    from test_guidance import assess
    # "COLAV: give-way head-on MMSI <id>, alter 035": choose the id so that it is exactly 50 chars
    base = len("COLAV: give-way head-on MMSI , alter 035")
    tid = "9" * (STATUSTEXT_MAX - base)
    text = describe(dec(assessments=(assess("mmsi:" + tid),)))
    assert len(text) == STATUSTEXT_MAX and "head-on" in text
    longer = describe(dec(assessments=(assess("mmsi:" + tid + "9"),)))
    assert "head-on" not in longer and longer.startswith("COLAV: give-way MMSI")


def test_describe_reports_a_small_course_change_as_a_course():
    """>= 0.5 deg of course change is reported as the new course even with a speed change too."""
    from service.guidance import describe
    d = dec(course_deg=1.0, dcourse_deg=1.0)
    d = type(d)(d.action, d.course_rad, 4.0, d.delta_course_rad, -1.0, d.cost, d.feasible, d.assessments)
    assert describe(d).endswith("alter 001")
    d2 = type(d)(d.action, 0.0, 4.0, 0.0, -1.0, d.cost, d.feasible, d.assessments)
    assert describe(d2).endswith("speed 4.0 m/s")


def test_primary_target_is_the_one_at_its_cpa_now():
    """Two risk targets: one at its closest approach right now (TCPA 0), one 10 s from it: the
    status text names the one at CPA (the most urgent)."""
    from service.guidance import describe
    from test_guidance import assess
    d = dec(assessments=(assess("mmsi:222", tcpa=10.0, binding=False, rng=100.0),
                         assess("mmsi:111", tcpa=0.0, binding=False, rng=300.0)))
    assert "MMSI 111" in describe(d)


def test_target_exactly_at_cpa_is_not_past_and_clear():
    """Rule 8(d): keep the action until the other vessel is *past* and clear: TCPA 0 is not past."""
    from test_guidance import assess
    h = avoiding()
    at_cpa = dec(Action.KEEP, 0.0, 5.0, (assess(risk=False, tcpa=0.0, binding=False),), 0.0)
    for _ in range(20):
        h.decide(at_cpa)
    assert h.g.state is State.AVOID


def test_emergency_while_avoiding_is_announced_critically():
    from test_guidance import assess
    h = avoiding()
    out = h.decide(dec(Action.EMERGENCY, assessments=(assess("mmsi:999"),)))
    t = of(out, StatusText)
    assert [x.severity for x in t] == [2] and "EMERGENCY" in t[0].text and "MMSI 999" in t[0].text
    out = h.decide(dec(Action.AVOID, assessments=(assess("mmsi:998"),)))
    assert [x.severity for x in of(out, StatusText)] == [4]


def test_stand_on_notice_severity():
    from service.decision.types import Encounter, Role
    from test_guidance import assess
    h = transit()
    so = dec(Action.STAND_ON, 0.0, 5.0, (assess(enc=Encounter.CROSSING_STAND_ON, role=Role.STAND_ON),), 0.0)
    assert [(t.text, t.severity) for t in of(h.decide(so), StatusText)] == [("COLAV: stand-on MMSI 123, keep course", 5)]


@pytest.mark.parametrize("where", ["engaging", "avoid", "resuming"])
def test_override_time_is_recorded(where):
    h = {"engaging": lambda: _engaging(), "avoid": avoiding, "resuming": resuming}[where]()
    for _ in range(OPERATOR_HEARTBEATS):        # the stand-down may wait for the stream to confirm
        h.tick(0.3)
        h.hb(HOLD)
        if h.g.state is State.OVERRIDE:
            break
    assert h.g.state is State.OVERRIDE and h.g.status()["state_since_s"] == h.t
    assert h.g.reason == "operator took HOLD"


def _engaging():
    h = transit()
    h.decide(dec())
    return h


def test_status_after_a_resume_has_no_setpoint():
    h = resuming()
    h.ack()
    h.hb(AUTO)
    assert h.g.state is State.TRANSIT
    st = h.g.status()
    assert st["setpoint_course_deg"] is None and st["setpoint_speed_mps"] is None and st["reason"] == "resumed AUTO"


def test_one_setpoint_per_instant():
    """A tick at the same autopilot time as the last setpoint does not send it again (a clock
    going backwards does: the autopilot rebooted)."""
    h = avoiding()
    h.tick(0.3)
    out = h.ev(Tick(h.t, h.wall))
    assert of(out, VelocitySetpoint) == []
    out = h.ev(Tick(h.t - 5.0, h.wall))
    assert len(of(out, VelocitySetpoint)) == 1


def test_mode_timeout_is_inclusive():
    """The retry goes out when mode_timeout_s has elapsed, not one tick later."""
    from service.guidance import DecisionMade
    h = transit()
    h.ev(DecisionMade(1.0, 200.0, dec()))
    assert of(h.ev(Tick(1.5, 200.5)), SetMode) == []
    assert of(h.ev(Tick(2.0, 201.0)), SetMode) == [SetMode(GUIDED, "GUIDED", 2)]


def test_settings_from_config_without_a_rate_uses_4_hz():
    from types import SimpleNamespace

    from service.config import GuidanceConfig
    from service.guidance import settings_from_config
    assert settings_from_config(GuidanceConfig(), SimpleNamespace()).setpoint_period_s == 0.25


def test_stand_on_without_a_named_target():
    h = transit()
    so = dec(Action.STAND_ON, 0.0, 5.0, (), 0.0)
    assert [t.text for t in of(h.decide(so), StatusText)] == []        # nothing at risk to stand on for
    from service.decision.types import Encounter, Role
    from test_guidance import assess
    so = dec(Action.STAND_ON, 0.0, 5.0, (assess("mmsi:5", enc=Encounter.CROSSING_STAND_ON, role=Role.STAND_ON),), 0.0)
    assert [t.text for t in of(h.decide(so), StatusText)] == ["COLAV: stand-on MMSI 5, keep course"]


def test_setpoint_rate_of_2_hz_is_allowed_and_slower_is_not():
    from service.guidance import GuidanceSettings
    assert GuidanceSettings(setpoint_period_s=0.5).setpoint_period_s == 0.5
    with pytest.raises(ValueError, match="setpoint_period_s must be <= 0.5"):
        GuidanceSettings(setpoint_period_s=0.51)


# -- issue 12: the clear streak and the return (mutation testing) ---------------------------------------

def test_a_threat_between_clear_cycles_restarts_the_clear_count():
    """clear_cycles consecutive clear decisions are needed: a threat in between starts the count afresh."""
    h = avoiding(clear_cycles=3, clear_time_s=0.0)
    for d in (keep_past(), keep_past(), dec(), keep_past(), keep_past()):
        assert not of(h.decide(d), SetMode)
        assert h.g.state is State.AVOID
    out = h.decide(keep_past())
    assert h.g.state is State.RESUMING and of(out, SetMode) == [SetMode(AUTO, "AUTO", 1)]


def test_clear_but_off_the_leg_returns_to_the_track_first_and_says_so():
    from service.guidance import DecisionMade
    h = avoiding(clear_cycles=1, clear_time_s=0.0)
    h.t += 0.2
    out = h.ev(DecisionMade(h.t, h.wall, keep_past(), on_track=False))
    assert h.g.state is State.AVOID and not of(out, SetMode)
    assert [s.text for s in of(out, StatusText)] == ["COLAV: clear, returning to track"]
    assert h.g.status()["reason"] == "clear, returning to track"
    h.t += 0.2
    out = h.ev(DecisionMade(h.t, h.wall, keep_past(), on_track=False))
    assert not of(out, StatusText)                                     # said once
    out = h.decide(keep_past())                                        # back on the leg: hand back
    assert h.g.state is State.RESUMING and of(out, SetMode) == [SetMode(AUTO, "AUTO", 1)]


def test_a_held_way_back_is_said_as_a_hold_and_the_return_when_it_starts():
    """The way back held off (``Decision.extra["hold"]``: the avoidance course for Rule 15, the parallel
    leg for Rule 17(c)) is no "returning to track": the operator hears the hold and the course held,
    once, then "returning" when the boat turns back (session 16 left "clear, returning to track" said
    while the Rule 15 hold went on for minutes)."""
    import dataclasses

    from service.guidance import HOLD_TEXT, STATUSTEXT_MAX, DecisionMade
    h = avoiding(clear_cycles=1, clear_time_s=0.0)

    def step(extra, course_deg=87.0):
        h.t += 0.2
        d = dataclasses.replace(keep_past(), course_rad=math.radians(course_deg), extra=extra)
        return [s.text for s in of(h.ev(DecisionMade(h.t, h.wall, d, on_track=False)), StatusText)]

    assert step({"hold": "rule15"}) == ["COLAV: clear, holding 087: way back crosses a bow"]
    assert h.g.status()["reason"] == "clear, holding 087: way back crosses a bow"
    assert step({"hold": "rule15"}, 88.0) == []                        # said once
    assert h.g.state is State.AVOID
    assert step({"hold": "rule17c"}, 5.0) == ["COLAV: clear, holding 005: port vessel crossing"]
    assert step({}) == ["COLAV: clear, returning to track"]
    assert step({}) == []
    assert step({"hold": "rule15"}) == ["COLAV: clear, holding 087: way back crosses a bow"]   # held again
    assert step({"hold": "something else"}) == ["COLAV: clear, returning to track"]
    assert all(len(f"COLAV: clear, holding 359: {t}") <= STATUSTEXT_MAX for t in HOLD_TEXT.values())
    assert h.g.state is State.AVOID and h.g.setpoint is not None


def test_clear_long_enough_while_returning_hands_back_as_soon_as_the_boat_is_on_the_leg():
    """The clear count runs on while the boat steers back: it was clear for clear_cycles and clear_time_s
    before it reached the leg, so the helm goes back on the first cycle on it (it used to wait
    clear_time_s more, and a boat making for its last waypoint ran 25 m past it: random-0-0002)."""
    from service.guidance import DecisionMade
    h = avoiding(clear_cycles=3, clear_time_s=2.0)
    for _ in range(15):                       # 3 s clear, off the leg: steering back, never handing back
        h.t += 0.2
        out = h.ev(DecisionMade(h.t, h.wall, keep_past(), on_track=False))
        assert h.g.state is State.AVOID and not of(out, SetMode)
    h.t += 0.2
    out = h.ev(DecisionMade(h.t, h.wall, keep_past(), on_track=True))
    assert h.g.state is State.RESUMING and of(out, SetMode) == [SetMode(AUTO, "AUTO", 1)]


def test_a_threat_while_returning_restarts_the_clear_count():
    from service.guidance import DecisionMade
    h = avoiding(clear_cycles=3, clear_time_s=2.0)
    for i in range(15):
        h.t += 0.2
        h.ev(DecisionMade(h.t, h.wall, dec() if i == 10 else keep_past(), on_track=False))
    for _ in range(4):                        # 0.8 s since the threat: not clear long enough yet
        h.t += 0.2
        out = h.ev(DecisionMade(h.t, h.wall, keep_past(), on_track=True))
        assert h.g.state is State.AVOID and not of(out, SetMode)


# -- issue 12: the settings the operator configures (service/guidance_events.py) --------------------------

def test_guidance_settings_refuse_a_slow_setpoint_rate_or_guided_as_an_engage_mode_saying_why():
    from service.guidance import GuidanceSettings
    with pytest.raises(ValueError, match=r"^setpoint_period_s must be <= 0\.5 \(>= 2 Hz while avoiding\)$"):
        GuidanceSettings(setpoint_period_s=1.0)
    with pytest.raises(ValueError, match=r"^the guided mode cannot be an engage mode$"):
        GuidanceSettings(engage_modes=frozenset({10, 15}), guided_mode=15)
    GuidanceSettings(setpoint_period_s=0.5)                    # exactly 2 Hz is allowed


def test_a_mode_without_a_name_is_shown_by_its_number():
    from service.guidance import GuidanceSettings
    s = GuidanceSettings()
    assert s.name(10) == "AUTO" and s.name(99) == "MODE99" and s.name(None) == "?"


# -- issue 12, session 8: survivors of the seed-23 sample -----------------------------------------

def test_a_changed_plan_is_told_with_its_new_course_or_speed():
    """The decision replaced its committed manoeuvre (side or kind changed, or it would never end):
    the GCS hears 'plan changed' and the new order, a warning (critical in an emergency)."""
    import dataclasses
    h = avoiding()
    changed = dataclasses.replace(dec(course_deg=70.0, dcourse_deg=70.0), extra={"commitment": "changed"})
    assert texts(h.decide(changed)) == [("COLAV: plan changed, alter 070", 4)]
    slower = dataclasses.replace(dec(course_deg=70.0, speed=2.0, dcourse_deg=0.0), delta_speed_mps=-3.0,
                                 extra={"commitment": "unending"})
    assert texts(h.decide(slower)) == [("COLAV: plan changed, speed 2.0 m/s", 4)]
    worse = dataclasses.replace(dec(Action.EMERGENCY, course_deg=120.0, dcourse_deg=120.0),
                                extra={"commitment": "changed"})
    assert texts(h.decide(worse)) == [("COLAV: plan changed, alter 120", 2)]
    held = dataclasses.replace(dec(course_deg=120.0, dcourse_deg=120.0), extra={"commitment": "held"})
    # the plan held again, out of the emergency: said once (a new primary), then nothing new to say
    assert texts(h.decide(held)) == [("COLAV: give-way head-on MMSI 123, alter 120", 4)]
    assert texts(h.decide(held)) == []


def test_the_emergency_text_names_no_role_and_an_unknown_role_leaves_no_gap():
    """'COLAV: EMERGENCY head-on MMSI 123, alter 120' - in an emergency the rules' roles are off;
    a threat with no role (Role.NONE) is named without an empty word."""
    from service.decision.types import Encounter, Role
    from service.guidance_text import describe
    sys.path.insert(0, os.path.dirname(__file__))
    from test_guidance import assess
    em = dec(Action.EMERGENCY, course_deg=120.0, dcourse_deg=120.0)
    assert describe(em) == "COLAV: EMERGENCY head-on MMSI 123, alter 120"
    none = dec(assessments=(assess(role=Role.NONE, enc=Encounter.CROSSING_GIVE_WAY),))
    assert describe(none) == "COLAV: crossing MMSI 123, alter 035"


def test_a_long_track_id_is_named_by_its_first_14_characters():
    """A non-AIS id (a radar or camera track) is cut to 14 characters so the text keeps the order."""
    from service.guidance_text import describe
    from test_guidance import assess
    d = dec(assessments=(assess("ext:radar-track-000017"),))
    assert describe(d) == "COLAV: give-way head-on ext:radar-trac, alter 035"


def test_the_status_says_since_when_the_service_is_in_its_state():
    """``state_since_s`` (autopilot time of the last state change; the Zenoh status carries it):
    unchanged while the state is, moved on at the next change."""
    h = transit()
    t_transit = h.g.status()["state_since_s"]
    assert t_transit is not None
    h.tick(5.0)
    h.hb(AUTO)
    assert h.g.status()["state_since_s"] == t_transit            # still watching in AUTO
    h.engage()
    t_avoid = h.t
    assert t_avoid > t_transit and h.g.status()["state_since_s"] == t_avoid
    for _ in range(3):
        h.decide(dec(), dt=1.0)                                    # re-planned, still avoiding
    assert h.g.state is State.AVOID and h.g.status()["state_since_s"] == t_avoid


# -- issue 12, session 9: survivors of the seed-24 sample -----------------------------------------

def test_the_status_says_since_when_after_a_resume():
    """The hand-back confirmed by the heartbeat in the prior mode: TRANSIT since that heartbeat."""
    h = resuming()
    t_resuming = h.g.status()["state_since_s"]
    h.tick(0.2)
    h.ack()
    h.tick(0.2)
    h.hb(AUTO)
    assert h.g.state is State.TRANSIT and h.g.status()["state_since_s"] == h.t > t_resuming


def test_an_autopilot_reboot_is_told_and_stands_the_service_down_only_when_it_steers():
    """README's texts: watching in AUTO, a reboot is told (WARNING) and nothing is commanded;
    avoiding, the service stands down and says why."""
    from service.guidance import AutopilotReboot
    h = transit()
    out = h.ev(AutopilotReboot(h.t, h.wall))
    assert texts(out) == [("COLAV: autopilot rebooted", 4)] and commands(out) == []
    assert h.g.state is State.TRANSIT
    h = avoiding()
    out = h.ev(AutopilotReboot(h.t, h.wall))
    assert ("COLAV: autopilot rebooted, standing down", 4) in texts(out) and h.g.state is State.OVERRIDE


def test_a_disagreeing_sources_view_of_an_ais_vessel_is_still_named_by_its_mmsi():
    """The track table's view id of a source that disagrees is ``<id>:<source>``
    (``mmsi:244660000:zenoh``): the operator still reads the MMSI."""
    from service.guidance_text import describe
    from test_guidance import assess
    text = describe(dec(assessments=(assess("mmsi:244660000:zenoh"),)))
    assert text.startswith("COLAV: give-way") and "MMSI 244660000" in text and text.endswith(", alter 035")


# -- issue 12, session 9: survivors of the (fresh) seed-25 sample ---------------------------------

def test_taking_the_helm_is_a_warning_and_critical_only_in_an_emergency():
    """README: the engagement text is WARNING for an avoidance, CRITICAL for an EMERGENCY."""
    h = transit()
    out = h.decide(dec())
    assert texts(out) == [("COLAV: give-way head-on MMSI 123, alter 035", 4)]
    h = transit()
    out = h.decide(dec(Action.EMERGENCY, course_deg=120.0, dcourse_deg=120.0))
    assert texts(out) == [("COLAV: EMERGENCY head-on MMSI 123, alter 120", 2)]


def test_every_decision_is_counted():
    h = transit()
    for _ in range(3):
        h.decide(keep_past())
    assert h.g.stats.decisions == 3


# -- issue 12, session 9: survivors of the (fresh, untriaged) seed-26 sample -----------------------

def test_a_replanned_setpoint_starts_the_setpoint_period_again():
    """Each decision in AVOID sends its setpoint at once; the next tick within setpoint_period_s of
    it sends none (the autopilot gets one setpoint per period, not two)."""
    h = avoiding()
    out = h.decide(dec(course_deg=40.0, dcourse_deg=40.0))
    assert len(of(out, VelocitySetpoint)) == 1
    assert of(h.tick(0.1), VelocitySetpoint) == []                      # 0.1 s < 0.25 s
    assert len(of(h.tick(0.2), VelocitySetpoint)) == 1                  # 0.3 s after the decision


def test_disarmed_while_avoiding_is_told_as_disarmed():
    """README: 'COLAV: disarmed, standing down' (WARNING)."""
    h = avoiding()
    out = h.hb(GUIDED, False)
    for _ in range(OPERATOR_HEARTBEATS):
        h.tick(0.05)
        out += h.hb(GUIDED, False)
    assert ("COLAV: disarmed, standing down", 4) in texts(out) and h.g.state is State.OVERRIDE


def test_the_threat_named_is_the_next_cpa_not_one_already_past():
    """Two threats: one past its CPA (TCPA -5 s, still a risk), one 30 s ahead - the text names the one
    ahead (the most urgent); a past CPA counts as the least urgent, whatever its range."""
    from service.guidance_text import describe
    from test_guidance import assess
    past = assess("mmsi:111", tcpa=-5.0)
    ahead = assess("mmsi:222", tcpa=30.0)
    assert "MMSI 222" in describe(dec(assessments=(past, ahead)))


# -- issue 12, session 10: survivors of the whole-scope mutation run (guidance_text.py) ------------

def test_a_binding_target_that_is_no_threat_is_never_named():
    """README "STATUSTEXT": the text names only a target that is a threat in that cycle.  A vessel that
    binds the manoeuvre (its edge is what the alteration clears) but is no risk, nearer in time than
    the threat, is not the one named."""
    from service.guidance_text import describe
    from test_guidance import assess
    threat = assess("mmsi:111", tcpa=30.0, binding=False)
    edge = assess("mmsi:222", risk=False, tcpa=5.0, binding=True, rng=200.0)
    text = describe(dec(assessments=(edge, threat)))
    assert "MMSI 111" in text and "222" not in text


@pytest.mark.parametrize("course_deg, want", [(359.7, "alter 000"), (0.2, "alter 000"), (359.4, "alter 359")])
def test_a_course_of_north_is_told_as_000_never_360(course_deg, want):
    """Compass courses are 000 to 359: a new course that rounds to 360 is told as 000."""
    from service.guidance_text import describe
    assert describe(dec(course_deg=course_deg, dcourse_deg=-20.0)).endswith(want)


def test_a_course_change_of_exactly_half_a_degree_is_told_as_a_course():
    """The threshold is inclusive (``_action_words``: >= 0.5 deg): a 0.5 deg course change made together
    with a speed change is told as the new course, not as the speed."""
    from service.guidance_text import describe
    d = dec(course_deg=35.0, dcourse_deg=0.5)
    d = type(d)(d.action, d.course_rad, 4.0, d.delta_course_rad, -1.0, d.cost, d.feasible, d.assessments)
    assert describe(d).endswith("alter 035")
