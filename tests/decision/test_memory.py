"""Encounter memory, commitment and resolution (service.decision.memory / decide / resolve).

Each expectation is written from the rules (COLREGS Rules 8, 13(d), 14-17) and checked on the decision
as a mariner sees it: the class a target keeps, the side and size of the alteration, when the
encounter ends - and, for resolution, by an independent step-by-step simulation of both vessels."""

from __future__ import annotations

from types import SimpleNamespace

import dataclasses
import json
import math

import numpy as np
import pytest

from service.decision import Action, DecisionSettings, Encounter, OwnShip, Role, Side, Target, decide
from service.decision.colregs import NOT_UNDER_WAY_SPEED_MPS
from service.decision.decide import HOLD_TOLERANCE, build_problem
from service.decision.memory import (FORGET_S, LATER_REPORT_S, STOP_CONFIRM_S, EncounterMemory, Manoeuvre,
                                     TargetMemory, past_and_clear)

D = math.radians
S = DecisionSettings(rule8_min_course_change_rad=D(33.0))
OWN = OwnShip(0.0, 0.0, 0.0, 5.0)


def enc(d, tid):
    return next(a for a in d.assessments if a.target_id == tid)


def test_rule13d_overtaking_stays_overtaking_when_the_bearing_changes():
    """Rule 13(d): 'any subsequent alteration of the bearing ... shall not make the overtaking vessel a
    crossing vessel ... until she is finally past and clear'."""
    d1 = decide(OWN, [Target("t", 200.0, 10.0, 0.0, 2.0)], S, memory=EncounterMemory(), now_s=0.0)
    assert enc(d1, "t").encounter is Encounter.OVERTAKING
    later = [Target("t", 20.0, 80.0, 0.0, 2.0)]      # forward of her beam now: geometrically a crossing
    assert enc(decide(OWN, later, S), "t").encounter is Encounter.CROSSING_GIVE_WAY
    d2 = decide(OWN, later, S, memory=d1.memory, now_s=10.0)
    assert enc(d2, "t").encounter is Encounter.OVERTAKING and enc(d2, "t").risk
    # and it stays latched in the memory carried on (and in the log), cycle after cycle
    assert d2.memory.get("t").encounter is Encounter.OVERTAKING and d2.memory.get("t").first_seen_s == 0.0
    m3 = EncounterMemory.from_dict(json.loads(json.dumps(d2.memory.to_dict())))
    d3 = decide(OWN, later, S, memory=m3, now_s=11.0)
    assert enc(d3, "t").encounter is Encounter.OVERTAKING


def test_give_way_crossing_stays_give_way_when_the_target_draws_onto_the_port_bow():
    """Once give-way in a crossing (target on the starboard side), the own ship does not become the
    stand-on vessel because the bearing moved (Rule 8(d), no flip-flop at the sector edge)."""
    d1 = decide(OWN, [Target("x", 400.0, 400.0, D(270), 5.0)], S, memory=EncounterMemory(), now_s=0.0)
    a1 = enc(d1, "x")
    assert a1.encounter is Encounter.CROSSING_GIVE_WAY and d1.action is Action.AVOID
    later = [Target("x", 150.0, -20.0, D(250), 2.0)]  # now fine on the port bow, CPA still ahead
    assert enc(decide(OWN, later, S), "x").encounter is Encounter.CROSSING_STAND_ON
    a2 = enc(decide(OWN, later, S, memory=d1.memory, now_s=20.0), "x")
    assert a2.encounter is Encounter.CROSSING_GIVE_WAY and a2.role is Role.GIVE_WAY


def test_a_remembered_vessel_that_stops_is_released_rule_3i():
    """Rules 13-15 and 17 are rules between vessels under way (Rule 3(i)): once a vessel the own ship
    was giving way to in a crossing has stopped, "pass astern of her" no longer applies - she is an
    obstacle to keep clear of on either side, or no risk at all."""
    d1 = decide(OWN, [Target("x", 400.0, 400.0, D(270), 5.0)], S, memory=EncounterMemory(), now_s=0.0)
    assert enc(d1, "x").encounter is Encounter.CROSSING_GIVE_WAY and d1.memory.get("x").side == -1
    # 30 s later she lies stopped 300 m ahead, 40 m to starboard of the own course: still a risk.  Seen
    # stopped for the first time, she keeps her latched class; reported stopped for longer than
    # STOP_CONFIRM_S, she is released (test_one_stopped_report_is_no_release)
    stopped = [Target("x", 300.0, 40.0, D(270), 0.0)]
    d2a = decide(OWN, stopped, S, memory=d1.memory, now_s=30.0)
    assert enc(d2a, "x").encounter is Encounter.CROSSING_GIVE_WAY and d2a.memory.get("x").stopped_since_s == 30.0
    t2 = 30.0 + STOP_CONFIRM_S + 0.5
    d2 = decide(OWN, stopped, S, memory=d2a.memory, now_s=t2)
    a2 = enc(d2, "x")
    assert a2.encounter is Encounter.NOT_UNDER_WAY and a2.required_side is Side.ANY and a2.risk
    m2 = d2.memory.get("x")
    assert m2.encounter is Encounter.NOT_UNDER_WAY and m2.side == 0 and m2.first_seen_s == t2
    assert m2.stopped_since_s is None
    # making way, however slowly, she keeps the latched class and side (Rule 8(d)); drifting below
    # twice the threshold the count goes on (a report flickering about 0.25 m/s is no restart), making
    # way at that speed restarts it
    slow = [Target("x", 300.0, 40.0, D(270), NOT_UNDER_WAY_SPEED_MPS + 0.01)]
    d3 = decide(OWN, slow, S, memory=d2a.memory, now_s=t2)
    a3 = enc(d3, "x")
    assert a3.encounter is Encounter.CROSSING_GIVE_WAY and a3.required_side is Side.PORT
    assert d3.memory.get("x").stopped_since_s == 30.0
    way = [Target("x", 300.0, 40.0, D(270), 2.0 * NOT_UNDER_WAY_SPEED_MPS)]
    assert decide(OWN, way, S, memory=d2a.memory, now_s=t2).memory.get("x").stopped_since_s is None
    # stopped outside the risk gate: the encounter is over
    d4 = decide(OWN, [Target("x", 300.0, 400.0, D(270), 0.0)], S, memory=d2a.memory, now_s=t2)
    assert d4.memory.get("x") is None and d4.action is Action.KEEP
    # a vessel remembered as not under way stays so while stopped (nothing to release)
    d5 = decide(OWN, stopped, S, memory=d2.memory, now_s=t2 + 1.0)
    assert d5.memory.get("x").first_seen_s == t2


def test_one_stopped_report_is_no_release():
    """A single report of a vessel under way as stopped - forged, garbled, or her AIS's glitch - does not
    release her latched encounter: the latch holds until she has been reported stopped for longer than
    ``STOP_CONFIRM_S`` (more than the 30 s a class B vessel under way reports at: her next genuine
    report comes first), counted from the first cycle that saw her so, restarted whenever she makes way,
    and carried in the memory (the log) so a replayed cycle does the same."""
    d1 = decide(OWN, [Target("x", 400.0, 400.0, D(270), 5.0)], S, memory=EncounterMemory(), now_s=0.0)
    stopped = [Target("x", 300.0, 40.0, D(270), 0.0)]
    going = [Target("x", 300.0, 40.0, D(250), 3.0)]      # under way: crossing from starboard, a risk
    d2 = decide(OWN, stopped, S, memory=d1.memory, now_s=20.0)
    m2 = EncounterMemory.from_dict(json.loads(json.dumps(d2.memory.to_dict())))
    assert m2.get("x").stopped_since_s == 20.0 and m2.get("x").encounter is Encounter.CROSSING_GIVE_WAY
    # still stopped at exactly STOP_CONFIRM_S: held (the edge); a moment later: released
    d3 = decide(OWN, stopped, S, memory=m2, now_s=20.0 + STOP_CONFIRM_S)
    assert d3.memory.get("x").encounter is Encounter.CROSSING_GIVE_WAY and d3.memory.get("x").stopped_since_s == 20.0
    d4 = decide(OWN, stopped, S, memory=d3.memory, now_s=20.0 + STOP_CONFIRM_S + 0.2)
    assert d4.memory.get("x").encounter is Encounter.NOT_UNDER_WAY
    # her next genuine report says under way: the count restarts from the next stopped report
    d5 = decide(OWN, going, S, memory=d3.memory, now_s=25.0 + STOP_CONFIRM_S)
    assert d5.memory.get("x").stopped_since_s is None and d5.memory.get("x").first_seen_s == 0.0
    d6 = decide(OWN, stopped, S, memory=d5.memory, now_s=26.0 + STOP_CONFIRM_S)
    assert d6.memory.get("x").stopped_since_s == 26.0 + STOP_CONFIRM_S
    d7 = decide(OWN, stopped, S, memory=d6.memory, now_s=26.5 + STOP_CONFIRM_S)
    assert d7.memory.get("x").encounter is Encounter.CROSSING_GIVE_WAY
    assert enc(d7, "x").required_side is Side.PORT
    # a memory logged before the field existed loads without it
    old = {k: v for k, v in d1.memory.to_dict()["targets"][0].items() if k != "stopped_since_s"}
    assert TargetMemory.from_dict(old).stopped_since_s is None
    assert "stopped_since_s" not in d1.memory.to_dict()["targets"][0]


def test_a_stop_is_confirmed_by_time_and_a_later_report():
    """With report times (``Target.report_s``, the track table's) a stop is confirmed by more than
    ``STOP_CONFIRM_S`` of being reported stopped *and* a later report than the first that said so: the
    same report seen again cycle after cycle does not do it (a class B vessel's next report can be 3
    min off), nor do two reports sent close together (a spoofer's pair) before the time is up; a report
    in between that says she is making way restarts the count, one that says she drifts below 0.5 m/s
    does not."""
    d1 = decide(OWN, [Target("x", 400.0, 400.0, D(270), 5.0, report_s=0.0)], S, memory=EncounterMemory(), now_s=0.0)
    at = lambda v, rep: [Target("x", 300.0, 40.0, D(250), v, report_s=rep)]          # noqa: E731
    cls = lambda d: d.memory.get("x").encounter                                        # noqa: E731
    late = 20.1 + STOP_CONFIRM_S + 0.5
    d2 = decide(OWN, at(0.0, 20.0), S, memory=d1.memory, now_s=20.1)
    assert cls(d2) is Encounter.CROSSING_GIVE_WAY and d2.memory.get("x").stopped_report_s == 20.0
    m2 = EncounterMemory.from_dict(json.loads(json.dumps(d2.memory.to_dict())))
    assert m2.get("x").stopped_report_s == 20.0
    d3 = decide(OWN, at(0.0, 20.0), S, memory=m2, now_s=late)           # the same report, long after: held
    assert cls(d3) is Encounter.CROSSING_GIVE_WAY and d3.memory.get("x").stopped_since_s == 20.1
    edge = decide(OWN, at(0.0, 20.0 + LATER_REPORT_S), S, memory=m2, now_s=late)   # (a rounded copy of it)
    assert cls(edge) is Encounter.CROSSING_GIVE_WAY
    pair = decide(OWN, at(0.0, 20.6), S, memory=m2, now_s=20.7)       # a second report 0.6 s later: held
    assert cls(pair) is Encounter.CROSSING_GIVE_WAY
    assert cls(decide(OWN, at(0.0, 30.0), S, memory=pair.memory, now_s=late)) is Encounter.NOT_UNDER_WAY
    # one forged "SOG 0" between two genuine reports under way: no release, the count restarts
    d5 = decide(OWN, at(3.0, 30.0), S, memory=m2, now_s=30.1)          # (under way: a risk, crossing)
    assert cls(d5) is Encounter.CROSSING_GIVE_WAY and d5.memory.get("x").stopped_since_s is None
    d6 = decide(OWN, at(0.0, 40.0), S, memory=d5.memory, now_s=late)
    assert cls(d6) is Encounter.CROSSING_GIVE_WAY and d6.memory.get("x").stopped_report_s == 40.0
    # drifting at 0.3 m/s in between: the count goes on, and a later stopped report confirms
    d7 = decide(OWN, at(0.3, 30.0), S, memory=m2, now_s=30.1)
    assert d7.memory.get("x").stopped_report_s == 20.0
    assert cls(decide(OWN, at(0.0, 40.0), S, memory=d7.memory, now_s=late)) is Encounter.NOT_UNDER_WAY
    # a first stopped report without a time: the time alone confirms (nothing to compare)
    d8 = decide(OWN, at(0.0, None), S, memory=d1.memory, now_s=20.1)
    assert cls(decide(OWN, at(0.0, None), S, memory=d8.memory, now_s=late)) is Encounter.NOT_UNDER_WAY
    assert cls(decide(OWN, at(0.0, 30.0), S, memory=d8.memory, now_s=late)) is Encounter.NOT_UNDER_WAY


def test_a_stopped_vessel_keeps_her_latched_class_in_the_paper_profile():
    """The paper's Fig 5 has no "not under way" class: its profile keeps the latch (the release is the
    colregs profile's Rule 3(i))."""
    sp = DecisionSettings(profile="paper", rule8_min_course_change_rad=D(33.0))
    d1 = decide(OWN, [Target("x", 400.0, 400.0, D(270), 5.0)], sp, memory=EncounterMemory(), now_s=0.0)
    latched = d1.memory.get("x")
    assert latched is not None
    d2 = decide(OWN, [Target("x", 300.0, 40.0, D(270), 0.0)], sp, memory=d1.memory, now_s=30.0)
    m2 = d2.memory.get("x")
    assert m2 is not None and (m2.encounter, m2.side, m2.first_seen_s) == (latched.encounter, latched.side, 0.0)


