"""Rule 15 (avoid crossing ahead of a vessel crossing from starboard) for the way back to the mission
and for the vessels that are not a risk now: ``service.decision.rule15`` and
``colregs.crossing_ahead_forbidden`` against oracles written from the rule's words.

The oracle of "the own ship crosses ahead of her at close quarters" is numerical and independent of
the module's closed form: both tracks sampled every 0.05 s for the TCPA gate (300 s), the closest
approach and which side of the own ship she lies on there, read off the samples.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.decision import colregs as col
from service.decision.decide import build_problem
from service.decision.problem import ROWS
from service.decision.rule15 import bow_crossing_holds, crosses_ahead
from service.decision.types import DecisionSettings, OwnShip, Target

S = DecisionSettings()                                   # R 50 m: close quarters 3 R = 150 m, 165 m with the margin
LIMIT_M = 3.0 * S.safety_radius_m * 1.1
D = math.radians


def _oracle(own: OwnShip, t: Target) -> bool:
    """From the rule: she is under way, on the own starboard side forward of 22.5 deg abaft the beam,
    on a course crossing the own one from starboard to port (the paper's Fig 5 crossing sector, 45-165
    deg between the courses, and converging on to within 5 deg of parallel; nearer reciprocal she is
    meeting the own ship: Rule 14), the own ship not overtaking her (Rule 13), and the own
    ship, sailing on, passes her closest point with her on the own starboard side (it crossed ahead of
    her) nearer than close quarters, within the TCPA gate and before it."""
    if t.speed_mps < 0.25:
        return False
    brg = math.degrees(math.atan2(t.east_m - own.east_m, t.north_m - own.north_m) - own.course_rad) % 360.0
    if not brg <= 112.5:
        return False
    dc = math.degrees(t.course_rad - own.course_rad) % 360.0
    if not 195.0 < dc < 355.0:                     # crossing it towards its port side, not meeting (Rule 14), not parallel
        return False
    aspect = (math.degrees(math.atan2(own.east_m - t.east_m, own.north_m - t.north_m) - t.course_rad)) % 360.0
    if 112.5 < aspect < 247.5:                     # the own ship comes up from abaft her beam: overtaking (Rule 13)
        return False
    ts = np.arange(0.0, S.tcpa_threshold_s + 1e-9, 0.05)
    on = own.north_m + own.speed_mps * math.cos(own.course_rad) * ts
    oe = own.east_m + own.speed_mps * math.sin(own.course_rad) * ts
    tn = t.north_m + t.speed_mps * math.cos(t.course_rad) * ts
    te = t.east_m + t.speed_mps * math.sin(t.course_rad) * ts
    d = np.hypot(tn - on, te - oe)
    k = int(np.argmin(d))
    if k == 0 or k == ts.size - 1:                 # past her CPA already, or beyond the gate
        return False
    starboard = -(tn[k] - on[k]) * math.sin(own.course_rad) + (te[k] - oe[k]) * math.cos(own.course_rad)
    return bool(d[k] < LIMIT_M and starboard > 0.0)


OWN = OwnShip(0.0, 0.0, 0.0, 5.0)


def test_crossing_ahead_of_a_vessel_converging_from_the_starboard_beam():
    """Session 17 (campaign random-0-0309, -0834): she is abeam to starboard, slower, on a course 20 deg
    to port of the own: the own ship draws ahead and crosses her course line 412 m on, 64 s before her;
    CPA 136 m with her on the own starboard side - ahead of her bow at close quarters."""
    t = Target("conv", 0.0, 150.0, D(340.0), 3.0)
    assert _oracle(OWN, t) and crosses_ahead(OWN, t, S)


def test_crossing_ahead_of_a_vessel_from_starboard_and_passing_astern_of_her():
    ahead = Target("a", 600.0, 300.0, D(270.0), 2.0)     # we reach her line first: CPA 55.7 m, she to starboard
    astern = Target("b", 300.0, 200.0, D(270.0), 5.0)    # she crosses first: CPA 70.7 m, she to port
    assert _oracle(OWN, ahead) and crosses_ahead(OWN, ahead, S)
    assert not _oracle(OWN, astern) and not crosses_ahead(OWN, astern, S)


@pytest.mark.parametrize("t, why", [
    (Target("far", 600.0, 430.0, D(270.0), 2.0), "CPA beyond close quarters (176 m)"),
    (Target("away", 600.0, 30.0, D(90.0), 2.0), "heading away to starboard"),
    (Target("port", 600.0, -300.0, D(90.0), 2.0), "crossing from port"),
    (Target("still", 600.0, 300.0, D(270.0), 0.24), "not under way (Rule 3(i))"),
    (Target("same", 400.0, 100.0, D(330.0), 2.0), "converging at 30 deg from ahead: the own ship overtaking her"),
    (Target("par", 0.0, 150.0, D(356.0), 3.0), "within 5 deg of parallel: not crossing"),
    (Target("far2", 0.0, 200.0, D(340.0), 3.0), "converging from the beam, CPA beyond close quarters (181 m)"),
    (Target("past", -100.0, 60.0, D(270.0), 2.0), "abaft the beam, past her CPA"),
    (Target("meet", 900.0, 120.0, D(190.0), 3.0), "meeting, 10 deg from reciprocal: Rule 14's"),
])
def test_no_crossing_ahead(t, why):
    assert not _oracle(OWN, t), why
    assert not crosses_ahead(OWN, t, S), why


def test_against_the_oracle_in_any_frame():
    """3,000 random encounters in random frames (own course and position): the module agrees with the
    sampled oracle except within 1 m of the close-quarters line or 0.2 s of her CPA now (the
    sampling's resolution)."""
    rng = np.random.default_rng(15)
    n_true = checked = 0
    for _ in range(3000):
        c = rng.uniform(0.0, 2.0 * math.pi)
        own = OwnShip(rng.uniform(-1e3, 1e3), rng.uniform(-1e3, 1e3), c, rng.uniform(1.0, 6.0))
        r, b = rng.uniform(100.0, 1500.0), c + rng.uniform(-math.pi, math.pi)
        t = Target("t", own.north_m + r * math.cos(b), own.east_m + r * math.sin(b),
                   c + rng.uniform(-math.pi, math.pi), rng.choice([0.1, rng.uniform(0.5, 8.0)]))
        from service.decision.rule17c import _cpa
        d, tc = _cpa(own, t)
        if abs(d - LIMIT_M) < 1.0 or abs(tc) < 0.2 or abs(tc - S.tcpa_threshold_s) < 0.2:
            continue
        want = _oracle(own, t)
        assert crosses_ahead(own, t, S) == want, (own, t)
        n_true += want
        checked += 1
    assert checked > 2800 and n_true >= 20          # the cases that matter are in the sample


def test_the_way_back_holds_the_avoidance_only_when_it_clears_and_passes_astern():
    """The mission course 000 crosses ahead of ``x`` (CPA 55.7 m); the avoidance 040 passes astern of her
    305 m off: hold it.  Not when the mission course passes astern, nor when the course held crosses
    ahead too, nor when it leads into another vessel's safety radius."""
    x = Target("x", 600.0, 300.0, D(270.0), 2.0)
    held = OwnShip(0.0, 0.0, D(40.0), 5.0)
    assert crosses_ahead(OWN, x, S) and not crosses_ahead(held, x, S)
    assert bow_crossing_holds(OWN, held, [x], S)
    assert not bow_crossing_holds(OWN, held, [], S)
    astern = Target("b", 300.0, 200.0, D(270.0), 5.0)
    assert not bow_crossing_holds(OWN, held, [astern], S)                # the way back passes astern
    stbd = OwnShip(0.0, 0.0, D(4.0), 5.0)
    assert crosses_ahead(stbd, x, S) and not bow_crossing_holds(OWN, stbd, [x], S)
    head_on = Target("h", 400.0 * math.cos(D(40.0)), 400.0 * math.sin(D(40.0)), D(220.0), 3.0)
    assert not bow_crossing_holds(OWN, held, [x, head_on], S)            # the held course meets her
    assert bow_crossing_holds(OWN, held, [x, Target("h2", -900.0, -900.0, D(180.0), 3.0)], S)


def test_the_way_back_holds_an_avoidance_that_grazes_a_safety_region_as_a_committed_one_is_held():
    """Session 20 (random-0-0860: the avoidance course grazed a vessel's ellipse by 0.4 %, the hold was
    refused and the way back crossed 147 m ahead of another): the held course is a committed manoeuvre
    held on, judged in the same band (``decide.HOLD_TOLERANCE``: a clearance within 1 % of the safety
    radius).  A vessel lying stopped 400 m ahead on the held course, 49.8 m to its side (0.4 % inside
    the 50 m radius): held; 49.0 m (2 % inside): not."""
    x = Target("x", 600.0, 300.0, D(270.0), 2.0)
    held = OwnShip(0.0, 0.0, D(40.0), 5.0)
    c = D(40.0)

    def lying(off_m):
        return Target("g", 400.0 * math.cos(c) - off_m * math.sin(c), 400.0 * math.sin(c) + off_m * math.cos(c),
                      0.0, 0.0)

    R = S.safety_radius_m
    assert bow_crossing_holds(OWN, held, [x, lying(1.2 * R)], S)          # well clear
    assert bow_crossing_holds(OWN, held, [x, lying(0.996 * R)], S)        # 0.4 % inside
    assert not bow_crossing_holds(OWN, held, [x, lying(0.98 * R)], S)     # 2 % inside
    assert not bow_crossing_holds(OWN, held, [x, lying(0.5 * R)], S)


# -- colregs.crossing_ahead_forbidden and the fitness's side gate ------------------------------------

def test_which_vessels_no_manoeuvre_may_pass_ahead_of():
    """Not a risk now, under way, on the starboard side, not being overtaken by the own ship, crossing
    to port: Side.PORT (enforced, as for a risk vessel, within the risk gate).  A risk vessel keeps her
    own side; the paper profile has none for a vessel that is not a risk."""
    ts = [Target("x", 1000.0, 700.0, D(250.0), 3.0),      # crossing from starboard, CPA far: no risk
          Target("away", 1000.0, 700.0, D(70.0), 3.0),    # the same place, heading to starboard
          Target("port", 1000.0, -700.0, D(110.0), 3.0),  # crossing from port
          Target("slow", 300.0, 60.0, D(20.0), 1.0),      # ahead, slower, nearly the same course: overtaken
          Target("hd", 1500.0, 30.0, D(180.0), 5.0),      # head-on: a risk, give-way
          Target("still", 1000.0, 700.0, D(250.0), 0.2),  # not under way
          Target("meet", 1500.0, 400.0, D(190.0), 3.0),   # meeting, no risk: Rule 14's, not crossing
          Target("x2", 1000.0, 900.0, D(310.0), 3.0)]     # crossing at 50 deg from starboard, TCPA 349 s: barred
    p = build_problem(OWN, ts, S)
    assert p.risk.tolist() == [False, False, False, True, True, False, False, False]
    a = p.arrays
    assert a.side.tolist() == [-1, 0, 0, 0, -1, 0, 0, -1]
    assert p.n_crossing_ahead == 2 and p.matrix[ROWS["side"]].tolist() == a.side.tolist()
    paper = build_problem(OWN, ts, DecisionSettings(profile="paper"))
    assert paper.arrays.side[0] == 0 and paper.arrays.side[7] == 0 and paper.n_crossing_ahead == 0


def test_an_alteration_for_one_vessel_does_not_cross_ahead_of_another():
    """Head-on with ``h``; ``x`` crosses from starboard outside the risk gate (CPA 139 m).  The smallest
    alteration for ``h`` alone (7 deg to starboard) would take the own ship 80 m ahead of ``x``'s bow -
    a risk crossing ahead of her: with her there, decide() passes astern of her (oracle: the sampled
    tracks, which side she is on at the closest approach)."""
    from service.decision.decide import decide
    from service.decision.rule17c import _cpa
    from service.decision.types import Action
    h = Target("h", 1200.0, 20.0, D(180.0), 5.0)
    x = Target("x", 500.0, 350.0, D(270.0), 2.0)
    p = build_problem(OWN, [h, x], S)
    assert p.risk.tolist() == [True, False]
    alone = decide(OWN, [h], S)
    naive = OwnShip(0.0, 0.0, alone.course_rad, alone.speed_mps)
    assert alone.action is Action.AVOID and _oracle(naive, x) and _cpa(naive, x)[0] < S.dcpa_threshold_m
    d = decide(OWN, [h, x], S)
    assert d.action is Action.AVOID and d.feasible
    after = OwnShip(0.0, 0.0, d.course_rad, d.speed_mps)
    assert not _oracle(after, x) and d.delta_course_rad > alone.delta_course_rad


def test_no_manoeuvre_is_made_infeasible_by_the_vessels_that_are_not_a_risk():
    """Rule 15's "if the circumstances of the case admit": head-on with ``h``, with ``x`` crossing from
    starboard 320 m off, outside the risk gate; at most 45 deg of alteration and 4-5 m/s, every
    manoeuvre for ``h`` (to starboard, Rule 14) passes ahead of ``x`` within the gate.  decide() then
    decides without that bar - an AVOID, not the least-bad EMERGENCY it would otherwise be."""
    from service.decision.decide import decide
    from service.decision.types import Action
    s = DecisionSettings(max_course_change_rad=D(45.0), min_speed_mps=4.0, max_speed_mps=5.0)
    ts = [Target("h", 900.0, 0.0, D(180.0), 5.0), Target("x", 250.0, 250.0, D(240.0), 4.0)]
    barred = build_problem(OWN, ts, s)
    assert barred.risk.tolist() == [True, False]
    d = decide(OWN, ts, s)
    assert d.extra.get("crossing_ahead_relaxed") is True
    assert d.action is Action.AVOID and d.feasible and d.delta_course_rad > 0.0
    x = np.array([[d.delta_speed_mps, d.delta_course_rad]])
    assert barred.fitness.violation(x)[0] > 0.0 and barred.n_crossing_ahead == 1     # it crosses her bow
    free = build_problem(OWN, ts, s)
    free.crossing_ahead_rule = False
    assert free.fitness.violation(x)[0] <= 0.0 and free.n_crossing_ahead == 0


def test_crosses_ahead_at_its_edges():
    """The rule's edges, exactly (mutation round, session 16): relative velocity (-5, -1) m/s (the own
    ship north at 5 m/s, she west at 1 m/s), so TCPA and the offset at the CPA come out exact."""
    w = lambda n, e, v=1.0: Target("e", n, e, D(270.0), v)           # noqa: E731
    assert crosses_ahead(OWN, w(1498.0, 310.0), S)          # TCPA exactly 300 s (the gate): counts
    assert crosses_ahead(OWN, w(2.0, 3.0), S)               # TCPA 0.5 s, 2.5 m to starboard: counts
    assert crosses_ahead(OWN, w(497.4, 100.0), S)           # 0.5 m to starboard at the CPA: ahead of her
    assert not crosses_ahead(OWN, w(500.0, 100.0), S)       # on the own track at the CPA: not ahead
    assert crosses_ahead(OWN, Target("slow", 600.0, 60.0, D(270.0), 0.25), S)   # 0.25 m/s: under way
    assert not crosses_ahead(OWN, Target("slow", 600.0, 60.0, D(270.0), 0.2499), S)


def test_the_bar_in_any_frame_and_at_its_edges():
    """``crossing_to_port`` from the own course, whatever it is (mutation round: every earlier test
    sailed 000); ``crossing_ahead_forbidden`` for one target, at 0.25 m/s exactly, and never for a
    vessel that is a risk (she has her own side)."""
    for c in (0.0, 1.0, 3.5, 6.0):
        assert col.crossing_to_port(c, [c + D(200.0), c + D(310.0), c + D(190.0), c + D(320.0), c + D(90.0),
                                        c + D(354.0), c + D(356.0), c + D(5.0)]).tolist() \
            == [True, True, False, True, False, True, False, False]
        f = col.crossing_ahead_forbidden
        assert f(S, c, [c + D(300.0), c + D(300.0), c + D(90.0)], np.array([D(30.0)] * 3), np.array([D(300.0)] * 3),
                 np.array([3.0] * 3), np.array([False] * 3)).tolist() == [True, True, False]   # her course, from the own
    one = col.crossing_ahead_forbidden(S, 0.0, [D(300.0)], np.array([D(30.0)]), np.array([D(300.0)]), np.array([0.25]),
                                       np.array([False]))
    assert one.tolist() == [True]
    assert col.crossing_ahead_forbidden(S, 0.0, [D(300.0)], np.array([D(30.0)]), np.array([D(300.0)]),
                                        np.array([0.2499]), np.array([False])).tolist() == [False]
    assert col.crossing_ahead_forbidden(S, 0.0, [D(300.0)] * 2, np.array([D(30.0)] * 2), np.array([D(300.0)] * 2),
                                        np.array([3.0] * 2), np.array([True, False])).tolist() == [False, True]
    ts = [Target("risk", 500.0, 400.0, D(270.0), 5.0),      # crossing from starboard, a risk: give-way
          Target("x", 1000.0, 900.0, D(310.0), 3.0)]        # the same, not a risk (TCPA 349 s)
    p = build_problem(OwnShip(0.0, 0.0, 0.0, 5.0), ts, S)
    assert p.risk.tolist() == [True, False] and p.arrays.side.tolist() == [-1, -1] and p.n_crossing_ahead == 1


def test_the_bar_is_for_crossing_vessels_the_own_ship_is_not_overtaking_and_colregs_only():
    """A vessel nearly dead ahead on a course 46 deg to port of the own (in the crossing sector) with
    the own ship 46 deg abaft her beam (aspect 226 deg) is being overtaken by the own ship (Rule 13):
    not barred.  The paper profile bars nothing; no targets, no mask."""
    f = col.crossing_ahead_forbidden
    args = (0.0, [D(314.0)] * 2, np.array([D(5.0), D(5.0)]), np.array([D(226.0), D(300.0)]), np.array([3.0, 3.0]),
            np.array([False, False]))
    assert f(S, *args).tolist() == [False, True]
    assert f(DecisionSettings(profile="paper"), *args).tolist() == [False, False]
    assert f(S, 0.0, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool)).shape == (0,)


