"""COLREGS encounter classification on canonical geometries, both profiles (Fig 5; Rules 13-17)."""

import math

import numpy as np
import pytest

from service.decision import (DecisionSettings, Encounter, OwnShip, Role, Side, Target, build_problem)
from service.decision.colregs import ENCOUNTERS, ROLES, SIDES

D = math.radians


def rotate(own_course, n, e):
    """Rotate a scene given with the own ship heading north by ``own_course`` (clockwise)."""
    c, s = math.cos(own_course), math.sin(own_course)
    return n * c - e * s, n * s + e * c


# (name, target north, east, course relative to own course, speed, own speed) for own heading north
SCENES = {
    "head_on": (1000.0, 0.0, D(180), 5.0, 5.0),
    "head_on_offset": (1000.0, 60.0, D(185), 5.0, 5.0),
    "starboard_crossing": (500.0, 500.0, D(270), 5.0, 5.0),
    "port_crossing": (500.0, -500.0, D(90), 5.0, 5.0),
    "overtaking": (300.0, 10.0, D(0), 2.0, 5.0),
    "being_overtaken": (-300.0, 10.0, D(0), 8.0, 5.0),
    "no_risk": (1000.0, 1000.0, D(45), 5.0, 5.0),
}

COLREGS = {
    "head_on": (Encounter.HEAD_ON, Role.GIVE_WAY, Side.PORT),
    "head_on_offset": (Encounter.HEAD_ON, Role.GIVE_WAY, Side.PORT),
    "starboard_crossing": (Encounter.CROSSING_GIVE_WAY, Role.GIVE_WAY, Side.PORT),
    "port_crossing": (Encounter.CROSSING_STAND_ON, Role.STAND_ON, Side.ANY),
    "overtaking": (Encounter.OVERTAKING, Role.GIVE_WAY, Side.ANY),
    "being_overtaken": (Encounter.BEING_OVERTAKEN, Role.STAND_ON, Side.ANY),
    "no_risk": (Encounter.NO_RISK, Role.NONE, Side.ANY),
}

PAPER = {
    "head_on": (Encounter.HEAD_ON, Role.GIVE_WAY, Side.PORT),
    "head_on_offset": (Encounter.HEAD_ON, Role.GIVE_WAY, Side.PORT),
    "starboard_crossing": (Encounter.CROSSING_GIVE_WAY, Role.GIVE_WAY, Side.PORT),
    "port_crossing": (Encounter.CROSSING_STAND_ON, Role.GIVE_WAY, Side.STARBOARD),   # paper: turn left
    "overtaking": (Encounter.OVERTAKING, Role.GIVE_WAY, Side.STARBOARD),             # paper: turn left
    "being_overtaken": (Encounter.BEING_OVERTAKEN, Role.GIVE_WAY, Side.ANY),
    "no_risk": (Encounter.NO_RISK, Role.NONE, Side.ANY),
}


def assess(name, own_course, profile):
    n, e, rel_course, vt, vo = SCENES[name]
    n, e = rotate(own_course, n, e)
    own = OwnShip(100.0, -50.0, own_course % (2 * math.pi), vo)
    tgt = Target("t", 100.0 + n, -50.0 + e, (own_course + rel_course) % (2 * math.pi), vt)
    p = build_problem(own, [tgt], DecisionSettings(profile=profile))
    return ENCOUNTERS[p.enc[0]], ROLES[p.role[0]], SIDES[int(p.side[0])], p


@pytest.mark.parametrize("own_course_deg", [0.0, 37.0, 90.0, 200.0, 359.0])
@pytest.mark.parametrize("name", sorted(SCENES))
def test_colregs_profile(name, own_course_deg):
    enc, role, side, _ = assess(name, D(own_course_deg), "colregs")
    assert (enc, role, side) == COLREGS[name]


@pytest.mark.parametrize("own_course_deg", [0.0, 123.0, 271.0])
@pytest.mark.parametrize("name", sorted(SCENES))
def test_paper_profile(name, own_course_deg):
    enc, role, side, _ = assess(name, D(own_course_deg), "paper")
    assert (enc, role, side) == PAPER[name]


def test_paper_course_difference_is_anticlockwise():
    # own north, target from starboard heading west: paper difference beta - alpha = 90 deg
    # (starboard crossing sector [45, 165]); a compass difference would have said 270 deg
    enc, _, _, p = assess("starboard_crossing", 0.0, "paper")
    assert enc is Encounter.CROSSING_GIVE_WAY
    assert p.turn[0] == 1                     # turn right