def _recall(memory, ids, now_s, enc, role, side, turn, risk, clear, extremis, colregs=True, speed=None, near=None):
    """``memory.recall`` on plain lists (codes as ``colregs``), ``clear`` the past-and-clear answer."""
    from service.decision.memory import recall

    a = lambda x, t=np.int8: np.array(x, dtype=t)      # noqa: E731
    E, R, Sd, T = a(enc), a(role), a(side), a(turn)
    active, out = recall(memory, ids, now_s, E, R, Sd, T, a(risk, bool), lambda sd, rl: a(clear, bool),
                         a(extremis, bool), colregs, None if speed is None else a(speed, float),
                         near=None if near is None else a(near, bool))
    return active, {m.target_id: m for m in out}, (E, R, Sd, T)


def test_a_vessel_that_stops_and_gets_under_way_again_is_a_new_encounter_with_hysteresis():
    """The release works both ways (review of session 20): once she makes way again a vessel
    remembered as not under way is classified afresh - her Rule 15 side comes back - but only from
    twice the not-under-way speed (0.5 m/s): one drifting between 0.25 and 0.5 m/s keeps whichever
    class she has, stopped or crossing."""
    d1 = decide(OWN, [Target("x", 400.0, 400.0, D(270), 5.0)], S, memory=EncounterMemory(), now_s=0.0)
    d2a = decide(OWN, [Target("x", 300.0, 40.0, D(270), 0.0)], S, memory=d1.memory, now_s=30.0 - STOP_CONFIRM_S - 1)
    d2 = decide(OWN, [Target("x", 300.0, 40.0, D(270), 0.0)], S, memory=d2a.memory, now_s=30.0)
    assert d2.memory.get("x").encounter is Encounter.NOT_UNDER_WAY
    going = [Target("x", 300.0, 40.0, D(250), 3.0)]        # under way again, crossing from starboard
    assert enc(decide(OWN, going, S), "x").encounter is Encounter.CROSSING_GIVE_WAY
    d3 = decide(OWN, going, S, memory=d2.memory, now_s=30.2)   # at once: no confirmation that way
    a3 = enc(d3, "x")
    assert a3.encounter is Encounter.CROSSING_GIVE_WAY and a3.required_side is Side.PORT
    assert d3.memory.get("x").first_seen_s == 30.2
    # drifting between the thresholds: the class she has is kept, either way
    drift = lambda v: [Target("x", 300.0, 40.0, D(250), v)]          # noqa: E731
    assert decide(OWN, drift(0.4), S, memory=d2.memory, now_s=40.0).memory.get("x").encounter is Encounter.NOT_UNDER_WAY
    assert decide(OWN, drift(0.4), S, memory=d1.memory, now_s=40.0).memory.get("x").encounter is Encounter.CROSSING_GIVE_WAY
    assert decide(OWN, drift(0.5), S, memory=d2.memory, now_s=40.0).memory.get("x").first_seen_s == 40.0


def test_recall_releases_on_speed_at_both_thresholds():
    """``recall(speed_mps=...)`` directly: a latched crossing released below 0.25 m/s (not at it), a
    latched not-under-way one at 0.5 m/s (not below), the paper profile never, and a vessel absent
    from the input is not touched."""
    from service.decision import colregs as col

    def after(enc, v, colregs=True):
        mem = EncounterMemory(9.0, (TargetMemory("x", enc, Role.GIVE_WAY, -1 if enc is not Encounter.NOT_UNDER_WAY else 0,
                                                 1 if enc is not Encounter.NOT_UNDER_WAY else 0, 0.0, 9.0,
                                                 9.9 - STOP_CONFIRM_S),), None)   # stopped long enough
        _, out, _ = _recall(mem, ["x"], 10.0, enc=[col.E_NO], role=[0], side=[0], turn=[0], risk=[False],
                            clear=[False], extremis=[False], colregs=colregs, speed=[v])
        return out.get("x")

    assert after(Encounter.CROSSING_GIVE_WAY, 0.2499) is None              # released, no risk now: gone
    assert after(Encounter.CROSSING_GIVE_WAY, 0.25).encounter is Encounter.CROSSING_GIVE_WAY
    assert after(Encounter.CROSSING_GIVE_WAY, 0.0, colregs=False).encounter is Encounter.CROSSING_GIVE_WAY
    assert after(Encounter.NOT_UNDER_WAY, 0.4999).encounter is Encounter.NOT_UNDER_WAY
    assert after(Encounter.NOT_UNDER_WAY, 0.5) is None
    mem = EncounterMemory(9.0, (TargetMemory("gone", Encounter.HEAD_ON, Role.GIVE_WAY, -1, 1, 0.0, 9.0),), None)
    _, out, _ = _recall(mem, ["y"], 10.0, enc=[col.E_NO], role=[0], side=[0], turn=[0], risk=[False],
                        clear=[False], extremis=[False], speed=[0.0])
    assert out["gone"].encounter is Encounter.HEAD_ON


def test_recall_releases_each_clear_target_and_keeps_the_others_in_order():
    """One remembered target past and clear is forgotten; the next, not clear, stays remembered, and a
    new risk target beside them is remembered as classified (mutants: a ``break`` for the ``continue``,
    the candidates' union made an intersection)."""
    from service.decision import colregs as col

    tm = lambda tid, enc, role, side, turn: TargetMemory(tid, enc, role, side, turn, 0.0, 9.0)   # noqa: E731
    mem = EncounterMemory(9.0, (tm("a", Encounter.CROSSING_GIVE_WAY, Role.GIVE_WAY, -1, 1),
                                tm("b", Encounter.HEAD_ON, Role.GIVE_WAY, -1, 1)), None)
    active, out, (E, R, Sd, T) = _recall(
        mem, ["a", "b", "c"], 10.0, enc=[col.E_NO, col.E_NO, col.E_OVT], role=[0, 0, col.R_GIVE],
        side=[0, 0, 0], turn=[0, 0, 0], risk=[False, False, True], clear=[True, False, False],
        extremis=[False, False, False])
    assert active.tolist() == [False, True, True]
    assert set(out) == {"b", "c"}
    assert out["b"].encounter is Encounter.HEAD_ON and out["b"].first_seen_s == 0.0 and out["b"].last_seen_s == 10.0
    assert out["c"].encounter is Encounter.OVERTAKING and out["c"].first_seen_s == 10.0
    assert (E[1], Sd[1], T[1]) == (col.E_HEAD, -1, 1)          # the latched class applied to this cycle


def test_recall_keeps_a_remembered_target_listed_after_a_new_one_and_a_released_one():
    """The memory is applied to every remembered target wherever it stands in the input: after one it
    does not remember, after one released because she stopped and after one released because she is
    under way again (mutants: a ``break`` for any of the ``continue``)."""
    from service.decision import colregs as col

    mem = EncounterMemory(9.0, (TargetMemory("x", Encounter.CROSSING_GIVE_WAY, Role.GIVE_WAY, -1, 1, 0.0, 9.0,
                                             9.9 - STOP_CONFIRM_S),         # reported stopped long enough
                                TargetMemory("b", Encounter.HEAD_ON, Role.GIVE_WAY, -1, 1, 0.0, 9.0),
                                TargetMemory("x2", Encounter.NOT_UNDER_WAY, Role.GIVE_WAY, 0, 0, 0.0, 9.0)), None)
    for ids, speed in ((["new", "b"], [5.0, 5.0]), (["x", "b"], [0.0, 5.0]), (["new", "x", "b"], [5.0, 0.0, 5.0]),
                       (["x2", "b"], [5.0, 5.0])):     # x2: not under way, making way again: released
        k = len(ids)
        active, out, (E, _, Sd, _) = _recall(mem, ids, 10.0, enc=[col.E_NO] * k, role=[0] * k, side=[0] * k,
                                             turn=[0] * k, risk=[False] * k, clear=[False] * k,
                                             extremis=[False] * k, speed=speed)
        j = ids.index("b")
        assert "b" in out and out["b"].first_seen_s == 0.0 and active[j] and E[j] == col.E_HEAD and Sd[j] == -1, ids
        assert "new" not in out and (("x" in out) is ("x" not in ids)), ids    # released; absent: kept (FORGET_S)
        assert ("x2" in out) is ("x2" not in ids), ids


def test_recall_restricts_port_turns_in_extremis_only_for_a_crossing_stand_on_vessel():
    """Rule 17(c) is for a vessel crossing from port: a stand-on vessel being overtaken that comes into
    extremis gets no turn restriction from the latch (Rule 17(a)(ii)/(b) then turns away from her
    passing side: ``Problem._finish``)."""
    from service.decision import colregs as col

    for enc, want in ((Encounter.CROSSING_STAND_ON, 1), (Encounter.BEING_OVERTAKEN, 0)):
        mem = EncounterMemory(9.0, (TargetMemory("s", enc, Role.STAND_ON, 0, 0, 0.0, 9.0),), None)
        _, out, (_, R, _, T) = _recall(mem, ["s"], 10.0, enc=[col.E_NO], role=[0], side=[0], turn=[0],
                                       risk=[False], clear=[False], extremis=[True])
        assert out["s"].role is Role.IN_EXTREMIS and R[0] == col.R_EXT
        assert out["s"].turn == want and T[0] == want, enc


def test_recall_applies_the_in_extremis_range_gate_to_a_latched_crossing_from_port_only():
    """The range gate (``near``: Rule 17(b) "so close" in space) makes a remembered stand-on vessel in
    extremis only if her encounter was latched as a crossing from port - not one latched as overtaking
    us, whatever this cycle's geometry says (review of session 23: a latched overtaking vessel that had
    drawn forward of 22.5 deg abaft the beam was put in extremis 45 m off at TCPA 82 s, and a latched
    crossing vessel that had drawn abaft it was not, 120 m off).  The TCPA window counts for both."""
    from service.decision import colregs as col

    for enc_, ext, near, want in ((Encounter.CROSSING_STAND_ON, False, True, Role.IN_EXTREMIS),
                                  (Encounter.BEING_OVERTAKEN, False, True, Role.STAND_ON),
                                  (Encounter.CROSSING_STAND_ON, False, False, Role.STAND_ON),
                                  (Encounter.BEING_OVERTAKEN, True, False, Role.IN_EXTREMIS),
                                  (Encounter.CROSSING_STAND_ON, False, None, Role.STAND_ON)):
        for geo in (col.E_NO, col.E_STAND, col.E_OVTN):        # this cycle's class does not matter
            mem = EncounterMemory(9.0, (TargetMemory("s", enc_, Role.STAND_ON, 0, 0, 0.0, 9.0),), None)
            _, out, (_, R, _, _) = _recall(mem, ["s"], 10.0, enc=[geo], role=[0], side=[0], turn=[0], risk=[True],
                                           clear=[False], extremis=[ext], near=None if near is None else [near])
            assert out["s"].role is want and R[0] == col.ROLES.index(want), (enc_, ext, near, geo)


@pytest.mark.parametrize("path", ["compiled", "numpy"])
def test_a_latched_class_decides_the_range_gate_not_the_bearing_it_has_drawn_to(monkeypatch, path):
    """End to end through ``build_problem`` on both set-up paths: a vessel latched as overtaking us
    that has drawn forward of 22.5 deg abaft the beam (252 deg) stays stand-on 45 m off at TCPA 82 s;
    one latched as crossing from port that has drawn abaft it (240 deg) is in extremis 120 m off at
    TCPA 116 s; a new one crossing from port 120 m off is in extremis at once."""
    from service.decision import _setup_kernel as sk

    if path == "numpy":
        monkeypatch.setattr(sk, "setup", None)
    elif sk.setup is None:
        pytest.skip("numba not available")
    own = OwnShip(0.0, 0.0, 0.0, 4.0)

    def closing(rb_deg, r, d, w):       # at ``rb_deg``, ``r`` off, closing at ``w`` m/s to pass ``d`` off
        b = math.radians(rb_deg)
        pn, pe = r * math.cos(b), r * math.sin(b)
        a_ = math.atan2(-pe, -pn) + math.asin(d / r)
        vn, ve = 4.0 + w * math.cos(a_), w * math.sin(a_)
        return Target("t", pn, pe, math.atan2(ve, vn) % (2 * math.pi), math.hypot(vn, ve), 20.0, 5.0)

    for latched, tgt, want in ((Encounter.BEING_OVERTAKEN, closing(252.0, 45.0, 40.0, 0.25), Role.STAND_ON),
                               (Encounter.CROSSING_STAND_ON, closing(240.0, 120.0, 30.0, 1.0), Role.IN_EXTREMIS),
                               (None, closing(252.0, 120.0, 30.0, 1.0), Role.IN_EXTREMIS)):
        mem = None if latched is None else EncounterMemory(
            0.0, (TargetMemory("t", latched, Role.STAND_ON, 0, 0, 0.0, 0.0),))
        p = build_problem(own, [tgt], S, mem, 1.0)
        assert p.tcpa[0] > S.in_extremis_tcpa_s and p.dcpa[0] < S.in_extremis_dcpa_m       # the range gate's case
        assert p.memory_targets[0].role is want, (latched, want)


def test_recall_keeps_an_absent_target_for_exactly_forget_s():
    """Missing from the input, a remembered target is kept while ``now - last_seen <= FORGET_S``."""
    mem = EncounterMemory(100.0, (TargetMemory("gone", Encounter.HEAD_ON, Role.GIVE_WAY, -1, 1, 50.0, 100.0),), None)
    for dt, kept in ((0.0, True), (FORGET_S, True), (FORGET_S + 1e-6, False)):
        _, out, _ = _recall(mem, [], 100.0 + dt, enc=[], role=[], side=[], turn=[], risk=[], clear=[], extremis=[])
        assert ("gone" in out) is kept, dt