def test_the_bar_at_the_beam_and_overtaking_edges_exactly():
    """The sector edges exactly (mutation round, session 18): a vessel at exactly the abaft-beam
    bearing (112.5 deg) is on the starboard side (Rule 15's sector, closed); the own ship is
    overtaking her only with her aspect strictly within (112.5, 247.5) deg (Rule 13: "more than 22.5
    degrees abaft her beam"), so at either edge she is crossing and barred.  The paper profile's mask
    is boolean (a caller indexes with it)."""
    f = col.crossing_ahead_forbidden
    beam = S.abaft_beam_rad
    one = lambda rb, asp: f(S, 0.0, [D(300.0)], np.array([rb]), np.array([asp]), np.array([3.0]),   # noqa: E731
                            np.array([False])).tolist()
    assert one(beam, D(300.0)) == [True] and one(np.nextafter(beam, 4.0), D(300.0)) == [False]
    assert one(D(30.0), beam) == [True] and one(D(30.0), np.nextafter(beam, 4.0)) == [False]
    assert one(D(30.0), 2.0 * np.pi - beam) == [True]
    assert one(D(30.0), np.nextafter(2.0 * np.pi - beam, 0.0)) == [False]
    paper = f(DecisionSettings(profile="paper"), 0.0, [D(300.0)], np.array([D(30.0)]), np.array([D(300.0)]),
              np.array([3.0]), np.array([False]))
    assert paper.dtype == bool and paper.tolist() == [False]


