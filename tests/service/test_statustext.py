"""STATUSTEXT: the README's table is exactly what the service sends, and a text names only targets
that are threats in that cycle."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import pytest

from service.decision.types import Action, Decision, Encounter, Role, Side, TargetAssessment
from service.guidance import (
    MAV_RESULT_ACCEPTED, CommandAck, DecisionMade, Guidance, GuidanceSettings, Heartbeat, ShutdownRequested,
    SEVERITY_INFO, SEVERITY_WARNING, StatusText, Tick, describe,
)
from service.link import ascii_text

ROOT = Path(__file__).resolve().parents[2]
AUTO, GUIDED, HOLD = 10, 15, 4


def readme_texts() -> list[str]:
    block = ROOT.joinpath("README.md").read_text().split("<!-- statustext:begin -->")[1]
    block = block.split("<!-- statustext:end -->")[0]
    return [t for row in block.splitlines()[2:] for t in re.findall(r"`([^`]*)`", row)]


def assess(tid, *, risk=True, binding=True, enc=Encounter.HEAD_ON, role=Role.GIVE_WAY, tcpa=60.0, rng=500.0):
    return TargetAssessment(tid, enc, role, Side.PORT, rng, 0.0, 0.0, 20.0, tcpa, risk, risk, binding)


def dec(action=Action.AVOID, course_deg=35.0, speed=5.0, assessments=(), dcourse_deg=35.0, dspeed=0.0):
    return Decision(action, math.radians(course_deg), speed, math.radians(dcourse_deg), dspeed, 1.0,
                    action is not Action.EMERGENCY, tuple(assessments))


def _run_guidance() -> list[str]:
    """Drive the state machine through watch, stand-on, engage, a new threat, clear, resume, standby,
    override and shutdown; return every STATUSTEXT it emitted (as the link puts it on the wire)."""
    g = Guidance(GuidanceSettings(clear_cycles=2, clear_time_s=0.5, mode_timeout_s=1.0, mode_retries=1))
    texts: list[str] = []
    t = [0.0]

    def ev(e_fn):
        t[0] += 0.2
        texts.extend(ascii_text(c.text) for c in g.handle(e_fn(t[0], 100.0 + t[0])) if isinstance(c, StatusText))

    ev(lambda t, w: Heartbeat(t, w, AUTO, True))
    ev(lambda t, w: DecisionMade(t, w, dec(Action.STAND_ON, 0.0, 5.0, (assess(
        "mmsi:257100002", role=Role.STAND_ON, enc=Encounter.CROSSING_STAND_ON),), 0.0)))
    for _ in range(3):
        ev(lambda t, w: DecisionMade(t, w, dec(assessments=(assess("mmsi:257100001"),))))
    ev(lambda t, w: CommandAck(t, w, 176, MAV_RESULT_ACCEPTED))
    ev(lambda t, w: Heartbeat(t, w, GUIDED, True))
    ev(lambda t, w: DecisionMade(t, w, dec(course_deg=60.0, dcourse_deg=60.0, assessments=(
        assess("mmsi:257100003", enc=Encounter.CROSSING_GIVE_WAY, tcpa=20.0),
        assess("mmsi:257100001", risk=False, binding=False)))))
    parallel = dataclasses.replace(dec(course_deg=0.0, dcourse_deg=0.0, assessments=(
        assess("mmsi:257100003", enc=Encounter.CROSSING_GIVE_WAY, tcpa=20.0),)), extra={"commitment": "parallel"})
    ev(lambda t, w: DecisionMade(t, w, parallel))
    changed = dataclasses.replace(dec(course_deg=120.0, dcourse_deg=120.0, assessments=(
        assess("mmsi:257100003", enc=Encounter.CROSSING_GIVE_WAY, tcpa=20.0),)), extra={"commitment": "changed"})
    ev(lambda t, w: DecisionMade(t, w, changed))
    for hold, course in (("rule15", 87.0), ("rule17c", 0.0)):      # the way back held off, said as such
        ev(lambda t, w: DecisionMade(t, w, dataclasses.replace(dec(Action.KEEP, course, 5.0, (
            assess("mmsi:257100003", risk=False, binding=False, tcpa=-30.0),), 0.0), extra={"hold": hold}),
            on_track=False))
    for on_track in (False, False, True, True, True, True, True, True):
        ev(lambda t, w: DecisionMade(t, w, dec(Action.KEEP, 0.0, 5.0, (
            assess("mmsi:257100001", risk=False, binding=False, tcpa=-30.0),
            assess("mmsi:257100003", risk=False, binding=False, tcpa=-30.0)), 0.0), on_track=on_track))
        ev(lambda t, w: Tick(t, w))
    ev(lambda t, w: CommandAck(t, w, 176, MAV_RESULT_ACCEPTED))
    ev(lambda t, w: Heartbeat(t, w, AUTO, True))
    ev(lambda t, w: Heartbeat(t, w, HOLD, True))
    ev(lambda t, w: Heartbeat(t, w, AUTO, True))
    ev(lambda t, w: ShutdownRequested(t, w))
    return texts


def test_every_text_sent_is_in_the_readme_table():
    table = set(readme_texts())
    sent = _run_guidance()
    assert len(sent) >= 8, sent
    assert "COLAV: plan changed, alter 120" in sent and "COLAV: clear, returning to track" in sent
    assert "COLAV: clear, holding 087: way back crosses a bow" in sent
    assert "COLAV: passing clear, parallel 000" in sent
    assert "COLAV: clear, holding 000: port vessel crossing" in sent
    missing = [s for s in sent if s not in table]
    assert not missing, f"texts sent but not in README: {missing}"


def test_readme_examples_are_what_describe_sends():
    table = readme_texts()
    examples = [
        dec(assessments=(assess("mmsi:257100001"),)),
        dec(speed=2.5, dcourse_deg=0.0, dspeed=-2.5, assessments=(assess("mmsi:257100001"),)),
        dec(Action.EMERGENCY, 80.0, assessments=(assess("mmsi:257100001", role=Role.IN_EXTREMIS),)),
        dec(course_deg=60.0, dcourse_deg=60.0,
            assessments=(assess("mmsi:257100003", enc=Encounter.CROSSING_GIVE_WAY),)),
    ]
    for d in examples:
        text = describe(d)
        assert text in table, text
    for text in table:
        assert text == ascii_text(text) and len(text) <= 50 and text.startswith("COLAV: "), text
    # every fixed wording in the code is in the table (a new or changed text must be added there)
    code = "".join(ROOT.joinpath("service", f).read_text()
                   for f in ("guidance.py", "app.py", "trackpolicy.py", "plausibility.py", "operator.py"))
    for lead in set(re.findall(r'"COLAV: ([A-Za-z][A-Za-z -]*)', code)):
        lead = lead.split("{")[0].strip()
        assert any(t.startswith("COLAV: " + lead) for t in table), lead


def test_only_threats_of_the_cycle_are_named():
    # Table 3's first alert: the binding cone was a no-risk vessel's; the threats were two others
    d = dec(assessments=(
        assess("mmsi:412000004", risk=False, binding=True, rng=300.0),
        assess("mmsi:412000002", enc=Encounter.CROSSING_GIVE_WAY, tcpa=90.0, binding=False),
        assess("mmsi:412000003", enc=Encounter.CROSSING_GIVE_WAY, tcpa=70.0, binding=False)))
    text = describe(d)
    assert "412000004" not in text and "MMSI 412000003" in text, text
    # a binding threat comes before a more urgent non-binding one
    d = dec(assessments=(assess("mmsi:1", tcpa=10.0, binding=False), assess("mmsi:2", tcpa=50.0)))
    assert "MMSI 2," in describe(d)
    # nothing at risk: no target named
    d = dec(assessments=(assess("mmsi:412000004", risk=False),))
    assert "MMSI" not in describe(d)


def _avoiding() -> Guidance:
    """A guidance engaged for a head-on threat, in AVOID (GUIDED confirmed) at t = 1.2 s."""
    g = Guidance(GuidanceSettings())
    g.handle(Heartbeat(0.0, 100.0, AUTO, True))
    for k in range(3):
        g.handle(DecisionMade(0.2 * (k + 1), 100.2 + 0.2 * k, dec(assessments=(assess("mmsi:257100001"),))))
    g.handle(CommandAck(1.0, 101.0, 176, MAV_RESULT_ACCEPTED))
    g.handle(Heartbeat(1.2, 101.2, GUIDED, True))
    assert g.state.value == "avoid"
    return g


@pytest.mark.parametrize("commitment, said", [("changed", True), ("unending", True), ("held", False),
                                              ("enlarged", False)])
def test_plan_changed_is_said_when_the_committed_manoeuvre_is_replaced(commitment, said):
    """The GCS hears 'plan changed' when the service replaces its committed manoeuvre - because it no
    longer clears, or because it would never end the encounter - and not when it holds or enlarges it
    on the same side (that is the same plan)."""
    g = _avoiding()
    d = dataclasses.replace(dec(course_deg=120.0, dcourse_deg=120.0, assessments=(assess("mmsi:257100001"),)),
                            extra={"commitment": commitment})
    texts = [c.text for c in g.handle(DecisionMade(1.4, 101.4, d)) if isinstance(c, StatusText)]
    assert any(t.startswith("COLAV: plan changed") for t in texts) is said, texts


def test_the_parallel_leg_is_said_once_and_the_alteration_resumed_is_said_again():
    """decide()'s parallel leg (``commitment == "parallel"``: the mission course, still avoiding) is one
    INFO text when it starts, none while it goes on; the committed alteration resumed (she closed
    again) is said with its course."""
    g = _avoiding()
    par = dataclasses.replace(dec(course_deg=0.0, dcourse_deg=0.0, assessments=(assess("mmsi:257100001"),)),
                              extra={"commitment": "parallel"})
    held = dataclasses.replace(dec(assessments=(assess("mmsi:257100001"),)), extra={"commitment": "held"})

    def said(t, d):
        return [(c.text, c.severity) for c in g.handle(DecisionMade(t, 100.0 + t, d)) if isinstance(c, StatusText)]

    assert said(1.4, held) == []
    assert said(1.6, par) == [("COLAV: passing clear, parallel 000", SEVERITY_INFO)]
    assert said(1.8, par) == [] and said(2.0, par) == []
    assert g.setpoint.course_rad == 0.0 and g.state.value == "avoid"
    assert said(2.2, held) == [("COLAV: give-way head-on MMSI 257100001, alter 035", SEVERITY_WARNING)]
    assert said(2.4, held) == []


def test_the_stop_at_the_last_waypoint_is_said_once():
    """The service's stop at the mission's last waypoint (``extra["hold"] == "waypoint_stop"``: a speed
    reduction held on the leg, service.app_arrival) is one INFO text when it starts, none while it goes
    on."""
    g = _avoiding()
    slow = dataclasses.replace(dec(course_deg=0.0, dcourse_deg=0.0, assessments=(assess("mmsi:257100001"),)),
                               speed_mps=2.0, delta_speed_mps=-3.0, extra={"commitment": "held"})
    stop = dataclasses.replace(slow, speed_mps=0.0, delta_speed_mps=-5.0,
                               extra={"commitment": "held", "hold": "waypoint_stop"})

    def said(t, d):
        return [(c.text, c.severity) for c in g.handle(DecisionMade(t, 100.0 + t, d)) if isinstance(c, StatusText)]

    said(1.4, slow)
    assert said(1.6, stop) == [("COLAV: stopping at the last waypoint", SEVERITY_INFO)]
    assert said(1.8, stop) == [] and said(2.0, stop) == []
    assert g.setpoint.speed_mps == 0.0 and g.state.value == "avoid"