def test_stand_on_vessel_that_acted_keeps_acting_until_past_and_clear():
    """Rule 17(a)(ii)/(b): in extremis the stand-on vessel acts - and does not return to standing on
    because her own action opened the TCPA again; Rule 17(c): never to port for a vessel on her port side."""
    d1 = decide(OWN, [Target("p", 300.0, -300.0, D(90), 5.0)], S, memory=EncounterMemory(), now_s=0.0)
    a1 = enc(d1, "p")
    assert a1.encounter is Encounter.CROSSING_STAND_ON and a1.role is Role.IN_EXTREMIS
    assert d1.action is Action.AVOID and d1.delta_course_rad >= 0.0
    later = [Target("p", 400.0, -400.0, D(90), 5.0)]      # TCPA 80 s: outside the in-extremis gate
    assert enc(decide(OWN, later, S), "p").role is Role.STAND_ON
    d2 = decide(OWN, later, S, memory=d1.memory, now_s=5.0)
    assert enc(d2, "p").role is Role.IN_EXTREMIS and d2.action is Action.AVOID
    assert d2.delta_course_rad >= 0.0


def test_a_stand_on_vessel_becomes_in_extremis_when_the_gate_closes_and_a_give_way_one_does_not():
    """Rule 17(a)(ii)/(b): remembered as stand-on while far; once the in-extremis gate closes she acts
    (and never to port for a vessel on her port side, Rule 17(c)).  A give-way vessel that close stays
    give-way: Rule 17 is the stand-on vessel's rule."""
    far = [Target("p", 600.0, -600.0, D(90), 5.0)]
    d1 = decide(OWN, far, S, memory=EncounterMemory(), now_s=0.0)
    assert enc(d1, "p").encounter is Encounter.CROSSING_STAND_ON and enc(d1, "p").role is Role.STAND_ON
    assert d1.action is Action.STAND_ON and d1.memory.get("p").role is Role.STAND_ON
    near = [Target("p", 300.0, -300.0, D(90), 5.0)]
    d2 = decide(OWN, near, S, memory=d1.memory, now_s=60.0)
    assert enc(d2, "p").role is Role.IN_EXTREMIS and d2.memory.get("p").role is Role.IN_EXTREMIS
    assert d2.action is Action.AVOID and d2.delta_course_rad >= 0.0 and d2.memory.get("p").turn == 1
    g1 = decide(OWN, HEAD_ON_FAR, S, memory=EncounterMemory(), now_s=0.0)
    assert enc(g1, "h").role is Role.GIVE_WAY
    g2 = decide(OWN, [Target("h", 300.0, 0.0, D(180), 5.0)], S, memory=g1.memory, now_s=70.0)
    assert enc(g2, "h").role is Role.GIVE_WAY and g2.memory.get("h").role is Role.GIVE_WAY


HEAD_ON_FAR = [Target("h", 1000.0, 0.0, D(180), 5.0)]


@pytest.mark.parametrize("case, expect", [
    # (dcpa, tcpa, range, rel_speed, starboard offset at CPA, required side) -> past and clear?
    ((30.0, -5.0, 90.0, 6.0, -30.0, -1), False),      # just passed, still close
    ((30.0, -20.0, 150.0, 6.0, -30.0, -1), True),     # passed and 150 m off
    ((150.0, 40.0, 400.0, 6.0, 150.0, -1), False),    # CPA ahead, 150 m - but on the wrong side
    ((150.0, 40.0, 400.0, 6.0, -150.0, -1), True),    # ... on the agreed (port) side
    ((150.0, 40.0, 400.0, 6.0, 150.0, 0), True),      # overtaking: either side
    ((105.0, 40.0, 400.0, 6.0, -105.0, -1), False),   # inside the gate widened by 10 %
    ((60.0, 0.0, 60.0, 0.0, -60.0, 0), False),        # keeping station 60 m off
    ((120.0, 0.0, 120.0, 0.0, -120.0, 0), True),      # ... 120 m off
    ((20.0, 400.0, 2000.0, 5.0, 0.0, 0), True),       # CPA beyond the 300 s gate (postponed)
    ((150.0, 0.5, 150.0, 6.0, 150.0, -1), False),     # CPA half a second ahead, on the wrong side: not clear
    ((150.0, 0.5, 150.0, 6.0, -150.0, -1), True),     # ... on the agreed side: passing clear
])
def test_past_and_clear_rules(case, expect):
    dcpa, tcpa, rng, w, stb, side = case
    got = past_and_clear(np.array([False]), [dcpa], [tcpa], [rng], [w], [stb], [side], DecisionSettings())
    assert bool(got[0]) is expect


def test_passing_counts_as_clear_only_for_a_give_way_encounter():
    """A vessel the own ship stands on for must have passed: turning back to the track while she is
    still ahead on the port side would be an alteration towards her (Rule 17(c))."""
    args = (np.array([False]), [150.0], [40.0], [400.0], [6.0], [-150.0], [0], DecisionSettings())
    assert past_and_clear(*args, passing=[True])[0]
    assert not past_and_clear(*args, passing=[False])[0]


def test_a_stand_on_vessel_whose_cpa_is_far_off_is_past_and_clear():
    """Session 14, from the rule: a vessel the own ship stands on for (or acted for in extremis) whose
    CPA at the assessed velocity is still ahead but two widened gates off (220 m at the defaults; three
    before session 20) leaves no close-quarters situation, so she no longer holds the helm (random-0-0654: a port-side
    vessel 1 km off with her CPA 1 km off held it 340 s), on either side.  Not one that has stopped
    (the return's leg passed two 170-190 m off before passing them: random-0-0457, 0505), not a
    give-way encounter on the wrong side (passing ahead stays unclear), not one metre inside the
    far gate, not for ``resolve`` (``postponed=False``: an excursion), never inside the cone."""
    s = DecisionSettings()
    far = 2.0 * (s.dcpa_threshold_m * (1.0 + s.clear_margin_frac))
    assert far == pytest.approx(220.0)

    def clear(dcpa, stb, side, give, postponed=True, under_way=True, cone=False):
        return bool(past_and_clear([cone], [dcpa], [40.0], [max(dcpa, 400.0)], [6.0], [stb], [side], s,
                                   postponed=postponed, passing=[give], under_way=[under_way])[0])

    assert clear(far, -far, 0, give=False)                       # stand-on vessel on the port side
    assert clear(far, far, 0, give=False)                        # ... or on the starboard side
    assert not clear(far - 1.0, -far, 0, give=False)             # inside the far gate: she must pass
    assert not clear(10 * far, -far, 0, give=False, under_way=False)   # stopped: she must be passed
    assert not clear(far, far, -1, give=True)                    # give-way, wrong side: not clear
    assert clear(far, -far, -1, give=True)                       # ... agreed side: clear as before
    assert not clear(10 * far, -far, 0, give=False, postponed=False)   # not an end for resolve
    assert not clear(10 * far, -far, 0, give=False, cone=True)


def test_past_and_clear_far_off_at_its_edges():
    """Session 14's mutation round, from the docstring: "passing far off" counts from the CPA now
    (TCPA 0: still not passed, and the range is then the DCPA), a caller that does not say whether the
    vessel is under way gets her counted as under way (the default), and "keeps station" means a
    relative speed *below* 0.05 m/s (exactly 0.05 m/s is motion: the CPA rules apply)."""
    s = DecisionSettings()
    wide = s.dcpa_threshold_m * (1.0 + s.clear_margin_frac)
    far = 2.0 * wide
    stand_on = dict(passing=[False])
    assert past_and_clear([False], [far], [0.0], [far], [6.0], [-far], [0], s, **stand_on)[0]
    assert past_and_clear([False], [far], [40.0], [500.0], [6.0], [-far], [0], s, **stand_on)[0]   # default
    assert not past_and_clear([False], [far], [40.0], [500.0], [6.0], [-far], [0], s, under_way=[False],
                              **stand_on)[0]
    # 60 m off, CPA 100 s ahead: keeping station (clear only that far off) vs moving (not clear)
    assert not past_and_clear([False], [60.0], [100.0], [wide], [0.05], [60.0], [0], s)[0]
    assert past_and_clear([False], [60.0], [100.0], [wide], [0.0499], [60.0], [0], s)[0]


def test_past_and_clear_without_postponement():
    got = past_and_clear(np.array([False]), [20.0], [400.0], [2000.0], [5.0], [0.0], [0], DecisionSettings(),
                         postponed=False)
    assert not got[0]


def test_memory_releases_a_passed_target_and_forgets_an_absent_one():
    m = EncounterMemory(0.0, (TargetMemory("a", Encounter.HEAD_ON, Role.GIVE_WAY, -1, 1, 0.0, 0.0),
                              TargetMemory("gone", Encounter.HEAD_ON, Role.GIVE_WAY, -1, 1, 0.0, 0.0)), None)
    passed = [Target("a", -200.0, -60.0, D(180), 5.0)]       # astern, opening, 209 m
    d = decide(OWN, passed, S, memory=m, now_s=FORGET_S - 1.0)
    assert d.memory.get("a") is None and d.memory.get("gone") is not None
    assert d.action is Action.KEEP
    assert decide(OWN, passed, S, memory=m, now_s=FORGET_S + 1.0).memory.get("gone") is None


def test_memory_round_trips_through_json():
    m = EncounterMemory(12.5, (TargetMemory("mmsi:1", Encounter.CROSSING_STAND_ON, Role.IN_EXTREMIS, 0, 1, 3.0, 12.5),),
                        Manoeuvre(D(35.0), 4.5, 1, 8.0))
    back = EncounterMemory.from_dict(json.loads(json.dumps(m.to_dict())))
    assert back.to_dict() == m.to_dict()
    assert back.t_s == 12.5 and back.targets[0].first_seen_s == 3.0 and back.manoeuvre.since_s == 8.0
    assert back.manoeuvre.speed_mps == 4.5
    assert back.targets == m.targets and back.manoeuvre.turn == 1
    assert back.manoeuvre.course_rad == pytest.approx(D(35.0), abs=1e-6)
    # the times at the service's 0.2 s cycle are not whole seconds: kept to the millisecond (session 9)
    m = EncounterMemory(12.6, (TargetMemory("mmsi:1", Encounter.CROSSING_STAND_ON, Role.IN_EXTREMIS, 0, 1, 3.4,
                                            12.6),), Manoeuvre(D(35.25), 4.5, 1, 8.2))
    back = EncounterMemory.from_dict(json.loads(json.dumps(m.to_dict())))
    assert back.t_s == 12.6 and back.manoeuvre.since_s == 8.2 and back.targets[0].first_seen_s == 3.4
    assert math.degrees(back.manoeuvre.course_rad) == pytest.approx(35.25, abs=1e-4)   # not whole degrees


HEAD_ON = [Target("h", 1000.0, 0.0, D(180), 5.0)]


def test_commitment_holds_the_chosen_alteration_while_it_clears():
    d1 = decide(OWN, HEAD_ON, S, memory=EncounterMemory(), now_s=0.0)
    assert d1.action is Action.AVOID and d1.delta_course_rad >= D(33.0) - 1e-9 and d1.delta_speed_mps == 0.0
    # 20 s later the own ship (on the mission reference) and the target have closed; the same alteration
    # still clears, so it is held exactly - not re-optimised to another size or side
    later = [Target("h", 800.0, 0.0, D(180), 5.0)]
    d2 = decide(OwnShip(0.0, 0.0, 0.0, 5.0), later, S, memory=d1.memory, now_s=20.0)
    assert d2.extra["commitment"] == "held"
    assert d2.course_rad == pytest.approx(d1.course_rad, abs=1e-12) and d2.speed_mps == d1.speed_mps
    assert d2.memory.manoeuvre.since_s == 0.0


@pytest.mark.parametrize("course_deg", [90.0, 230.0])
def test_commitment_holds_on_any_own_course(course_deg):
    """The same head-on encounter on another own course: the committed alteration (an absolute course)
    is held, re-expressed against the mission course."""
    c = D(course_deg)
    own = OwnShip(0.0, 0.0, c, 5.0)
    tgt = lambda r: [Target("h", r * math.cos(c), r * math.sin(c), (c + math.pi) % (2 * math.pi), 5.0)]  # noqa: E731
    d1 = decide(own, tgt(1000.0), S, memory=EncounterMemory(), now_s=0.0)
    assert d1.action is Action.AVOID and d1.delta_course_rad >= D(33.0) - 1e-9
    d2 = decide(own, tgt(800.0), S, memory=d1.memory, now_s=20.0)
    assert d2.extra["commitment"] == "held"
    assert d2.course_rad == pytest.approx(d1.course_rad, abs=1e-9) and d2.delta_course_rad == pytest.approx(d1.delta_course_rad)


def test_commitment_holds_an_alteration_at_exactly_the_rule8_minimum():
    """The committed 33 deg, re-expressed against the reference (or read back from the log's 4
    decimals), is a hair under the minimum: it is still the same alteration and is held, not enlarged."""
    d1 = decide(OWN, HEAD_ON, S, memory=EncounterMemory(), now_s=0.0)
    assert d1.delta_course_rad == pytest.approx(D(33.0), abs=1e-12)
    logged = EncounterMemory.from_dict(json.loads(json.dumps(d1.memory.to_dict())))
    for m in (d1.memory, logged):
        d2 = decide(OwnShip(0.0, 0.0, D(0.0) + 1e-13, 5.0), [Target("h", 990.0, 0.0, D(180), 5.0)], S,
                    memory=m, now_s=0.2)
        assert d2.extra["commitment"] == "held", d2.extra["commitment"]
        assert d2.course_rad == pytest.approx(d1.course_rad, abs=1e-4)