def test_crosses_ahead_not_of_a_vessel_the_own_ship_is_overtaking():
    """Rule 13 (session 17; mutation round, session 18): she is 19 deg on the starboard bow, on a course
    30 deg to port of the own (crossing to port), 2 m/s against 5; the own ship comes up with her from
    229 deg on her bow (more than 22.5 deg abaft her beam): overtaking, not crossing - though the own
    ship passes 8 m ahead of her 62 s on."""
    from service.decision.rule17c import _cpa
    o = Target("o", 200.0, 70.0, D(330.0), 2.0)
    dcpa, tcpa = _cpa(OWN, o)
    assert dcpa < 20.0 and 60.0 < tcpa < 64.0 and col.crossing_to_port(0.0, [o.course_rad]).tolist() == [True]
    assert not crosses_ahead(OWN, o, S)
    crossing = Target("c", 200.0, 70.0, D(250.0), 2.0)    # 110 deg to port: her aspect 309 deg, crossing
    assert crosses_ahead(OWN, crossing, S)


def test_the_crossing_sector_is_open_at_both_ends():
    """``crossing_to_port``: her course strictly within (195, 355) deg of the own (mutation round,
    session 18): at 195 deg exactly she is nearer meeting, at 355 deg exactly nearly parallel."""
    lo, hi = col.CROSSING_TO_PORT_RAD
    assert col.crossing_to_port(0.0, [lo, hi]).tolist() == [False, False]
    assert col.crossing_to_port(0.0, [np.nextafter(lo, 7.0), np.nextafter(hi, 0.0)]).tolist() == [True, True]