def test_paper_port_crossing_turns_left():
    _, _, _, p = assess("port_crossing", 0.0, "paper")
    assert p.turn[0] == -1 and p.actor[0]


def test_in_extremis_stand_on():
    # port crossing, 30 s to collision: the stand-on vessel must act (Rule 17(a)(ii)/(b)) and not turn to port
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    tgt = Target("t", 150.0, -150.0, D(90), 5.0)
    p = build_problem(own, [tgt], DecisionSettings())
    assert ENCOUNTERS[p.enc[0]] is Encounter.CROSSING_STAND_ON
    assert ROLES[p.role[0]] is Role.IN_EXTREMIS
    assert p.turn[0] == 1 and p.actor[0]


@pytest.mark.parametrize("east_m, turn", [(5.0, -1), (-5.0, 1), (0.0, 0)])
def test_being_overtaken_in_extremis_turns_away_from_her_passing_side(east_m, turn):
    """No Rule 17(c) for a vessel overtaking the own ship, but acting in extremis the own ship does not
    turn across her track: she passes 5 m to starboard -> no starboard turn (-1); to port -> no port
    turn (+1); dead astern -> no restriction."""
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    tgt = Target("t", -60.0, east_m, 0.0, 8.0)       # 20 s astern, closing at 3 m/s
    p = build_problem(own, [tgt], DecisionSettings())
    assert ENCOUNTERS[p.enc[0]] is Encounter.BEING_OVERTAKEN
    assert ROLES[p.role[0]] is Role.IN_EXTREMIS and p.turn[0] == turn


def test_risk_gate_thresholds():
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    # head-on passing 150 m abeam: DCPA above the 100 m gate -> no risk
    p = build_problem(own, [Target("t", 1000.0, 150.0, math.pi, 5.0)], DecisionSettings())
    assert not p.risk[0] and ENCOUNTERS[p.enc[0]] is Encounter.NO_RISK
    # collision course but TCPA 500 s > 300 s gate and beyond the horizon -> no risk yet
    p = build_problem(own, [Target("t", 5000.0, 0.0, math.pi, 5.0)], DecisionSettings())
    assert not p.risk[0]
    # opening (TCPA < 0) -> no risk
    p = build_problem(own, [Target("t", -500.0, 0.0, math.pi, 5.0)], DecisionSettings())
    assert not p.risk[0]


def test_several_targets_classified_independently():
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    ts = [Target(k, 0.0 + SCENES[k][0], SCENES[k][1], SCENES[k][2], SCENES[k][3]) for k in SCENES]
    p = build_problem(own, ts, DecisionSettings())
    got = [ENCOUNTERS[i] for i in p.enc]
    assert got == [COLREGS[k][0] for k in SCENES]
    assert np.sum(p.actor) == 4   # head-on x2, starboard crossing, overtaking


def test_rule_13d_overtaking_hint_keeps_the_overtaking_classification():
    """Rule 13(d): a vessel drawn up abeam of the one she overtakes is still overtaking (not a give-way
    crossing vessel) until finally past and clear; decide() honours the caller's memory of it."""
    import math

    from service.decision import Action, DecisionSettings, Encounter, OwnShip, Target, decide

    s = DecisionSettings(safety_radius_m=60.0)
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    # slow target 20 m ahead and 60 m to starboard, same course: the own ship now bears 251 deg from
    # the target's bow, just forward of the overtaking sector, so the geometry alone says "crossing"
    tgt = Target("mmsi:1", 20.0, 60.0, 0.0, 2.0, 25.0, 7.0)
    plain = decide(own, [tgt], s)
    hinted = decide(own, [Target("mmsi:1", 20.0, 60.0, 0.0, 2.0, 25.0, 7.0,
                                 encounter_hint=Encounter.OVERTAKING)], s)
    assert plain.assessments[0].encounter is Encounter.CROSSING_GIVE_WAY
    assert hinted.assessments[0].encounter is Encounter.OVERTAKING
    # overtaking: keep clear on either side; the cheap answer is a small alteration away, not to drop
    # back to the target's speed as a give-way crossing vessel passing astern would
    assert hinted.action in (Action.AVOID, Action.KEEP)
    assert hinted.speed_mps > 4.0
    assert plain.speed_mps < hinted.speed_mps or plain.delta_course_rad > 0
    # the hint is only memory: a target that is no risk stays no risk
    far = decide(own, [Target("mmsi:2", -2000.0, 0.0, 0.0, 2.0, encounter_hint=Encounter.OVERTAKING)], s)
    assert far.assessments[0].encounter is Encounter.NO_RISK
    assert math.isfinite(hinted.cost)