def test_commitment_enlarges_on_the_same_side_and_changes_side_only_when_it_must():
    too_small = EncounterMemory(0.0, (), Manoeuvre(D(5.0), 5.0, 1, 0.0))
    d = decide(OWN, HEAD_ON, S, memory=too_small, now_s=1.0)
    # Rule 8(b): not a succession of small alterations - the further alteration is itself substantial
    assert d.extra["commitment"] == "enlarged" and d.delta_course_rad >= D(5.0 + 33.0) - 1e-9
    assert d.action is Action.AVOID and d.feasible and d.memory.manoeuvre.since_s == 0.0   # same side since 0
    to_port = EncounterMemory(0.0, (), Manoeuvre(D(-40.0), 5.0, -1, 0.0))   # Rule 14 forbids it
    d = decide(OWN, HEAD_ON, S, memory=to_port, now_s=1.0)
    assert d.extra["commitment"] == "changed" and d.delta_course_rad > 0.0 and "changed" in d.reason
    assert d.memory.manoeuvre.since_s == 1.0


def test_no_takeover_when_doing_nothing_already_clears():
    """A head-on ship that will pass port to port at 80 m (inside the 100 m risk gate, outside the 50 m
    safety radius): nothing to do - KEEP, not an 'avoid' with zero change (issue: empty takeover)."""
    d = decide(OWN, [Target("h", 2000.0, -80.0, D(180), 5.0)], S, memory=EncounterMemory(), now_s=0.0)
    assert enc(d, "h").risk and d.action is Action.KEEP
    assert d.delta_course_rad == 0.0 and d.delta_speed_mps == 0.0 and d.memory.manoeuvre is None
    assert d.extra["commitment"] == "none"           # logged: no manoeuvre was committed
    assert d.feasible                                  # every constraint holds as she goes
    assert d.optimizer is not None and d.optimizer.nfev > 0   # the search that found it is logged
    assert 0.0 < d.compute_time_s < 30.0
    # without memory or a time, this cycle is at t = 0 (the memory it returns is of then)
    assert decide(OWN, [Target("h", 2000.0, -80.0, D(180), 5.0)], S).memory.t_s == 0.0
    assert decide(OWN, [], S).memory.t_s == 0.0 and 0.0 < decide(OWN, [], S).compute_time_s < 30.0


def _ends_within(own: OwnShip, cmd_course: float, cmd_speed: float, t: Target, limit_s: float) -> float | None:
    """Independent oracle: step both vessels at 1 s (own on the commanded velocity) and return the first
    time at which, at the mission velocity (own.course/speed), the target has passed (CPA behind, >= 110 m)
    or passes >= 110 m off; None if not within ``limit_s``."""
    on, oe, tn, te = own.north_m, own.east_m, t.north_m, t.east_m
    mn, me = own.speed_mps * math.cos(own.course_rad), own.speed_mps * math.sin(own.course_rad)
    vn, ve = t.speed_mps * math.cos(t.course_rad), t.speed_mps * math.sin(t.course_rad)
    cn, ce = cmd_speed * math.cos(cmd_course), cmd_speed * math.sin(cmd_course)
    for k in range(int(limit_s) + 1):
        ln, le = tn - on, te - oe
        wn, we = mn - vn, me - ve                      # own minus target, at the mission velocity
        w2 = wn * wn + we * we
        tc = (ln * wn + le * we) / w2 if w2 > 1e-12 else 0.0
        dc = math.hypot(ln - wn * tc, le - we * tc)
        if (tc < 0 and math.hypot(ln, le) >= 110.0) or (tc >= 0 and dc >= 110.0):
            return float(k)
        on, oe, tn, te = on + cn, oe + ce, tn + vn, te + ve
    return None


def test_a_vessel_converging_alongside_is_resolved_not_postponed():
    """A give-way vessel converging from the port side at nearly our speed, in extremis (CPA 55 s, 0 m):
    turning away alone only postpones the encounter (at the mission course she is still converging) -
    the chosen manoeuvre must end it within 240 s (checked by simulation), and never turn to port."""
    T = 55.0
    c, v = D(15.0), 4.86
    tgt = Target("c", 5.0 * T - v * math.cos(c) * T, -v * math.sin(c) * T, c, v)
    d = decide(OWN, [tgt], S, memory=EncounterMemory(), now_s=0.0)
    a = enc(d, "c")
    assert a.encounter is Encounter.CROSSING_STAND_ON and a.role is Role.IN_EXTREMIS
    assert d.action is Action.AVOID and d.delta_course_rad >= 0.0
    t_end = _ends_within(OWN, d.course_rad, d.speed_mps, tgt, 240.0)
    assert t_end is not None, d.reason
    # the stateless call (no memory: the paper's per-cycle optimum) only turns away: it does not end it
    d0 = decide(OWN, [tgt], S)
    assert _ends_within(OWN, d0.course_rad, d0.speed_mps, tgt, 240.0) is None


# -- issue 12: resolve.time_to_clear against an independent propagation ------------------------------

from service.decision.resolve import SPAN_S, STEP_S, time_to_clear  # noqa: E402

_SIGN = {Side.PORT: -1, Side.STARBOARD: 1, Side.ANY: 0}


def _clear_time_oracle(own: OwnShip, tgts, assessments, dv: float, dc: float, s: DecisionSettings) -> float:
    """Both vessels held at constant velocity (own on the candidate), sampled every STEP_S up to
    SPAN_S (north/east, no code of the decision core): the first instant at which every target is
    past and clear *at the mission velocity* - passed (CPA behind, range >= the widened gate), or
    for a give-way encounter passing at least that far off on the side its encounter requires; a
    vessel keeping station must be that far off."""
    wide = s.dcpa_threshold_m * (1.0 + s.clear_margin_frac)
    c0, v0 = own.course_rad, own.speed_mps
    un, ue = (v0 + dv) * math.cos(c0 + dc), (v0 + dv) * math.sin(c0 + dc)     # own, on the candidate
    mn, me = v0 * math.cos(c0), v0 * math.sin(c0)                               # own, on the mission
    k = 0
    while k * STEP_S <= SPAN_S + 1e-9:
        t = k * STEP_S
        ok = True
        for tg, a in zip(tgts, assessments):
            vn, ve = tg.speed_mps * math.cos(tg.course_rad), tg.speed_mps * math.sin(tg.course_rad)
            ln, le = tg.north_m - own.north_m + (vn - un) * t, tg.east_m - own.east_m + (ve - ue) * t
            wn, we = mn - vn, me - ve
            w2 = wn * wn + we * we
            rng = math.hypot(ln, le)
            if math.sqrt(w2) < 0.05:
                ok &= rng >= wide
                continue
            tc = (ln * wn + le * we) / w2
            pn, pe = ln - wn * max(tc, 0.0), le - we * max(tc, 0.0)
            dcpa = math.hypot(ln - wn * tc, le - we * tc)
            stb = -pn * math.sin(c0) + pe * math.cos(c0)          # + = to starboard of the mission course
            side = _SIGN[a.required_side]
            passed = tc < 0.0 and rng >= wide
            passing = (a.role is Role.GIVE_WAY and tc >= 0.0 and dcpa >= wide
                       and (side == 0 or math.copysign(1.0, stb) == side))
            ok &= passed or passing
        if ok:
            return t
        k += 1
    return math.inf


@pytest.mark.parametrize("tgt, encounter", [
    (Target("h", 1000.0, 0.0, D(180), 5.0), Encounter.HEAD_ON),
    (Target("x", 400.0, 400.0, D(270), 5.0), Encounter.CROSSING_GIVE_WAY),
    (Target("p", 300.0, -300.0, D(90), 5.0), Encounter.CROSSING_STAND_ON),     # in extremis: must have passed
    (Target("o", 150.0, 10.0, D(0), 2.0), Encounter.OVERTAKING),
    # converging from starboard at nearly our speed (test_a_vessel_converging_alongside, mirrored)
    (Target("a", 5.0 * 55 - 4.86 * math.cos(D(15.0)) * 55, 4.86 * math.sin(D(15.0)) * 55, D(345), 4.86), None),
    # overtaking a vessel only 0.6 m/s slower: a relative speed below 1 m/s (1/w^2 > 1; session 9)
    (Target("s", 40.0, 3.0, D(0), 4.4), Encounter.OVERTAKING),
])
@pytest.mark.parametrize("own_course_deg", [0.0, 70.0])
def test_time_to_clear_is_when_both_vessels_held_would_be_past_and_clear(tgt, encounter, own_course_deg):
    """The same encounters seen from an own ship on 000 and (rotated) on 070."""
    c = D(own_course_deg)
    own = OwnShip(0.0, 0.0, c, OWN.speed_mps)
    tgt = Target(tgt.target_id, tgt.north_m * math.cos(c) - tgt.east_m * math.sin(c),
                 tgt.north_m * math.sin(c) + tgt.east_m * math.cos(c), (tgt.course_rad + c) % (2 * math.pi),
                 tgt.speed_mps)
    first = decide(own, [tgt], S, memory=EncounterMemory(), now_s=0.0)
    a = enc(first, tgt.target_id)
    if encounter is not None:
        assert a.encounter is encounter
    assert first.memory.get(tgt.target_id) is not None
    p = build_problem(own, [tgt], S, first.memory, 1.0)
    idx = np.flatnonzero(p.active)
    assert idx.tolist() == [0]
    cands = [(dv, D(dc)) for dv in (0.0, -2.0, -4.0, 1.0) for dc in range(-60, 61, 10)]
    got = time_to_clear(p, np.array(cands), idx)
    want = [_clear_time_oracle(own, [tgt], [a], dv, dc, S) for dv, dc in cands]
    assert got.tolist() == want
    assert any(math.isfinite(w) and w > 0.0 for w in want) and len(set(want)) > 2   # not a trivial case
    # nothing remembered: nothing to clear, whatever the candidate
    assert time_to_clear(p, np.array(cands[:3]), np.array([], dtype=int)).tolist() == [0.0, 0.0, 0.0]


def test_time_to_clear_of_a_vessel_keeping_station_at_the_mission_velocity():
    """A vessel on our mission course and speed, 100 m on the beam (inside the widened gate, 110 m):
    at the mission velocity she keeps station, so she is clear once the range held from here has opened
    to that gate - never by a CPA (there is none).  The oracle's station rule, every candidate."""
    own = OwnShip(0.0, 0.0, D(40.0), 5.0)
    tgt = Target("s", 100.0 * math.cos(D(130.0)), 100.0 * math.sin(D(130.0)), D(40.0), 5.0)
    p = build_problem(own, [tgt], S)
    a = SimpleNamespace(role=Role.NONE, required_side=Side.ANY)
    cands = [(dv, D(dc)) for dv in (0.0, -2.0, 1.0) for dc in range(-60, 61, 20)]
    got = time_to_clear(p, np.array(cands), np.array([0]))
    want = [_clear_time_oracle(own, [tgt], [a], dv, dc, S) for dv, dc in cands]
    assert got.tolist() == want
    held = cands.index((0.0, 0.0))
    assert math.isinf(want[held])                            # holding the mission velocity never opens it
    assert all(math.isfinite(w) and w > 0.0 for k, w in enumerate(want) if k != held) and len(set(want)) > 3


# -- issue 12: the commitment box and its enlargements (seamanship), from their docstrings ------------

from service.decision.seamanship import (  # noqa: E402
    ENLARGE_MIN_COURSE_RAD, ENLARGE_MIN_SPEED_MPS, committed_box, enlarge_boxes)

BOX = np.array([[-4.0, 1.0], [-D(90.0), D(90.0)]])      # speed change [m/s], course change [rad]


@pytest.mark.parametrize("xc, want", [
    ((0.0, D(20.0)), [[-4.0, 1.0], [D(20.0), D(90.0)]]),       # starboard stays starboard, >= 20 deg
    ((0.0, -D(20.0)), [[-4.0, 1.0], [-D(90.0), -D(20.0)]]),    # port stays port, >= 20 deg
    ((-1.5, 0.0), [[-4.0, -1.5], [-D(90.0), D(90.0)]]),        # a speed reduction stays >= 1.5 m/s
    ((0.5, 0.0), [[0.5, 1.0], [-D(90.0), D(90.0)]]),           # a speed increase stays one
    ((-1.0, D(30.0)), [[-4.0, -1.0], [D(30.0), D(90.0)]]),     # both
    ((0.0, 0.0), BOX.tolist()),                                # nothing committed: the whole box
])
def test_the_committed_manoeuvre_may_only_grow_on_its_own_side(xc, want):
    B = committed_box(BOX, np.array(xc))
    assert B == pytest.approx(np.array(want), abs=1e-12)
    assert BOX.tolist() == [[-4.0, 1.0], [-D(90.0), D(90.0)]]   # the full box is not modified


def test_a_manoeuvre_committed_at_the_edge_of_the_box_is_a_sliver_not_empty():
    B = committed_box(BOX, np.array([-4.0, D(90.0)]))          # the hardest turn and the largest reduction
    assert D(90.0) - 1e-5 <= B[1, 0] < B[1, 1] == D(90.0)
    assert B[0, 0] == -4.0 and -4.0 < B[0, 1] <= -4.0 + 1e-5
    B = committed_box(BOX, np.array([0.0, -D(90.0)]))
    assert B[1, 0] == -D(90.0) < B[1, 1] <= -D(90.0) + 1e-5


def test_enlargements_are_substantial_on_the_same_side_course_then_speed():
    """Rule 8(b): the course alteration grown by at least the step on its own side, or the speed
    reduction grown by at least the step; then the same with the smaller ENLARGE_MIN_* steps."""
    boxes = enlarge_boxes(BOX, np.array([0.0, D(20.0)]), D(33.0), 1.0)
    assert len(boxes) == 4
    course, speed, course_min, speed_min = boxes
    assert course[1].tolist() == pytest.approx([D(53.0), D(90.0)]) and course[0].tolist() == [-4.0, 1.0]
    assert speed[0].tolist() == [-4.0, -1.0] and speed[1].tolist() == pytest.approx([D(20.0), D(90.0)])
    assert course_min[1, 0] == pytest.approx(D(20.0) + ENLARGE_MIN_COURSE_RAD)
    assert speed_min[0, 1] == pytest.approx(-ENLARGE_MIN_SPEED_MPS)
    port = enlarge_boxes(BOX, np.array([-1.0, -D(20.0)]), D(33.0), 1.0)
    assert port[0][1].tolist() == pytest.approx([-D(90.0), -D(53.0)])
    assert port[1][0].tolist() == [-4.0, -2.0]               # the committed 1 m/s reduction, 1 m/s more


