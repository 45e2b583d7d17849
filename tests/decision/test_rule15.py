"""Rule 15 for vessels crossing from starboard outside the risk gate (service.decision.rule15) and
Rule 17(c) for the way back to the leg (service.decision.rule17c).

The crossing-ahead test is checked against an independent oracle: both vessels stepped at 0.5 s and
the evaluator's own definition (campaign.motion.bow_crossing_range_m: the own ship crossing her course
line ahead of her) applied to the sampled tracks; the decisions on the geometry of campaign
random-0-0092 (the in-extremis speed cut that crossed a second vessel's bow 178 m off) and trafficgen
48 (the port return 9 s before a crossing vessel's CPA, passed 199.45 m off)."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from campaign.motion import bow_crossing_range_m
from service.decision import Action, DecisionSettings, OwnShip, Target, decide
from service.decision.decide import build_problem
from service.decision.memory import EncounterMemory, Manoeuvre
from service.decision.rule15 import (CLOSE_QUARTERS_R, NEW_MARGIN_FRAC, crosses_bow, crossing_from_starboard,
                                     rule15_ok)
from service.decision.rule17c import port_return_waits

D = math.radians
S = DecisionSettings(rule8_min_course_change_rad=D(33.0), safety_radius_m=60.0)


def _oracle(own: OwnShip, x, t: Target, s: DecisionSettings, margin_frac: float = 0.0) -> bool:
    """Both vessels stepped at constant velocity (the own ship on the manoeuvre ``x``) over the TCPA
    gate; crossed ahead (the evaluator's definition on the sampled tracks) and closest < 4 R."""
    ts = np.arange(0.0, s.tcpa_threshold_s + 1e-9, 0.5)
    c, v = own.course_rad + x[1], max(0.0, own.speed_mps + x[0])
    gt = SimpleNamespace(north_m=own.north_m + v * math.cos(c) * ts, east_m=own.east_m + v * math.sin(c) * ts)
    tg = SimpleNamespace(north_m=t.north_m + t.speed_mps * math.cos(t.course_rad) * ts,
                         east_m=t.east_m + t.speed_mps * math.sin(t.course_rad) * ts,
                         course_rad=np.full(ts.size, t.course_rad))
    close = np.min(np.hypot(gt.north_m - tg.north_m, gt.east_m - tg.east_m)) < \
        CLOSE_QUARTERS_R * s.safety_radius_m * (1.0 + margin_frac)
    return bow_crossing_range_m(gt, tg) is not None and bool(close)


def test_crossing_ahead_matches_the_stepped_oracle():
    rng = np.random.default_rng(15)
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    n_ahead = 0
    for _ in range(300):
        b, r = rng.uniform(0.0, 2 * math.pi), rng.uniform(150.0, 1500.0)
        t = Target("t", r * math.cos(b), r * math.sin(b), rng.uniform(0.0, 2 * math.pi), rng.uniform(0.5, 7.0))
        p = build_problem(own, [t], S)
        X = np.column_stack([rng.uniform(-3.0, 1.0, 8), rng.uniform(-D(90), D(90), 8)])
        got = crosses_bow(p, X, np.ones(1, dtype=bool))
        for k in range(X.shape[0]):
            want = _oracle(own, X[k], t, S)
            if got[k] != want:
                # only at the sampling's edge: the crossing or the closest approach within a step of the limit
                dmin = _min_dist(own, X[k], t, S)
                assert abs(dmin - CLOSE_QUARTERS_R * S.safety_radius_m) < 3.0 or _grazes(own, X[k], t, S), \
                    (t, X[k], got[k], want)
            n_ahead += bool(want)
    assert n_ahead > 100        # the sample exercises both answers


def _min_dist(own, x, t, s):
    ts = np.arange(0.0, s.tcpa_threshold_s + 1e-9, 0.05)
    c, v = own.course_rad + x[1], max(0.0, own.speed_mps + x[0])
    dn = own.north_m + v * math.cos(c) * ts - t.north_m - t.speed_mps * math.cos(t.course_rad) * ts
    de = own.east_m + v * math.sin(c) * ts - t.east_m - t.speed_mps * math.sin(t.course_rad) * ts
    return float(np.min(np.hypot(dn, de)))


def _grazes(own, x, t, s):
    """The crossing of her course line at the horizon's end, or (nearly) at her bow itself."""
    c, v = own.course_rad + x[1], max(0.0, own.speed_mps + x[0])
    un, ue = v * math.cos(c), v * math.sin(c)
    cn, ce = math.cos(t.course_rad), math.sin(t.course_rad)
    rn, re = own.north_m - t.north_m, own.east_m - t.east_m
    lat, ulat = -rn * ce + re * cn, -un * ce + ue * cn
    if abs(ulat) < 1e-9:
        return True
    tx = -lat / ulat
    lon = rn * cn + re * ce + (un * cn + ue * ce - t.speed_mps) * tx
    return abs(tx - s.tcpa_threshold_s) < 1.0 or abs(lon) < 5.0 or abs(tx) < 1.0


def test_only_vessels_crossing_from_starboard_count_risk_or_not():
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    far = Target("far", 600.0, 900.0, D(270.0), 4.0)         # from starboard, DCPA far outside the gate
    port = Target("port", 600.0, -900.0, D(90.0), 4.0)       # from port
    ovt = Target("ovt", 300.0, 20.0, 0.0, 2.0)               # overtaken, ahead
    head = Target("head", 1500.0, 30.0, D(180.0), 5.0)       # head-on
    stop = Target("stop", 400.0, 400.0, D(270.0), 0.1)       # not under way
    p = build_problem(own, [far, port, ovt, head, stop], S)
    assert not p.risk[0]
    assert crossing_from_starboard(p).tolist() == [True, False, False, False, False]


# campaign random-0-0092 at t = 112 s: the stand-on vessel in extremis for a vessel from port (tg0), with a
# vessel crossing from starboard (tg1) 660 m off, DCPA 286 m: not a risk.  A speed cut of 2 m/s (the
# Eq 23 choice) brought the own ship across tg1's bow, closest 178 m (4 R = 200 m in the evaluator's radius).
OWN_92 = OwnShip(0.0, 0.0, D(217.0), 5.0)
TG0_92 = Target("tg0", -385.9, 18.4, D(308.84), 3.92, length_m=5.3, beam_m=1.8)
TG1_92 = Target("tg1", 108.4, -649.3, D(140.49), 3.25, length_m=65.6, beam_m=10.9)


def test_in_extremis_action_does_not_cross_the_bow_of_a_vessel_from_starboard():
    d = decide(OWN_92, [TG0_92, TG1_92], S, memory=EncounterMemory(), now_s=112.0)
    assert d.action is Action.AVOID and d.feasible
    x = (d.delta_speed_mps, d.delta_course_rad)
    assert not _oracle(OWN_92, x, TG1_92, S, NEW_MARGIN_FRAC)
    assert d.delta_course_rad >= 0.0                                    # Rule 17(c): no port turn for tg0
    assert d.extra["rule15"] == "alternative"
    # the rule is what changed it: without tg1 the same decision crosses where tg1 is
    alone = decide(OWN_92, [TG0_92], S, memory=EncounterMemory(), now_s=112.0)
    assert _oracle(OWN_92, (alone.delta_speed_mps, alone.delta_course_rad), TG1_92, S)
    # and tg1 is no risk to be held: she is not in the encounter memory
    assert "tg1" not in {m.target_id for m in d.memory.targets}


def test_a_committed_manoeuvre_is_not_held_across_such_a_bow():
    """Rule 15 / Rule 8: a held manoeuvre that has come to cross the bow of a vessel from starboard at
    close quarters (she altered: random-0-0009) is enlarged on its own side or re-planned, not held."""
    d = decide(OWN_92, [TG0_92, TG1_92], S, memory=EncounterMemory(), now_s=112.0)
    assert d.extra["rule15_crossing_ahead_x"] == (-2.0, 0.0)              # what Eq 23 chose
    # committed to that 2 m/s speed cut (clear of every safety region, but across tg1's bow)
    mem = dataclasses.replace(d.memory, manoeuvre=Manoeuvre(D(217.0), 3.0, 0, 112.0))
    p = build_problem(OWN_92, [TG0_92, TG1_92], S, mem, 112.2)
    assert not rule15_ok(p, np.array([-2.0, 0.0]), 0.0)
    d2 = decide(OWN_92, [TG0_92, TG1_92], S, memory=mem, now_s=112.2)
    assert d2.extra["commitment"] != "held"
    assert not _oracle(OWN_92, (d2.delta_speed_mps, d2.delta_course_rad), TG1_92, S)
    assert d2.delta_speed_mps < -2.0 and d2.delta_course_rad == 0.0       # enlarged on its own side
    # with no such vessel the same commitment is held
    d3 = decide(OWN_92, [TG0_92], S, memory=mem, now_s=112.2)
    assert d3.extra["commitment"] == "held"


def test_no_change_without_a_vessel_crossing_from_starboard():
    d = decide(OWN_92, [TG0_92], S, memory=EncounterMemory(), now_s=112.0)
    assert "rule15" not in d.extra


# trafficgen 48 at t = 304 s: on the parallel leg (000) 386 m to starboard of the leg, the return straight
# for the waypoint is 319 deg; a vessel crossing from port (083, 4.45 m/s) 204 m off on the port
# quarter, at her CPA for the mission course but still closing for the return.
OWN_48 = OwnShip(0.0, 0.0, 0.0, 5.0)
TG_48 = Target("tg0", -151.0, -135.0, D(82.74), 4.45)


def _back(own, deg):
    return dataclasses.replace(own, course_rad=D(deg) % (2 * math.pi))


def test_the_port_return_waits_for_a_vessel_crossing_from_port_before_her_cpa():
    assert port_return_waits(OWN_48, _back(OWN_48, 319.0), [TG_48], S)
    # a starboard return, or one within 5 deg of the mission course, is no port turn
    assert not port_return_waits(OWN_48, _back(OWN_48, 40.0), [TG_48], S)
    assert not port_return_waits(OWN_48, _back(OWN_48, 357.0), [TG_48], S)
    # past her CPA for both courses (she has drawn away astern): the return goes ahead
    later = dataclasses.replace(TG_48, north_m=TG_48.north_m - 5.0 * 60.0 + 4.45 * math.cos(D(82.74)) * 60.0,
                                east_m=TG_48.east_m + 4.45 * math.sin(D(82.74)) * 60.0)
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [later], S)
    # on a near-parallel course (overtaking / overtaken, not crossing), or not under way: no wait
    par = dataclasses.replace(TG_48, course_rad=D(340.0))
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [par], S)
    from service.decision.rule17c import _cpa
    stopped = Target("stopped", 200.0, -150.0, D(82.74), 0.1)         # ahead on the port bow, stopped
    assert _cpa(_back(OWN_48, 319.0), stopped)[0] < _cpa(OWN_48, stopped)[0] < 200.0
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [stopped], S)
    assert port_return_waits(OWN_48, _back(OWN_48, 319.0), [dataclasses.replace(stopped, speed_mps=1.0)], S)
    # on the starboard side: not "for a vessel on her own port side"
    mirror = Target("s", -151.0, 135.0, D(360.0 - 82.74), 4.45)
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [mirror], S)
    # ... even when the port return brings her nearer (a vessel from starboard crossing ahead to port:
    # Rule 15 and the risk gate are hers; this is no turn towards a vessel on the own port side)
    from service.decision.rule17c import _cpa
    stbd = Target("s2", 500.0, 150.0, D(260.0), 4.0)
    assert _cpa(_back(OWN_48, 319.0), stbd)[0] < _cpa(OWN_48, stbd)[0] < 200.0
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [stbd], S)


def test_the_port_return_goes_when_it_opens_her_passing_distance():
    """random-0-0080: the intercept to port passed the vessel from port farther off than the parallel
    leg would have; waiting there brought her to 159 m."""
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    # a vessel from port ahead, crossing to starboard: the parallel leg passes her bow 120 m off,
    # turning to port (towards her stern) opens it
    t = Target("p", 500.0, -300.0, D(100.0), 3.0)
    from service.decision.rule17c import _cpa
    assert _cpa(_back(own, 330.0), t)[0] > _cpa(own, t)[0]
    assert not port_return_waits(own, _back(own, 330.0), [t], S)


def test_the_close_quarters_line_decides_the_wait():
    """Far off (her DCPA on the return beyond 4 R with the margin), the return is flown."""
    far = dataclasses.replace(TG_48, north_m=TG_48.north_m * 3.0, east_m=TG_48.east_m * 3.0)
    from service.decision.rule17c import _cpa
    assert _cpa(_back(OWN_48, 319.0), far)[0] > CLOSE_QUARTERS_R * S.safety_radius_m * (1 + NEW_MARGIN_FRAC)
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [far], S)