def test_enlargements_beyond_the_box_are_left_out():
    """A 70 deg starboard alteration cannot grow by 33 deg inside +-90 deg: only the speed box, then
    the 10 deg and 0.5 m/s ones; a speed reduction already at the limit cannot grow at all."""
    boxes = enlarge_boxes(BOX, np.array([0.0, D(70.0)]), D(33.0), 1.0)
    assert all(b[1, 0] < b[1, 1] and b[0, 0] < b[0, 1] for b in boxes)
    assert [b[1, 0] for b in boxes] == pytest.approx([D(70.0), D(80.0), D(70.0)])
    assert enlarge_boxes(BOX, np.array([-3.9, D(85.0)]), D(33.0), 1.0) == []
    assert enlarge_boxes(BOX, np.array([0.5, 0.0]), D(33.0), 1.0) == []   # a speed-up: nothing to grow


def test_the_side_altered_to_is_recorded_with_the_manoeuvre():
    """Manoeuvre.turn: +1 starboard, -1 port, 0 course held (a hair of floating point is no turn)."""
    from service.decision.seamanship import turn_of
    assert [turn_of(D(x)) for x in (35.0, -35.0, 0.0, 0.001, -0.001)] == [1, -1, 0, 0, 0]
    d = decide(OWN, [Target("o", 150.0, 10.0, D(0), 2.0)], S, memory=EncounterMemory(), now_s=0.0)
    assert d.action is Action.AVOID
    assert d.memory.manoeuvre.turn == (1 if d.delta_course_rad > 1e-4 else -1 if d.delta_course_rad < -1e-4 else 0)


def test_no_course_alone_preference_below_the_minimum_speed():
    """Below COURSE_ALONE_MIN_SPEED_MPS a course alteration does little: Rule 8(b)'s course alone is not
    preferred (None), at ordinary speed it is found."""
    from service.decision.seamanship import COURSE_ALONE_MIN_SPEED_MPS, course_alone
    tgt = [Target("h", 400.0, 0.0, D(180), 3.0)]
    slow = OwnShip(0.0, 0.0, 0.0, COURSE_ALONE_MIN_SPEED_MPS - 0.2)
    assert course_alone(build_problem(slow, tgt, S)) is None
    x = course_alone(build_problem(OWN, tgt, S))
    assert x is not None and x[0] == 0.0 and x[1] > 0.0


@pytest.mark.parametrize("tgt, resolved", [
    (Target("c", 5.0 * 55 - 4.86 * math.cos(D(15.0)) * 55, -4.86 * math.sin(D(15.0)) * 55, D(15.0), 4.86), True),
    (Target("h", 1000.0, 0.0, D(180), 5.0), False),          # head-on: the Rule 8(b) alteration is kept
])
def test_the_decision_logs_the_time_to_clear_and_the_mission_time_lost_of_its_manoeuvre(tgt, resolved):
    """decisions.jsonl: ``time_to_clear_s`` of the chosen manoeuvre (the independent propagation above)
    and ``time_lost_s`` (along-track distance not made good plus the 30 deg return's extra path,
    tan(15 deg) per metre of cross-track error, over the mission speed), whether the manoeuvre was
    replaced by a resolving one (converging alongside) or kept."""
    d = decide(OWN, [tgt], S, memory=EncounterMemory(), now_s=0.0)
    assert d.action is Action.AVOID and ("resolved_from_x" in d.extra) is resolved
    t_clear = _clear_time_oracle(OWN, [tgt], [enc(d, tgt.target_id)], d.delta_speed_mps, d.delta_course_rad, S)
    vv, v0, dc = d.speed_mps, OWN.speed_mps, d.delta_course_rad
    lost = t_clear * (1.0 - min(vv, v0) * math.cos(dc) / v0) + math.tan(D(15.0)) * abs(vv * math.sin(dc)) * t_clear / v0
    assert math.isfinite(t_clear)
    # the figures of the manoeuvre decided - after the commitment margin, whether resolved or kept
    assert d.extra["time_to_clear_s"] == t_clear
    assert d.extra["time_lost_s"] == pytest.approx(lost, rel=1e-9)


def test_a_resolving_replacement_logs_its_own_time_to_clear_and_time_lost():
    """``_resolving`` replaced the Rule 8(b) alteration (converging alongside: let past with speed):
    the figures it logs are the replacement's (independent propagation, the time-lost formula above),
    not those of the manoeuvre replaced - what decide() logs when the margin leaves it unmoved."""
    from service.decision.seamanship import _resolving
    tgt = Target("c", 5.0 * 55 - 4.86 * math.cos(D(15.0)) * 55, -4.86 * math.sin(D(15.0)) * 55, D(15.0), 4.86)
    d = decide(OWN, [tgt], S, memory=EncounterMemory(), now_s=0.0)
    x = np.array(d.extra["resolved_from_x"])
    info = {}
    y = _resolving(build_problem(OWN, [tgt], S, EncounterMemory(), 0.0), x, info)
    assert not np.array_equal(y, x) and info["resolved_from_x"] == tuple(x)
    t_clear = _clear_time_oracle(OWN, [tgt], [enc(d, "c")], float(y[0]), float(y[1]), S)
    vv, v0, dc = OWN.speed_mps + float(y[0]), OWN.speed_mps, float(y[1])
    lost = t_clear * (1.0 - min(vv, v0) * math.cos(dc) / v0) + math.tan(D(15.0)) * abs(vv * math.sin(dc)) * t_clear / v0
    assert math.isfinite(t_clear) and info["time_to_clear_s"] == t_clear
    assert info["time_lost_s"] == pytest.approx(lost, rel=1e-9)
    assert t_clear != _clear_time_oracle(OWN, [tgt], [enc(d, "c")], float(x[0]), float(x[1]), S)   # not x's


def test_a_committed_stop_in_front_of_a_stopped_vessel_is_replaced_by_an_alteration():
    """A stop is 'feasible' for ever in front of a vessel that has stopped on the track, and ends
    nothing: the own ship would lie there until the scenario ends (campaign random-0-0002).  The
    committed stop is replaced by a manoeuvre that passes her (checked by simulation), and it says so."""
    tgt = Target("s", 600.0, 0.0, D(180), 0.0)
    assert _ends_within(OWN, 0.0, 0.0, tgt, 600.0) is None           # the premise: a stop ends nothing
    stop = EncounterMemory(0.0, (), Manoeuvre(0.0, 0.0, 0, 0.0))
    d = decide(OWN, [tgt], S, memory=stop, now_s=1.0)
    assert d.extra["commitment"] == "unending" and "never end" in d.reason
    assert d.action is Action.AVOID and d.speed_mps > 0.0
    assert _ends_within(OWN, d.course_rad, d.speed_mps, tgt, 600.0) is not None


def test_a_committed_speed_cut_behind_a_slower_vessel_gives_way_to_a_course_alteration():
    """Overtaking (Rule 13) by slowing down behind a slower vessel keeps clear but never ends the
    encounter (campaign trafficgen 44: 400 s astern of her).  A speed change alone that does not end
    it within the resolution time is replaced by a course alteration that does - no side reversal."""
    tgt = Target("o", 300.0, 0.0, 0.0, 2.5)
    follow = EncounterMemory(0.0, (), Manoeuvre(0.0, 2.5, 0, 0.0))
    d = decide(OWN, [tgt], S, memory=follow, now_s=1.0)
    assert d.extra["commitment"] == "unending"
    assert abs(d.delta_course_rad) >= D(30.0)
    assert _ends_within(OWN, d.course_rad, d.speed_mps, tgt, 150.0) is not None
    # a speed cut that does end it soon enough (a crossing vessel let pass ahead) is held
    cross = [Target("x", 500.0, 500.0, D(270), 5.0)]
    d1 = decide(OWN, cross, S, memory=EncounterMemory(0.0, (), Manoeuvre(0.0, 2.0, 0, 0.0)), now_s=1.0)
    assert _ends_within(OWN, 0.0, 2.0, cross[0], 150.0) is not None
    assert d1.extra["commitment"] == "held" and d1.speed_mps == pytest.approx(2.0)


def test_a_committed_speed_cut_that_ends_the_crossing_only_after_minutes_gives_way_to_a_course_alteration():
    """Letting a slow crossing vessel (2 m/s, from 030) pass ahead by slowing to 2 m/s does end the
    encounter, but only after the resolution time; a course alteration (searched over the whole
    manoeuvre box, not the speed-only box of the commitment) ends it within it: it replaces the cut."""
    tgt = Target("x", 500.0 * math.cos(D(30.0)), 500.0 * math.sin(D(30.0)), D(270), 2.0)
    slow = _ends_within(OWN, 0.0, 2.0, tgt, 600.0)
    assert slow is not None and slow > 150.0                        # the premise: it ends, slowly
    d = decide(OWN, [tgt], S, memory=EncounterMemory(0.0, (), Manoeuvre(0.0, 2.0, 0, 0.0)), now_s=1.0)
    assert d.extra["commitment"] == "unending" and d.action is Action.AVOID
    assert abs(d.delta_course_rad) >= D(33.0)
    assert _ends_within(OWN, d.course_rad, d.speed_mps, tgt, 150.0) is not None


def test_a_new_manoeuvre_is_chosen_off_the_edge_so_the_next_cycle_holds_it():
    """The smallest clearing alteration lies on a constraint's edge (the paper's Eq 23 optimum); held
    as it is, it is infeasible by a hair a fifth of a second later and was enlarged by a whole Rule 8
    step (campaign random-0-0064: 38 -> 71 deg in 0.2 s).  Committed with a margin, it is held."""
    tgt = [Target("h", 200.0, 20.0, D(180), 4.0)]
    d0 = decide(OWN, tgt, S)                                       # stateless: on the edge
    d1 = decide(OWN, tgt, S, memory=EncounterMemory(), now_s=0.0)
    assert D(33.0) < d0.delta_course_rad < d1.delta_course_rad <= d0.delta_course_rad + D(3.0) + 1e-9
    edge = dataclasses.replace(d1.memory, manoeuvre=Manoeuvre(d0.course_rad, d0.speed_mps, 1, 0.0))
    later = [Target("h", 199.2, 20.0, D(180), 4.0)]
    own = OwnShip(1.0, 0.0, 0.0, 5.0)                              # both 0.2 s on
    d2 = decide(own, later, S, memory=d1.memory, now_s=0.2)
    assert d2.extra["commitment"] == "held" and d2.course_rad == pytest.approx(d1.course_rad, abs=1e-9)
    assert decide(own, later, S, memory=edge, now_s=0.2).extra["commitment"] == "enlarged"


def test_a_committed_manoeuvre_is_held_within_the_band_and_enlarged_beyond_it():
    """Hysteresis: a held alteration that the next cycle finds a hair short (the boat is still turning)
    is held; one that is clearly short is enlarged on the same side by a substantial step."""
    tgt = [Target("h", 200.0, 20.0, D(180), 4.0)]
    d0 = decide(OWN, tgt, S)
    q = build_problem(OWN, tgt, S, EncounterMemory(), 0.0)
    for dc, expect in ((d0.delta_course_rad - D(0.2), "held"), (d0.delta_course_rad - D(6.0), "enlarged")):
        v = float(q.fitness.violation(np.array([[0.0, dc]]))[0])
        assert (0.0 < v <= HOLD_TOLERANCE) == (expect == "held"), v
        m = EncounterMemory(0.0, (), Manoeuvre(dc, 5.0, 1, 0.0))
        d = decide(OWN, tgt, S, memory=m, now_s=0.0)
        assert d.extra["commitment"] == expect
        if expect == "enlarged":
            assert d.delta_course_rad >= dc + D(10.0) - 1e-9


def test_a_far_head_on_ship_gets_a_course_alteration_not_a_speed_cut():
    """Head-on at 1.6 km (TCPA 184 s) with a crossing stand-on vessel at 335 m on the port bow (campaign
    random-0-0002, t = 0): neither encounter can end much sooner whatever the own ship does, and 'the
    quickest to end them' was an 80 % speed cut.  Rule 8(b) and Rule 14: a course alteration to
    starboard, at (nearly) the present speed."""
    own = OwnShip(0.0, 0.0, D(144.8), 5.0)
    tg = [Target("c", 38.1, 335.4, D(187.48), 4.38, 9.8, 3.3),
          Target("h", -1344.8, 964.2, D(322.52), 3.98, 52.8, 8.8)]
    d = decide(own, tg, S, memory=EncounterMemory(), now_s=0.0)
    assert enc(d, "c").encounter is Encounter.CROSSING_STAND_ON and enc(d, "h").encounter is Encounter.HEAD_ON
    assert d.action is Action.AVOID and d.delta_course_rad >= D(30.0), d.reason
    assert d.speed_mps >= 0.75 * own.speed_mps, d.reason


def test_a_tie_between_port_and_starboard_goes_to_starboard():
    """Being overtaken, in extremis, by a vessel close astern (campaign random-0-0014, t = 140 s): 33 deg
    to port and 33 deg to starboard both clear and cost the same under Eq 23; the solver's search order
    picked port, the port side closed mid-turn and the service changed side - a weave.  The tie goes to
    starboard; a port alteration is kept only when starboard does not clear."""
    own = OwnShip(374.863, 593.829, 1.00775, 5.0022, 8.0, 3.0)
    tg = [Target("o", 345.041, 370.777, 1.16902, 8.6, 20.8, 14.8), Target("c", 567.247, 368.709, 0.70686, 8.24, 12.8, 12.8)]
    q = build_problem(own, tg, S, EncounterMemory(), 140.45)
    both = np.array([[0.0, D(33.0)], [0.0, -D(33.0)]])
    assert float(q.fitness.violation(both[:1])[0]) <= 0.0            # starboard clears
    # (port clears the geometry too, but she passes on the port side: since session 7 a port turn is
    # excluded outright for her - turning across an overtaking vessel's track)
    assert q.turn[0] == 1 and q.turn_min
    d = decide(own, tg, S, memory=EncounterMemory(), now_s=140.45)
    assert enc(d, "o").encounter is Encounter.BEING_OVERTAKEN and enc(d, "o").role is Role.IN_EXTREMIS
    assert d.action is Action.AVOID and d.delta_course_rad >= D(33.0) - 1e-9
    # with a vessel close on the starboard bow as well, 33 deg to starboard no longer clears: a larger
    # starboard alteration, or an EMERGENCY that names the rule it breaks - never a compliant-looking
    # turn to port across the overtaking vessel's track
    tg2 = tg + [Target("s", own.north_m + 60.0 * math.cos(own.course_rad + D(60)),
                       own.east_m + 60.0 * math.sin(own.course_rad + D(60)), own.course_rad, 5.0)]
    q2 = build_problem(own, tg2, S, EncounterMemory(), 140.45)
    assert float(q2.fitness.violation(both[:1])[0]) > 0.0
    d2 = decide(own, tg2, S, memory=EncounterMemory(), now_s=140.45)
    assert (d2.action is Action.AVOID and d2.delta_course_rad > D(33.0)) or d2.action is Action.EMERGENCY


def test_the_seamanship_helpers_leave_what_they_are_not_for_alone():
    """The three rules of this kind each touch one thing: ``_starboard_on_a_tie`` only a port course
    alteration alone (not one with a speed change, not a starboard one); ``_with_margin`` pushes a
    speed reduction alone 0.25 m/s further and a course alteration 3 deg, only inside the box and only
    if it still clears; ``never_clears`` never releases a course alteration that ends the encounter,
    however long it takes."""
    from service.decision.seamanship import (COMMIT_MARGIN_COURSE_RAD, COMMIT_MARGIN_SPEED_MPS,
                                             _starboard_on_a_tie, _with_margin, never_clears)
    tgt = [Target("h", 1000.0, 0.0, D(180), 5.0)]                  # head-on, far: both sides clear
    q = build_problem(OWN, tgt, S, EncounterMemory(), 0.0)
    port = np.array([0.0, -D(40.0)])
    stbd = np.array([0.0, D(40.0)])
    assert np.array_equal(_starboard_on_a_tie(q, stbd), stbd)
    mixed = np.array([-1.0, -D(40.0)])
    assert np.array_equal(_starboard_on_a_tie(q, mixed), mixed)      # speed and course: Eq 23's own pick
    assert float(q.fitness.violation(stbd[None, :])[0]) <= 0.0
    assert np.array_equal(_starboard_on_a_tie(q, port), stbd)
    # margins
    y = _with_margin(q, np.array([0.0, D(40.0)]))
    assert y[1] == pytest.approx(D(40.0) + COMMIT_MARGIN_COURSE_RAD) and y[0] == 0.0
    cross = [Target("x", 500.0, 500.0, D(270), 5.0)]               # let pass ahead with speed
    qc = build_problem(OWN, cross, S, EncounterMemory(), 0.0)
    cut = np.array([-3.0, 0.0])
    assert float(qc.fitness.violation(cut[None, :])[0]) <= 0.0
    y = _with_margin(qc, cut)
    assert y[0] == pytest.approx(-3.0 - COMMIT_MARGIN_SPEED_MPS) and y[1] == 0.0
    short = np.array([-0.25, 0.0])                                  # neither it nor 0.25 m/s more clears
    assert float(qc.fitness.violation(short[None, :])[0]) > 0.0
    assert np.array_equal(_with_margin(qc, short), short)
    edge = np.array([0.0, float(q.bounds[1, 1])])                  # at the box edge: no room
    assert _with_margin(q, edge)[1] == pytest.approx(float(q.bounds[1, 1]))
    assert np.array_equal(_with_margin(q, np.zeros(2)), np.zeros(2))   # nothing to push
    # a course alteration that ends the encounter is never released as 'unending'
    assert never_clears(q, stbd) is False
    slow = [Target("o", 300.0, 0.0, 0.0, 2.5)]
    q2 = build_problem(OWN, slow, S, EncounterMemory(), 0.0)
    assert never_clears(q2, np.array([-2.5, 0.0])) is True           # following her: released
    assert never_clears(q2, np.array([0.0, D(40.0)])) is False       # overtaking her: held


def test_an_unending_commitment_is_replaced_only_by_a_manoeuvre_that_ends_the_encounter(monkeypatch):
    """'Unending' releases a commitment that never ends the encounter - for one that does.  When the
    replacement never ends it either, re-solving every cycle gave a new alteration each time, a degree
    apart (random-0-0010: 43 -> 42 -> 41 deg, a succession of small alterations, Rule 8(b)): the
    committed manoeuvre is held instead."""
    import importlib
    dmod = importlib.import_module("service.decision.decide")
    tgt = Target("x", 500.0, 500.0, D(270), 5.0)
    committed = EncounterMemory(0.0, (), Manoeuvre(D(40.0), OWN.speed_mps, 1, 0.0))
    calls = []

    def never(p, x, full=None):            # the committed one never clears; the replacement per `ends`
        calls.append(np.asarray(x, float).copy())
        return len(calls) == 1 or not ends
    monkeypatch.setattr(dmod, "never_clears", never)
    ends = False
    d = decide(OWN, [tgt], S, memory=committed, now_s=1.0)
    assert len(calls) == 2 and d.extra["commitment"] == "held"
    assert math.degrees(d.course_rad) == pytest.approx(40.0) and d.memory.manoeuvre.since_s == 0.0
    calls.clear()
    ends = True
    d = decide(OWN, [tgt], S, memory=committed, now_s=1.0)
    assert len(calls) == 2 and d.extra["commitment"] == "unending" and d.memory.manoeuvre.since_s == 1.0


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_in_extremis_for_a_vessel_overtaking_the_own_ship_turns_away_from_her_passing_side(side):
    """Being overtaken is no crossing (Rule 17(c) does not apply), but acting in extremis (Rule
    17(a)(ii)/(b)) the own ship turns away from the side the overtaking vessel passes on, not across
    her track: random-0-0013 turned 36 deg to port for a vessel passing 15 m to port, found it
    infeasible 4 s later while turning and went to starboard - a weave.  side -1: she passes to port."""
    w = (8.05 * math.cos(D(3.5 * side)) - 5.0, 8.05 * math.sin(D(3.5 * side)))     # relative velocity
    t_cpa, cpa = 55.0, (0.0, 15.0 * side)                                           # abeam at the CPA
    tgt = Target("o", cpa[0] - w[0] * t_cpa, cpa[1] - w[1] * t_cpa, D(3.5 * side) % (2 * math.pi), 8.05)
    d = decide(OWN, [tgt], S, memory=EncounterMemory(), now_s=0.0)
    a = enc(d, "o")
    assert a.encounter is Encounter.BEING_OVERTAKEN and a.role is Role.IN_EXTREMIS
    assert d.action in (Action.AVOID, Action.EMERGENCY)
    if abs(d.delta_course_rad) > 1e-4:
        assert math.copysign(1.0, d.delta_course_rad) == -side                     # away from her


# -- issue 12, session 8: survivors of the seed-23 sample (rest of the scope) ---------------------

def test_course_alone_stays_within_its_limit_and_the_box():
    """Head-on at 1 km: the smallest course alteration alone that clears is 6 deg.  With a 5.5 deg
    limit there is none (not 6 deg, one step beyond); a box of speed reductions only (a committed
    speed cut) holds no course alteration alone at all."""
    from service.decision.seamanship import course_alone
    tgt = [Target("h", 1000.0, 0.0, D(180), 5.0)]
    x = course_alone(build_problem(OWN, tgt, DecisionSettings()))
    assert x is not None and x[0] == 0.0 and math.degrees(x[1]) == pytest.approx(6.0)
    assert course_alone(build_problem(OWN, tgt, DecisionSettings(course_alone_max_rad=D(5.5)))) is None
    assert course_alone(build_problem(OWN, tgt, DecisionSettings(course_alone_max_rad=D(6.0)))) is not None
    q = build_problem(OWN, tgt, DecisionSettings())
    q.bounds = q.bounds.copy()
    q.bounds[0] = [-3.0, -1.0]
    assert course_alone(q) is None


def test_an_emergency_port_turn_names_the_rules_it_breaks():
    from service.decision.seamanship import rules_broken
    crossing = build_problem(OWN, [Target("x", 500.0, 500.0, D(270), 5.0)], DecisionSettings())
    head_on = build_problem(OWN, [Target("h", 1000.0, 0.0, D(180), 5.0)], DecisionSettings())
    assert rules_broken(crossing, -D(30)) == ["Rule 15 (port turn, crossing)"]
    assert rules_broken(head_on, -D(30)) == ["Rule 14 (port turn head-on)"]
    assert rules_broken(crossing, D(30)) == []


def test_a_logged_memory_without_targets_reads_back_empty():
    m = EncounterMemory.from_dict({"t_s": 3.0})
    assert m.t_s == 3.0 and m.targets == () and m.manoeuvre is None


# -- issue 12, session 9: survivors of the seed-24 sample ---------------------------------------------

def test_the_commitment_margin_pushes_only_a_speed_reduction_or_a_course_alteration():
    """``_with_margin``: nothing committed, or a speed increase, is no manoeuvre to push further -
    even where a 0.25 m/s reduction would clear everything too (no threat at all here)."""
    from service.decision.seamanship import _with_margin
    q = build_problem(OWN, [Target("far", 5000.0, 5000.0, 0.0, 1.0)], S, EncounterMemory(), 0.0)
    assert float(q.fitness.violation(np.array([[-0.25, 0.0]]))[0]) <= 0.0     # a reduction would clear
    for x in ([0.0, 0.0], [0.5, 0.0]):
        assert _with_margin(q, np.array(x)).tolist() == x


def test_a_held_commitment_is_feasible_and_a_slow_own_ship_keeps_her_speed():
    """The held alteration is reported feasible (it clears every constraint: that is why it is held);
    an own ship at 0.5 m/s keeps 0.5 m/s with nothing about, and slowing for a head-on vessel
    commands her speed plus the decided change - no floor at some minimum speed."""
    d1 = decide(OWN, HEAD_ON, S, memory=EncounterMemory(), now_s=0.0)
    d2 = decide(OwnShip(0.0, 0.0, 0.0, 5.0), [Target("h", 800.0, 0.0, D(180), 5.0)], S, memory=d1.memory, now_s=20.0)
    assert d2.extra["commitment"] == "held" and d2.feasible is True
    slow = decide(OwnShip(0.0, 0.0, 0.0, 0.5), [], S)
    assert slow.action is Action.KEEP and slow.speed_mps == 0.5
    slow = decide(OwnShip(0.0, 0.0, 0.0, 0.5), [Target("h", 300.0, 0.0, D(180), 0.5)], S)
    assert slow.action is Action.AVOID and slow.delta_speed_mps < 0.0
    assert slow.speed_mps == pytest.approx(0.5 + slow.delta_speed_mps, abs=1e-12)


def test_a_speed_change_ending_the_encounter_in_exactly_the_resolution_time_is_held():
    """``never_clears``: a speed change alone is released only if it does not end the encounter
    *within* RESOLVE_S - one that ends it in exactly 150 s (the times are on a 5 s grid, so this
    happens) is held, although a course alteration would end it too (fresh seed-25 triage)."""
    from service.decision import resolve as _res
    from service.decision.seamanship import _EPS_DC_RAD, _resolution_grid, never_clears
    tgt = [Target("o", 325.0, 20.0, D(90.0), 1.0)]          # crossing ahead, slowly, left to right
    q = build_problem(OWN, tgt, S, EncounterMemory(), 0.0)
    idx = np.flatnonzero(q.active)
    cut = np.array([-3.0, 0.0])
    assert float(q.fitness.violation(cut[None, :])[0]) <= 0.0                 # it clears: holdable
    assert float(_res.time_to_clear(q, cut, idx)[0]) == _res.RESOLVE_S        # ends in exactly 150 s
    G = _resolution_grid(q)
    G = G[np.abs(G[:, 1]) > _EPS_DC_RAD]
    assert np.any(_res.time_to_clear(q, G, idx) <= _res.RESOLVE_S)            # so would a turn
    assert never_clears(q, cut) is False


def test_a_memory_without_a_manoeuvre_round_trips():
    """Encounters remembered, nothing committed (a KEEP, or stand-on): logged and read back as such
    (seed-26)."""
    m = EncounterMemory(5.0, (TargetMemory("mmsi:1", Encounter.HEAD_ON, Role.GIVE_WAY, 0, 1, 1.0, 5.0),), None)
    d = json.loads(json.dumps(m.to_dict()))
    assert d["manoeuvre"] is None
    assert EncounterMemory.from_dict(d) == m


# -- issue 12, session 10: survivors of the whole-scope mutation run (memory.py) --------------------

def test_past_and_clear_at_the_cpa_now_and_exactly_at_the_widened_gate():
    """``past_and_clear`` read from its docstring, at its edges (gate 100 m widened by 10 %: 110 m;
    TCPA gate 300 s).  At the CPA now (TCPA 0) a vessel has not yet passed: it is clear only passing
    on the agreed side; "at least" the widened gate is inclusive; a CPA *beyond* the TCPA gate is
    too slow to matter, one exactly at it is not; a vessel keeping station exactly at the widened
    gate is clear."""
    s = DecisionSettings()
    wide = s.dcpa_threshold_m * (1.0 + s.clear_margin_frac)

    def clear(dcpa, tcpa, rng, w=3.0, stb=None, side=1):
        stb = dcpa if stb is None else stb
        return bool(past_and_clear([False], [dcpa], [tcpa], [rng], [w], [stb], [side], s)[0])

    assert clear(200.0, 0.0, 200.0, stb=200.0, side=1) is True       # at CPA, passing on the agreed side
    assert clear(200.0, 0.0, 200.0, stb=-200.0, side=1) is False     # at CPA, on the wrong side: not passed
    assert clear(200.0, -1.0, 200.0, stb=-200.0, side=1) is True     # a second later: passed
    assert clear(wide, -5.0, wide, stb=-wide, side=1) is True         # passed, exactly the widened gate off
    assert clear(wide, 20.0, 300.0) is True                          # passing exactly that far, agreed side
    assert clear(50.0, s.tcpa_threshold_s, 2000.0) is False           # CPA exactly at the TCPA gate
    assert clear(50.0, s.tcpa_threshold_s + 1.0, 2000.0) is True      # beyond it: too slow to matter
    assert clear(50.0, 1e9, wide, w=0.0) is True                     # keeping station, exactly that far
    assert clear(50.0, 1e9, wide - 1.0, w=0.0) is False


def test_an_empty_logged_memory_reads_back_as_the_empty_memory():
    assert EncounterMemory.from_dict({}) == EncounterMemory()
    assert EncounterMemory.from_dict({}).t_s == 0.0


def test_a_committed_course_is_logged_as_a_compass_course():
    """decisions.jsonl: the committed course in degrees 0 <= c < 360, whatever turn it was given in."""
    for given, want in ((-5.0, 355.0), (355.0, 355.0), (365.0, 5.0)):
        assert Manoeuvre(math.radians(given), 5.0, 1, 0.0).to_dict()["course_deg"] == pytest.approx(want)


# -- issue 12, session 10: survivors of the whole-scope mutation run (seamanship.py) ----------------

@pytest.mark.parametrize("box_course_deg, xc, want_speed", [
    ((-90.0, -30.0), (-0.1, 0.0), (-4.0, -0.1)),     # a port-only box: the speed reduction still stays >= 0.1
    ((30.0, 90.0), (0.3, 0.0), (0.3, 1.0)),          # a starboard-only box: the speed increase stays one
    ((-90.0, -60.0), (0.5, 0.0), (0.5, 1.0)),
])
def test_the_committed_speed_change_bounds_the_speed_whatever_the_course_box(box_course_deg, xc, want_speed):
    """``committed_box``: a speed reduction stays at least as large, a speed increase stays one - the
    speed row of the box, whatever the course row is (a turn restriction can leave one side only)."""
    box = np.array([[-4.0, 1.0], [D(box_course_deg[0]), D(box_course_deg[1])]])
    B = committed_box(box, np.array(xc))
    assert B[0].tolist() == pytest.approx(list(want_speed), abs=1e-12)


def test_enlargements_with_a_large_course_step_also_try_the_small_one():
    """``enlarge_boxes``: steps of 33 deg and exactly 0.5 m/s - the course step is larger than
    ENLARGE_MIN_COURSE_RAD, so the 10 deg growth is tried too (either step larger suffices)."""
    boxes = enlarge_boxes(BOX, np.array([0.0, D(20.0)]), D(33.0), ENLARGE_MIN_SPEED_MPS)
    assert [round(math.degrees(b[1, 0]), 6) for b in boxes if b[1, 0] > D(20.0) + 1e-9] == [53.0, 30.0]


def test_enlarging_a_large_port_alteration_grows_the_speed_reduction_from_the_speed_it_had():
    """A committed 70 deg port alteration at the mission speed: the speed box is a 1 m/s reduction
    (upper bound -1 m/s), not bounded by the course row; a committed 2.5 m/s reduction grows to a
    box of [-4, -3.5] m/s (half a metre per second wide: still a box)."""
    (speed,) = [b for b in enlarge_boxes(BOX, np.array([0.0, -D(70.0)]), D(33.0), 1.0) if b[0, 1] < 1.0][:1]
    assert speed[0].tolist() == pytest.approx([-4.0, -1.0])
    boxes = enlarge_boxes(BOX, np.array([-2.5, 0.0]), D(33.0), 1.0)
    assert [b[0].tolist() for b in boxes][:1] == [pytest.approx([-4.0, -3.5])]


def test_a_new_alteration_at_the_rule_8_minimum_that_is_also_the_targets_edge_gets_the_margin():
    """``_with_margin``: head-on at 1 km the smallest clearing alteration is 6 deg; with a Rule 8
    minimum of 6 deg, 3 deg less does not clear the target (the minimum is also its edge): the
    alteration is pushed the 3 deg margin further (9 deg)."""
    from service.decision.seamanship import _with_margin
    s6 = DecisionSettings(rule8_min_course_change_rad=D(6.0))
    q = build_problem(OWN, [Target("h", 1000.0, 0.0, D(180), 5.0)], s6)
    x = np.array([0.0, D(6.0)])
    assert float(q.fitness.violation(x[None, :])[0]) <= 0.0
    assert float(np.max(q.fitness.per_target(np.array([0.0, D(3.0)])))) > 0.0
    assert math.degrees(_with_margin(q, x)[1]) == pytest.approx(9.0)


def test_a_starboard_alteration_is_never_mirrored_to_port_and_port_goes_starboard_only_inside_the_box():
    """``_starboard_on_a_tie``: a starboard alteration stays starboard even where port would clear too
    (no threat at all); a port one becomes starboard only if that is inside the box - at its edge
    yes, beyond it no."""
    from service.decision.seamanship import _starboard_on_a_tie
    q = build_problem(OWN, [Target("far", 5000.0, 5000.0, 0.0, 1.0)], S, EncounterMemory(), 0.0)
    stbd, port = np.array([0.0, D(40.0)]), np.array([0.0, -D(40.0)])
    assert float(q.fitness.violation(port[None, :])[0]) <= 0.0 and float(q.fitness.violation(stbd[None, :])[0]) <= 0.0
    assert _starboard_on_a_tie(q, stbd).tolist() == stbd.tolist()
    q.bounds = q.bounds.copy()
    q.bounds[1] = [-D(90.0), D(40.0)]                              # starboard limited to 40 deg
    port50 = np.array([0.0, -D(50.0)])
    assert float(q.fitness.violation(np.array([[0.0, D(50.0)]]))[0]) <= 0.0    # it would clear, but is beyond
    assert _starboard_on_a_tie(q, port50).tolist() == port50.tolist()
    assert _starboard_on_a_tie(q, port).tolist() == pytest.approx([0.0, D(40.0)])   # exactly at the edge


def test_time_lost_of_a_stop_and_of_a_slow_mission():
    """``time_lost_s``: a stop held for 100 s loses the 100 s (nothing made good); on a 0.5 m/s
    mission, halving the speed for 100 s loses 50 s."""
    from types import SimpleNamespace
    from service.decision.seamanship import time_lost_s
    assert time_lost_s(SimpleNamespace(v0=5.0), np.array([[-5.0, 0.0]]), np.array([100.0]))[0] == pytest.approx(100.0)
    assert time_lost_s(SimpleNamespace(v0=0.5), np.array([[-0.25, 0.0]]), np.array([100.0]))[0] == pytest.approx(50.0)


def test_the_resolution_grid_is_10_degrees_by_half_a_metre_per_second_over_the_box():
    """``_resolution_grid`` (docstring): the 10 deg x 0.5 m/s grid over the box, speed reductions only,
    plus the Rule 8 minimum alteration to either side - every feasible point (no threat here)."""
    from service.decision.seamanship import _resolution_grid
    q = build_problem(OWN, [Target("far", 5000.0, 5000.0, 0.0, 1.0)], S, EncounterMemory(), 0.0)
    B = q.bounds
    G = _resolution_grid(q)
    speeds, courses = np.unique(G[:, 0]), np.unique(G[:, 1])
    assert speeds[0] == pytest.approx(B[0, 0]) and speeds[-1] == pytest.approx(min(0.0, B[0, 1]))
    assert np.max(np.diff(speeds)) == pytest.approx(0.5, abs=1e-9)
    assert courses[0] == pytest.approx(B[1, 0]) and courses[-1] == pytest.approx(B[1, 1])
    outer = courses[courses >= D(33.0) - 1e-9]                     # below the Rule 8 minimum: infeasible
    assert np.max(np.diff(outer)) <= D(10.0) + 1e-9
    assert np.any(np.isclose(courses, D(33.0))) and np.any(np.isclose(courses, -D(33.0)))
    q.bounds = B.copy()
    q.bounds[0] = [-3.0, -1.0]                                     # a committed speed cut's box
    assert np.max(_resolution_grid(q)[:, 0]) == pytest.approx(-1.0)


def test_a_resolving_replacement_logs_the_manoeuvre_it_replaced():
    """decisions.jsonl ``resolved_from_x``: the (speed change, course change) that was replaced - here
    the Rule 8(b) course alteration alone (no speed change)."""
    from service.decision.seamanship import _resolving
    tgt = Target("c", 5.0 * 55 - 4.86 * math.cos(D(15.0)) * 55, -4.86 * math.sin(D(15.0)) * 55, D(15.0), 4.86)
    q = build_problem(OWN, [tgt], S, EncounterMemory(), 0.0)
    x = np.array([0.0, D(40.0)])
    info = {}
    y = _resolving(q, x, info)
    assert not np.array_equal(y, x) and info["resolved_from_x"] == (0.0, D(40.0))


def test_never_clears_searches_the_whole_box_it_is_given_and_nothing_without_an_encounter():
    """``never_clears``: a 2 m/s speed cut letting a slow crossing vessel pass ends the encounter only
    after minutes; a course alteration in the whole manoeuvre box ends it sooner - so it is released,
    whether the problem is the whole box or a speed-only box with ``full`` giving the whole one.
    Without any remembered encounter nothing is unending."""
    from service.decision.seamanship import never_clears
    tgt = Target("x", 500.0 * math.cos(D(30.0)), 500.0 * math.sin(D(30.0)), D(270), 2.0)
    q = build_problem(OWN, [tgt], S, EncounterMemory(), 0.0)
    cut = np.array([-3.0, 0.0])
    assert never_clears(q, cut) is True
    qs = build_problem(OWN, [tgt], S, EncounterMemory(), 0.0)
    qs.bounds = qs.bounds.copy()
    qs.bounds[1] = [0.0, 0.0]                                      # speed changes only
    assert never_clears(qs, cut) is False                           # no course alteration in it
    assert never_clears(qs, cut, full=lambda: q) is True
    none = build_problem(OWN, [Target("far", 5000.0, 5000.0, 0.0, 1.0)], S, EncounterMemory(), 0.0)
    assert not none.active.any() and never_clears(none, cut) is False


def test_course_alone_is_the_smallest_half_degree_step_either_side_and_stays_in_the_box():
    """Rule 8(b) ``_course_alone`` (docstring): 0.5 deg steps from 0.5 deg, starboard first on a tie,
    port when only port clears; never outside the manoeuvre box (nothing rather than an alteration
    beyond it); the Rule 8 minimum itself is a step even off the 0.5 deg grid and at the limit."""
    from service.decision.seamanship import course_alone
    s = DecisionSettings()
    x = course_alone(build_problem(OWN, [Target("h", 1000.0, -95.0, D(180), 5.0)], s))
    assert math.degrees(x[1]) == pytest.approx(0.5)                         # the first step
    q = build_problem(OWN, [Target("o", 300.0, 10.0, 0.0, 2.0)], s)          # overtaking, her to starboard
    x = course_alone(q)
    assert x[0] == 0.0 and math.degrees(x[1]) == pytest.approx(-5.0)        # only port clears that soon
    q.bounds = q.bounds.copy()
    q.bounds[1] = [-D(3.0), D(90.0)]                                         # port limited to 3 deg
    x = course_alone(q)
    assert x is None or -D(3.0) - 1e-12 <= x[1] <= D(90.0)
    q = build_problem(OWN, [Target("h", 1000.0, 0.0, D(180), 5.0)], s)
    q.bounds = q.bounds.copy()
    q.bounds[1] = [-D(90.0), D(5.0)]                                         # starboard limited to 5 deg
    x = course_alone(q)                                                      # 6 deg would clear: beyond
    assert x is None or x[1] <= D(5.0) + 1e-12
    r8 = DecisionSettings(rule8_min_course_change_rad=D(33.3))
    x = course_alone(build_problem(OWN, [Target("h", 1000.0, 0.0, D(180), 5.0)], r8))
    assert math.degrees(x[1]) == pytest.approx(33.3)
    at_limit = DecisionSettings(rule8_min_course_change_rad=D(33.3), course_alone_max_rad=D(33.3))
    x = course_alone(build_problem(OWN, [Target("h", 1000.0, 0.0, D(180), 5.0)], at_limit))
    assert x is not None and math.degrees(x[1]) == pytest.approx(33.3)


@pytest.mark.parametrize("speed_row, found", [((-4.0, 0.5), True), ((-4.0, 0.0), True), ((0.0, 1.0), True),
                                              ((0.5, 1.0), False)])
def test_course_alone_needs_the_present_speed_inside_the_speed_box(speed_row, found):
    """A course alteration *alone* keeps the speed: only if a speed change of 0 is in the box (its
    ends included)."""
    from service.decision.seamanship import course_alone
    q = build_problem(OWN, [Target("h", 1000.0, 0.0, D(180), 5.0)], DecisionSettings())
    q.bounds = q.bounds.copy()
    q.bounds[0] = list(speed_row)
    assert (course_alone(q) is not None) is found


def test_an_emergency_names_rule_17c_and_the_starboard_turn_restriction_and_a_speed_change_breaks_neither():
    """``rules_broken``: a port turn with a stand-on crossing vessel on the port side breaks Rule 17(c);
    a starboard turn against a turn restriction (a vessel overtaking to starboard, in extremis) names
    it; a speed change alone names no side rule."""
    from service.decision.seamanship import rules_broken
    s = DecisionSettings()
    stand_on = build_problem(OWN, [Target("p", 300.0, -300.0, D(90), 5.0)], s)
    assert rules_broken(stand_on, -D(30)) == ["Rule 17(c) (port turn, vessel on the port side)"]
    assert rules_broken(stand_on, 0.0) == []
    w = (8.05 * math.cos(D(3.5)) - 5.0, 8.05 * math.sin(D(3.5)))
    tgt = Target("o", -w[0] * 55.0, 15.0 - w[1] * 55.0, D(3.5), 8.05)
    q = build_problem(OWN, [tgt], S, EncounterMemory(), 0.0)
    assert q.turn_max and rules_broken(q, D(30)) == ["turn restriction (starboard)"]


# -- session 22: the parallel leg once the mission course passes her outside the risk gate ------------

def _after_alteration(target_now: Target, now_s: float = 20.0):
    """A head-on vessel met at 1000 m (33 deg to starboard committed, remembered as head-on: she must
    pass on the own port side), then ``target_now`` at ``now_s``: the next cycle's decision."""
    d1 = decide(OWN, HEAD_ON, S, memory=EncounterMemory(), now_s=0.0)
    assert d1.action is Action.AVOID and d1.delta_course_rad >= D(33.0) - 1e-9
    return d1, decide(OWN, [target_now], S, memory=d1.memory, now_s=now_s)


@pytest.mark.parametrize("east_m, want", [
    (-95.0, "held"),        # the mission course would pass her inside the gate: the alteration goes on
    (-100.5, "parallel"),   # just outside the plain gate (100 m), inside the widened one (110 m)
    (-109.5, "parallel"),
    (-110.5, "released"),   # outside the widened gate: past and clear, the encounter ends
    (105.0, "held"),        # outside the gate but on the wrong side (starboard to starboard, Rule 14)
])
def test_the_mission_course_is_sailed_once_it_passes_her_outside_the_risk_gate(east_m, want):
    """Oracle: a head-on vessel 800 m ahead on the reciprocal course, ``east_m`` to starboard of the leg
    (negative: to port), so the mission course passes her at DCPA ``|east_m|`` (TCPA 80 s).  Rule 8(d)
    asks for a pass at a safe distance - the risk gate here - on the side Rule 14 gives; past and clear
    needs the gate widened by 10 %."""
    d1, d2 = _after_alteration(Target("h", 800.0, east_m, D(180), 5.0))
    if want == "released":
        assert d2.action is Action.KEEP and not d2.memory.active
        return
    assert d2.action is Action.AVOID and d2.memory.active
    assert d2.extra["commitment"] == want
    if want == "parallel":
        assert d2.course_rad == pytest.approx(OWN.course_rad, abs=1e-12) and d2.speed_mps == OWN.speed_mps
        assert d2.delta_course_rad == 0.0 and d2.delta_speed_mps == 0.0 and d2.feasible
        assert "parallel leg" in d2.reason and "passes 1 threat(s)" in d2.reason
        assert d2.extra["violation"] == 0.0 and d2.extra["n_threats"] == 1
        # the commitment is kept, unchanged: the alteration resumes on the same side if she closes again
        assert d2.memory.manoeuvre == d1.memory.manoeuvre
    else:
        assert d2.course_rad == pytest.approx(d1.course_rad, abs=1e-12)


def test_a_parallel_leg_resumes_the_committed_alteration_when_she_closes_again():
    d1, d2 = _after_alteration(Target("h", 800.0, -105.0, D(180), 5.0))
    assert d2.extra["commitment"] == "parallel"
    # she alters towards the own track (her port: the wrong way): the mission course now passes at 60 m
    d3 = decide(OWN, [Target("h", 780.0, -104.0, D(180) - math.atan2(44.0, 780.0 / 10.0 * 5.0), 5.0)], S,
                memory=d2.memory, now_s=22.0)
    assert d3.action is Action.AVOID and d3.extra["commitment"] in ("held", "enlarged")
    assert d3.delta_course_rad >= D(33.0) - 1e-9                 # the same side, at least as large
    assert d3.memory.manoeuvre.since_s == d1.memory.manoeuvre.since_s


def test_no_parallel_leg_beside_a_vessel_passing_slowly():
    """Relative speed under ``PARALLEL_MIN_REL_SPEED_MPS`` (overtaking a vessel nearly keeping station
    105 m off): the alteration goes on, it opens the range (a parallel leg there would last for minutes)."""
    from service.decision.memory import PARALLEL_MIN_REL_SPEED_MPS
    for dv, want in ((0.4, False), (0.5, True), (0.6, True)):       # "at least" the limit
        assert (dv >= PARALLEL_MIN_REL_SPEED_MPS) is want
        d1 = decide(OWN, [Target("o", 100.0, -10.0, 0.0, 5.0 - dv)], S, memory=EncounterMemory(), now_s=0.0)
        assert d1.action is Action.AVOID and d1.memory.active
        d2 = decide(OWN, [Target("o", 100.0, -105.0, 0.0, 5.0 - dv)], S, memory=d1.memory, now_s=20.0)
        assert d2.action is Action.AVOID and d2.memory.active
        assert (d2.extra["commitment"] == "parallel") is want, (dv, d2.extra["commitment"])


def test_no_parallel_leg_for_a_vessel_stood_on_for_before_she_has_passed():
    """A vessel crossing from port that the own ship stood on for and acted for in extremis (Rule
    17(a)(ii)/(b)): the mission course would pass her 141 m off (outside the gate) but her CPA is
    still ahead - returning to the course before she has passed is a turn towards her (Rule 17(c))."""
    d1 = decide(OWN, [Target("p", 250.0, -250.0, D(90), 5.0)], S, memory=EncounterMemory(), now_s=0.0)
    a = enc(d1, "p")
    assert a.encounter is Encounter.CROSSING_STAND_ON and a.role is Role.IN_EXTREMIS
    assert d1.action is Action.AVOID and d1.delta_course_rad > 0.0
    d2 = decide(OWN, [Target("p", 450.0, -250.0, D(90), 5.0)], S, memory=d1.memory, now_s=20.0)
    a = enc(d2, "p")
    assert a.dcpa_m == pytest.approx(141.42, abs=0.1) and a.tcpa_s == pytest.approx(70.0, abs=0.1)
    assert d2.action is Action.AVOID and d2.memory.active and d2.extra["commitment"] in ("held", "enlarged")
    assert d2.delta_course_rad >= d1.delta_course_rad - 1e-9        # on, to starboard: not back to the course


def test_no_parallel_leg_for_a_committed_speed_change():
    """The parallel leg undoes a course alteration alone.  A committed speed change (with or without a
    course alteration) is held on until past and clear: back at the mission speed the own ship comes up
    again with a vessel it slowed for (trafficgen 32: overtaking a slow ship, re-engaged 69 deg later)."""
    d1 = decide(OWN, HEAD_ON, S, memory=EncounterMemory(), now_s=0.0)
    for speed in (3.5, 4.0):
        mem = dataclasses.replace(d1.memory, manoeuvre=Manoeuvre(d1.course_rad, speed, 1, 0.0))
        d2 = decide(OWN, [Target("h", 800.0, -105.0, D(180), 5.0)], S, memory=mem, now_s=20.0)
        assert d2.action is Action.AVOID and d2.memory.active and d2.extra["commitment"] != "parallel"
        assert d2.speed_mps <= speed + 1e-9
    mem = dataclasses.replace(d1.memory, manoeuvre=Manoeuvre(d1.course_rad, 5.0, 1, 0.0))
    d2 = decide(OWN, [Target("h", 800.0, -105.0, D(180), 5.0)], S, memory=mem, now_s=20.0)
    assert d2.extra["commitment"] == "parallel"


def test_the_parallel_leg_has_hysteresis_and_is_logged_in_the_memory():
    """A pass reported at 100.6 / 99.6 m on alternate cycles (a degree of noise in her course): once on
    the parallel leg it is kept down to the gate narrowed by ``PARALLEL_LEAVE_FRAC`` (90 m) - no flip
    between 000 and 033 every cycle (review) - and left below it, the committed alteration resumed."""
    from service.decision.memory import PARALLEL_LEAVE_FRAC
    leave_m = S.dcpa_threshold_m * (1.0 - PARALLEL_LEAVE_FRAC)
    d1, d = _after_alteration(Target("h", 800.0, -99.6, D(180), 5.0))
    assert d.extra["commitment"] == "held" and not d.memory.parallel      # not yet: inside the plain gate
    seq = []
    for k, east in enumerate((-100.6, -99.6, -100.6, -99.6, -(leave_m + 0.5), -(leave_m - 0.5), -99.6)):
        d = decide(OWN, [Target("h", 790.0 - 2.0 * k, east, D(180), 5.0)], S, memory=d.memory, now_s=21.0 + k)
        seq.append(d.extra["commitment"])
        assert d.memory.parallel is (d.extra["commitment"] == "parallel")
        back = EncounterMemory.from_dict(json.loads(json.dumps(d.memory.to_dict())))
        assert back.parallel is d.memory.parallel and back.to_dict() == d.memory.to_dict()   # replayable
    assert seq == ["parallel"] * 5 + ["held", "held"]          # entered at 100 m, left below 90, not re-entered below 100
    assert "parallel" not in d1.memory.to_dict()               # logs written before read back unchanged


def test_no_parallel_leg_across_a_bow_or_into_another_vessel_or_for_one_merely_far_off(monkeypatch):
    """The guards, each alone: the mission course crossing ahead of a vessel crossing from starboard at
    close quarters (Rule 15); the mission course violating another vessel's safety region; a vessel
    stood on for whose CPA is ahead, however far off (a stand-on vessel must have passed: no "far off"
    or "too slow to matter" clear for the parallel leg)."""
    import sys
    dd = sys.modules["service.decision.decide"]        # (the package's ``decide`` is the function)
    base = Target("h", 800.0, -105.0, D(180), 5.0)
    d1, d2 = _after_alteration(base)
    assert d2.extra["commitment"] == "parallel"
    # Rule 15: the same pass, with the bow check saying the mission course crosses a bow
    with monkeypatch.context() as m:
        m.setattr(dd, "_crosses_a_bow", lambda p: True)
        assert decide(OWN, [base], S, memory=d1.memory, now_s=20.0).extra["commitment"] != "parallel"
    # a vessel crossing from starboard that is no risk (the mission course passes ahead of her 139 m off,
    # TCPA 60 s) but whose bow it crosses at close quarters (colregs.CROSSING_AHEAD_R radii + 10 %: 165 m)
    xing = Target("x", 250.0, 250.0, D(270), 2.0)
    from service.decision.rule15 import crosses_ahead
    assert crosses_ahead(OWN, xing, S)
    d = decide(OWN, [base, xing], S, memory=d1.memory, now_s=20.0)
    a = enc(d, "x")
    assert not a.risk and a.dcpa_m == pytest.approx(139.3, abs=0.3)
    assert d.action is Action.AVOID and d.extra["commitment"] != "parallel"
    # another vessel stopped dead ahead on the mission course: the zero manoeuvre enters her safety region
    d = decide(OWN, [base, Target("s", 400.0, 0.0, 0.0, 0.0)], S, memory=d1.memory, now_s=20.0)
    assert d.extra["commitment"] != "parallel" and d.delta_course_rad > 0.0
    # stood on for, far off but not passed: a vessel crossing from port, CPA 80 s ahead 212 m off - beyond
    # twice the plain gate (200 m: "far off" for it), inside twice the widened one (220 m: not released)
    so = decide(OWN, [Target("p", 250.0, -250.0, D(90), 5.0)], S, memory=EncounterMemory(), now_s=0.0)
    assert enc(so, "p").role is Role.IN_EXTREMIS
    d = decide(OWN, [Target("p", 550.0, -250.0, D(90), 5.0)], S, memory=so.memory, now_s=20.0)
    a = enc(d, "p")
    assert a.dcpa_m == pytest.approx(212.13, abs=0.1) and a.tcpa_s == pytest.approx(80.0, abs=0.1)
    assert d.action is Action.AVOID and d.memory.active and d.extra["commitment"] != "parallel"


def test_a_parallel_leg_once_a_vessel_stood_on_for_has_passed_outside_the_gate():
    """A vessel crossing from port that the own ship stood on for and acted for in extremis: once she has
    passed (TCPA < 0) and is 105 m off (outside the plain gate, inside the widened one) the mission
    course is sailed; at 95 m, not yet (and once on it, kept down to 90 m)."""
    from service.decision.memory import passes_outside_gate
    so = decide(OWN, [Target("p", 250.0, -250.0, D(90), 5.0)], S, memory=EncounterMemory(), now_s=0.0)
    assert enc(so, "p").role is Role.IN_EXTREMIS
    for off, want in ((105.0, "parallel"), (95.0, "held")):
        # she passed ahead to the own starboard side, heading east: 1 s after her CPA, ``off`` m off
        x = off / math.sqrt(2.0)
        t = Target("p", x - 5.0, x + 5.0, D(90), 5.0)
        d = decide(OWN, [t], S, memory=so.memory, now_s=30.0)
        a = enc(d, "p")
        assert a.tcpa_s < 0.0 and a.range_m == pytest.approx(off, abs=0.5)
        assert d.memory.active and d.extra["commitment"] in ((want,) if want == "parallel" else ("held", "enlarged"))
    # the pure function: nothing remembered is no parallel leg
    assert passes_outside_gate([False], [False], [500.0], [50.0], [500.0], [5.0], [0.0], [0], S, [True],
                               staying=False) is False
    assert passes_outside_gate([True], [False], [500.0], [50.0], [500.0], [5.0], [0.0], [0], S, [True],
                               staying=False) is True
