"""The evaluator on synthetic ground truth: each track is built by hand so the right answer is known
from the geometry (not from the code under test)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from campaign.score import (CROSSING_GIVE_WAY, CROSSING_STAND_ON, HEAD_ON, NOT_UNDER_WAY, OVERTAKING,
                            BEING_OVERTAKEN, ScoreSettings, classify, score_run)
from campaign.truth import GroundTruth, TargetTruth

DT = 0.5


def own_track(course_deg_fn, speed_fn=lambda t: 5.0, T=300.0, start=(0.0, 0.0)):
    t = np.arange(0.0, T + 1e-9, DT)
    c = np.radians([course_deg_fn(x) for x in t])
    v = np.array([speed_fn(x) for x in t])
    n = np.empty_like(t)
    e = np.empty_like(t)
    n[0], e[0] = start
    for i in range(1, len(t)):
        n[i] = n[i - 1] + v[i - 1] * math.cos(c[i - 1]) * DT
        e[i] = e[i - 1] + v[i - 1] * math.sin(c[i - 1]) * DT
    return t, n, e, c % (2 * math.pi), v


def straight_target(t, n0, e0, course_deg, speed, name="T", mmsi=200000001):
    c = math.radians(course_deg)
    return TargetTruth(name, mmsi, n0 + speed * math.cos(c) * t, e0 + speed * math.sin(c) * t,
                       np.full_like(t, c % (2 * math.pi)), np.full_like(t, speed), 30.0, 8.0)


def truth(t, n, e, c, v, targets, mode=None, waypoints=((0.0, 0.0), (1400.0, 0.0)), done=None, R=50.0):
    mode = tuple(mode) if mode is not None else ("AUTO",) * len(t)
    if done is None:
        k = np.flatnonzero(np.hypot(n - waypoints[-1][0], e - waypoints[-1][1]) <= 5.0)
        done = float(t[k[0]]) if k.size else None
    return GroundTruth("synthetic", t, n, e, c, v, mode, tuple(targets), tuple(waypoints), R, float(t[-1]),
                       t_mission_complete_s=done)


def test_clean_starboard_alteration_and_return_is_one_excursion_no_weave():
    # +35 deg for 50 s, then back across to the leg at -35 deg for 50 s, then on the leg
    fn = lambda x: 35.0 if 10 <= x < 60 else (-35.0 if 60 <= x < 110 else 0.0)   # noqa: E731
    t, n, e, c, v = own_track(fn)
    tgt = straight_target(t, 1200.0, 0.0, 180.0, 5.0)
    rs = score_run(truth(t, n, e, c, v, [tgt]))
    assert not rs.weaving and rs.excursions == 1 and rs.side_reversals == 1
    ts = rs.targets[0]
    assert ts.encounter == HEAD_ON and ts.first_side == "starboard"
    assert ts.observed_alteration_deg == pytest.approx(35.0, abs=0.5) and ts.apparent


def test_weave_is_detected():
    # the symptom of the seamanship issue: the side flips +-30 deg every 8-10 s for ~100 s
    fn = lambda x: (30.0 if int((x - 20) // 9) % 2 == 0 else -30.0) if 20 <= x < 120 else 0.0   # noqa: E731
    t, n, e, c, v = own_track(fn)
    rs = score_run(truth(t, n, e, c, v, [straight_target(t, 1200.0, 0.0, 180.0, 5.0)]))
    assert rs.weaving and rs.side_reversals >= 5
    assert "weaving" in rs.flags


def test_alteration_just_below_30_deg_is_not_readily_apparent():
    fn = lambda x: 29.6 if 10 <= x < 80 else 0.0   # noqa: E731
    t, n, e, c, v = own_track(fn)
    ts = score_run(truth(t, n, e, c, v, [straight_target(t, 1200.0, 0.0, 180.0, 5.0)])).targets[0]
    assert ts.action == "course" and ts.apparent is False
    assert ts.observed_alteration_deg == pytest.approx(29.6, abs=0.3)


def test_stand_on_held_and_port_turn_for_a_port_side_vessel():
    # target crossing from port: starts on the port bow, heading east, collision at (600, 0) at t = 120
    t, n, e, c, v = own_track(lambda x: 0.0)
    port = straight_target(t, 600.0, -600.0, 90.0, 5.0)
    held = score_run(truth(t, n, e, c, v, [port]))
    ts = held.targets[0]
    assert ts.encounter == CROSSING_STAND_ON and ts.held_until_extremis and not ts.port_turn
    assert ts.action == "none" and held.below_radius          # it held on into the collision
    # now the own ship turns 30 deg to port early (Rule 17(c) forbids it)
    t, n, e, c, v = own_track(lambda x: -30.0 if 20 <= x < 100 else 0.0)
    bad = score_run(truth(t, n, e, c, v, [port]))
    ts = bad.targets[0]
    assert ts.port_turn and ts.held_until_extremis is False and ts.first_side == "port"
    assert {"rule17c_port_turn", "stand_on_not_held"} <= set(bad.flags)


def test_stand_on_acting_in_extremis_counts_as_held():
    port = None
    # acts only 40 s before the CPA (TCPA <= 70 s): held until in extremis, to starboard
    t, n, e, c, v = own_track(lambda x: 40.0 if 80 <= x < 140 else 0.0)
    port = straight_target(t, 600.0, -600.0, 90.0, 5.0)
    ts = score_run(truth(t, n, e, c, v, [port])).targets[0]
    assert ts.held_until_extremis and ts.first_side == "starboard" and not ts.port_turn


def test_crossing_give_way_astern_versus_ahead():
    # target from starboard heading west; collision at (600, 0) at t = 120 if nobody acts
    def run(turn_deg):
        t, n, e, c, v = own_track(lambda x: turn_deg if 10 <= x < 150 else 0.0)
        return score_run(truth(t, n, e, c, v, [straight_target(t, 600.0, 600.0, 270.0, 5.0)]))
    astern = run(45.0).targets[0]
    assert astern.encounter == CROSSING_GIVE_WAY and astern.crossed_ahead is False
    assert astern.first_side == "starboard" and astern.apparent
    ahead = run(-20.0)                      # crosses the bow ~135 m off: close quarters (< 4 R)
    assert ahead.targets[0].crossed_ahead is True
    assert {"crossed_ahead", "give_way_port_turn"} <= set(ahead.flags)


def test_avoid_that_never_terminates():
    t, n, e, c, v = own_track(lambda x: 30.0 if x >= 20 else 0.0, T=400.0)
    mode = ["AUTO" if x < 20 else "GUIDED" for x in t]
    rs = score_run(truth(t, n, e, c, v, [straight_target(t, 1200.0, 0.0, 180.0, 5.0)], mode=mode))
    assert rs.never_handed_back and rs.engagements == 1 and rs.regain_s is None
    assert rs.mission_reachable and not rs.mission_completed and rs.path_ratio is None
    assert {"never_handed_back", "mission_not_completed"} <= set(rs.flags)
    assert rs.guided_s == pytest.approx(380.0, abs=1.0)


def test_hand_back_regain_and_path_ratio():
    fn = lambda x: 30.0 if 10 <= x < 40 else (-30.0 if 40 <= x < 70 else 0.0)   # noqa: E731
    t, n, e, c, v = own_track(fn)
    mode = ["GUIDED" if 10 <= x < 40 else "AUTO" for x in t]
    rs = score_run(truth(t, n, e, c, v, [straight_target(t, 1200.0, 0.0, 180.0, 5.0)], mode=mode))
    assert not rs.never_handed_back and rs.engagements == 1
    assert rs.regain_s == pytest.approx(30.0, abs=2.0)        # back on the leg 30 s after the hand-back
    assert rs.mission_completed
    # 60 s at 30 deg off: path 1400 + 60*5*(1 - cos 30) longer, about 1.03 x over 1400 m planned
    assert 1.0 < rs.path_ratio < 1.04


def test_separation_thresholds_follow_the_radius():
    t, n, e, c, v = own_track(lambda x: 0.0)
    # target passes 45 m abeam: below R = 50, above 0.8 R = 40
    rs = score_run(truth(t, n, e, c, v, [straight_target(t, 1200.0, 45.0, 180.0, 5.0)]))
    assert rs.below_radius and not rs.near_miss and not rs.collision
    assert rs.min_separation_m == pytest.approx(45.0, abs=0.5)
    s = ScoreSettings(near_miss_factor=0.95)
    assert score_run(truth(t, n, e, c, v, [straight_target(t, 1200.0, 45.0, 180.0, 5.0)]), s).near_miss


@pytest.mark.parametrize("rel_deg, tg_course_deg, tg_speed, expected", [
    (0.0, 180.0, 5.0, HEAD_ON),
    (10.0, 190.0, 5.0, HEAD_ON),
    (20.0, 200.0, 5.0, CROSSING_GIVE_WAY),       # outside the 13 deg head-on cone
    (112.0, 300.0, 5.0, CROSSING_GIVE_WAY),      # forward of 22.5 deg abaft the starboard beam
    (113.0, 0.0, 8.0, BEING_OVERTAKEN),          # abaft it and faster: overtaking us
    (300.0, 90.0, 5.0, CROSSING_STAND_ON),
    (0.0, 0.0, 2.0, OVERTAKING),                 # we are abaft her beam and faster
    (300.0, 90.0, 0.0, NOT_UNDER_WAY),           # at anchor on the port bow: no stand-on test (Rule 3(i))
    (0.0, 180.0, 0.2, NOT_UNDER_WAY),
    (300.0, 90.0, 0.3, CROSSING_STAND_ON),       # under way again above 0.5 kn
])
def test_classify_sectors(rel_deg, tg_course_deg, tg_speed, expected):
    assert classify(0.0, 5.0, math.radians(rel_deg), math.radians(tg_course_deg), tg_speed) == expected


def test_a_stand_on_vessel_acting_for_another_in_extremis_has_held_for_both():
    """Two vessels overtaking from astern (both stand-on encounters for us): the own ship holds until
    the nearer is in extremis, then turns; the farther one (TCPA still > 70 s) is held too."""
    from campaign.score import _held_for_another, TargetScore, ScoreSettings, BEING_OVERTAKEN
    import numpy as np

    class GT:
        safety_radius_m = 50.0
        t_s = np.arange(0.0, 200.0, 1.0)

    n = GT.t_s.size
    near = (np.full(n, 140.0), np.full(n, 50.0))       # in extremis (TCPA 50 s)
    far = (np.full(n, 400.0), np.full(n, 90.0))        # not yet (TCPA 90 s, range 8 R)
    mk = lambda held: TargetScore("t", 1, 100.0, 0.0, False, False, False, BEING_OVERTAKEN, True,  # noqa: E731
                                  0.0, 1.0, 100.0, 150.0, held_until_extremis=held, t_action_s=104.0)
    a, b = mk(True), mk(False)
    _held_for_another(GT, ScoreSettings(), [a, b], [near, far])
    assert b.held_until_extremis is True
    # the same action with no other vessel in extremis is not held
    c, d = mk(False), mk(False)
    _held_for_another(GT, ScoreSettings(), [c, d], [far, far])
    assert c.held_until_extremis is False and d.held_until_extremis is False
    # nor does a vessel that is not a risk excuse it
    e, f = mk(False), mk(True)
    f.risk = False
    _held_for_another(GT, ScoreSettings(), [e, f], [far, near])
    assert e.held_until_extremis is False


def test_a_port_to_port_pass_at_a_broad_crossing_angle_does_not_cross_her_bow():
    # she comes from fine on the starboard bow, 27 deg off the reciprocal (a crossing, not head-on);
    # the own ship alters 30 deg to starboard 60 s before the CPA and passes port to port ~150 m off.
    # At the CPA the own ship is a little ahead of her beam (the earlier measure counted that as
    # crossing ahead), but it never crosses her course line ahead of her: her bow is not crossed.
    tc, vt, tcpa = 207.0, 5.0, 150.0
    meet = np.array([5.0 * tcpa, 0.0])             # held, both would meet here at t = 150 s
    n0, e0 = meet - vt * tcpa * np.array([math.cos(math.radians(tc)), math.sin(math.radians(tc))])
    t, n, e, c, v = own_track(lambda x: 30.0 if x >= 90 else 0.0, T=400.0)
    tg = straight_target(t, n0, e0, tc, vt)
    rs = score_run(truth(t, n, e, c, v, [tg]))
    ts = rs.targets[0]
    assert ts.encounter == CROSSING_GIVE_WAY and ts.min_separation_m < 4 * rs.safety_radius_m
    assert ts.ahead_of_beam_at_cpa is True
    assert ts.bow_crossing_range_m is None and ts.crossed_ahead is False and ts.crossed_ahead_any is False
    assert "crossed_ahead" not in rs.flags
    # the independent check: the two course lines meet where she has already been when the own ship
    # gets there (own crosses astern of her) or not at all ahead of the own ship
    k = int(np.argmin(np.hypot(n - tg.north_m, e - tg.east_m)))
    lat = -(n - tg.north_m) * math.sin(math.radians(tc)) + (e - tg.east_m) * math.cos(math.radians(tc))
    assert np.all(lat[k:] > 0) or np.all(lat[k:] < 0)     # one side of her course line after the CPA


def test_the_bow_crossing_range_is_the_range_when_her_course_line_is_crossed_ahead_of_her():
    # target from starboard heading west at 5 m/s from (600, 600); the own ship holds 000 at 5 m/s
    # until 10 s, then 20 deg to port: it crosses the line north = 600 (her course line) ahead of her
    t, n, e, c, v = own_track(lambda x: -20.0 if 10 <= x < 150 else 0.0)
    tg = straight_target(t, 600.0, 600.0, 270.0, 5.0)
    rs = score_run(truth(t, n, e, c, v, [tg]))
    ts = rs.targets[0]
    i = int(np.flatnonzero(n >= 600.0)[0])          # first sample north of her course line
    assert e[i] < tg.east_m[i]                      # she has not got there yet: ahead of her
    assert ts.bow_crossing_range_m == pytest.approx(math.hypot(n[i] - 600.0, e[i] - tg.east_m[i]), abs=1e-6)
    assert ts.crossed_ahead is True


def test_passing_ahead_of_a_crossing_vessel_that_has_stopped_is_no_bow_crossing():
    # the crossing above, but she stops dead (speed 0, her last course kept) 3 s before the own ship
    # gets to her course line: Rule 15's "crossing ahead" needs two vessels crossing
    t, n, e, c, v = own_track(lambda x: -20.0 if 10 <= x < 150 else 0.0)
    moving = straight_target(t, 600.0, 600.0, 270.0, 5.0)
    i = int(np.flatnonzero(n >= 600.0)[0])          # the own ship crosses her course line here
    t_stop = float(t[i]) - 3.0
    stop = t >= t_stop
    e_stopped = np.where(stop, 600.0 - 5.0 * t_stop, moving.east_m)
    tg = TargetTruth("T", 200000001, moving.north_m, e_stopped, moving.course_rad,
                     np.where(stop, 0.0, 5.0), 30.0, 8.0)
    assert e[i] < e_stopped[i]                      # ahead of her
    rs = score_run(truth(t, n, e, c, v, [tg]))
    ts = rs.targets[0]
    assert ts.encounter == CROSSING_GIVE_WAY and ts.min_separation_m < 4 * rs.safety_radius_m
    assert ts.bow_crossing_range_m is None and ts.crossed_ahead is False and ts.crossed_ahead_any is False
    assert "crossed_ahead" not in rs.flags
    # still making way at the threshold (0.5 m/s): her bow is crossed
    slow = TargetTruth("T", 200000001, moving.north_m, e_stopped, moving.course_rad,
                       np.where(stop, ScoreSettings().min_sog_mps, 5.0), 30.0, 8.0)
    ts = score_run(truth(t, n, e, c, v, [slow])).targets[0]
    assert ts.bow_crossing_range_m == pytest.approx(math.hypot(n[i] - 600.0, e[i] - e_stopped[i]), abs=1e-6)
    assert ts.crossed_ahead is True


def test_crossing_ahead_far_off_is_counted_only_as_a_figure():
    # the same crossing, but the own ship turns 45 deg to port and crosses the bow ~205 m off
    t, n, e, c, v = own_track(lambda x: -45.0 if 10 <= x < 150 else 0.0)
    rs = score_run(truth(t, n, e, c, v, [straight_target(t, 600.0, 600.0, 270.0, 5.0)]))
    tg = rs.targets[0]
    assert tg.encounter == CROSSING_GIVE_WAY and tg.crossed_ahead_any is True
    assert tg.min_separation_m > 4 * rs.safety_radius_m and tg.crossed_ahead is False
    assert "crossed_ahead" not in rs.flags


def test_a_port_alteration_under_way_at_the_onset_is_not_a_rule17c_turn_for_that_vessel():
    # the own ship turns 40 deg to port at t = 10 (for something else); the turn itself makes a vessel
    # on its port side a risk (collision at t = 100 on the 320 deg course); it holds that course: not a
    # port turn *for* her (a figure counts it apart) ...
    t, n, e, c, v = own_track(lambda x: -40.0 if 10 <= x < 100 else 0.0)
    port = straight_target(t, 145.0, -722.0, 60.0, 5.0)
    rs = score_run(truth(t, n, e, c, v, [port]))
    ts = rs.targets[0]
    assert ts.encounter == CROSSING_STAND_ON and 10.0 <= ts.t_detect_s <= 20.0
    assert ts.port_turn_any is True and ts.port_turn is False and "rule17c_port_turn" not in rs.flags
    # ... but turning to port again after coming back towards the leg is one
    t, n, e, c, v = own_track(lambda x: -40.0 if 10 <= x < 40 or 60 <= x < 100 else 0.0)
    ts = score_run(truth(t, n, e, c, v, [port])).targets[0]
    assert ts.t_detect_s < 40.0 and ts.port_turn is True


def test_a_port_swing_past_a_port_side_vessel_that_has_stopped_is_no_rule_17c_turn():
    # she crosses from port (heading east) and stops dead at 50 s, on the own port bow; the own ship
    # swings 40 deg to port at 60 s and passes her ~190 m off: no crossing is left for Rule 17(c)
    t, n, e, c, v = own_track(lambda x: -40.0 if 60 <= x < 110 else 0.0)

    def port_vessel(speed_after):
        moving = straight_target(t, 600.0, -600.0, 90.0, 5.0)
        after = t >= 50.0
        east = np.where(after, -350.0 + speed_after * (t - 50.0), moving.east_m)
        return TargetTruth("T", 200000001, moving.north_m, east, moving.course_rad,
                           np.where(after, speed_after, 5.0), 30.0, 8.0)

    stopped = port_vessel(0.0)
    rs = score_run(truth(t, n, e, c, v, [stopped]))
    ts = rs.targets[0]
    k = int(np.flatnonzero(t >= 60.0)[0])
    assert (math.atan2(stopped.east_m[k] - e[k], stopped.north_m[k] - n[k]) - c[k]) % (2 * math.pi) > math.pi
    assert ts.encounter == CROSSING_STAND_ON and ts.min_separation_m < 4 * rs.safety_radius_m
    assert ts.port_turn_after_onset is True and ts.port_turn is False and "rule17c_port_turn" not in rs.flags
    # the same swing while she still makes way (at the threshold, 0.5 m/s) is one
    ts = score_run(truth(t, n, e, c, v, [port_vessel(ScoreSettings().min_sog_mps)])).targets[0]
    assert ts.min_separation_m < 4 * rs.safety_radius_m and ts.port_turn is True


def test_a_port_turn_that_keeps_the_vessel_far_off_is_only_a_figure():
    # the early port turn of test_stand_on_held_and_port_turn_for_a_port_side_vessel, but 45 deg:
    # the vessel never comes within 4 R (271 m) - a port turn at any range, not at close quarters
    t, n, e, c, v = own_track(lambda x: -45.0 if 20 <= x < 100 else 0.0)
    rs = score_run(truth(t, n, e, c, v, [straight_target(t, 600.0, -600.0, 90.0, 5.0)]))
    ts = rs.targets[0]
    assert ts.encounter == CROSSING_STAND_ON and ts.min_separation_m > 4 * rs.safety_radius_m
    assert ts.port_turn_after_onset is True and ts.port_turn is False and "rule17c_port_turn" not in rs.flags


def test_coming_onto_the_leg_at_the_start_is_not_the_first_action():
    # table3 starts at rest on 090 for a 060 leg and its threats are risks at once: the turn onto the
    # leg - on through it by 6 deg, held while AUTO converges on the line - is not an alteration for the
    # head-on vessel; the give-way action is the 50 deg starboard alteration at t = 30
    fn = lambda x: 25.0 - 3.1 * x if x < 10 else (-6.0 if x < 30 else (45.0 if x < 90 else 0.0))   # noqa: E731
    t, n, e, c, v = own_track(fn)
    b = math.radians(25.0)
    tgt = straight_target(t, 1500.0 * math.cos(b), 1500.0 * math.sin(b), 205.0, 5.0)
    ts = score_run(truth(t, n, e, c, v, [tgt])).targets[0]
    assert ts.encounter == HEAD_ON and ts.t_detect_s == 0.0
    assert ts.action == "course" and ts.first_side == "starboard" and 30.0 <= ts.t_action_s <= 31.0
    assert ts.observed_alteration_deg == pytest.approx(45.0, abs=0.5) and ts.apparent


def test_an_alteration_under_way_at_the_onset_is_still_the_first_action():
    # on the leg at the onset of a risk that the own ship is already turning away from (to port): that
    # turn is its first action, whatever it is for
    t, n, e, c, v = own_track(lambda x: -40.0 if 10 <= x < 100 else 0.0)
    port = straight_target(t, 145.0, -722.0, 60.0, 5.0)
    ts = score_run(truth(t, n, e, c, v, [port])).targets[0]
    assert 10.0 <= ts.t_detect_s <= 20.0 and ts.first_side == "port"
    assert ts.observed_alteration_deg == pytest.approx(40.0, abs=0.5)


def test_a_port_alteration_from_the_swing_onto_the_leg_is_the_first_action():
    # the swing onto the leg goes on through it to -6 deg, and from there the boat turns on to port to
    # -40 deg: that is an alteration (to port), seen from where it begins
    fn = lambda x: 25.0 - 3.1 * x if x < 10 else (-6.0 if x < 30 else (-40.0 if x < 90 else 0.0))   # noqa: E731
    t, n, e, c, v = own_track(fn)
    b = math.radians(25.0)
    tgt = straight_target(t, 1500.0 * math.cos(b), 1500.0 * math.sin(b), 205.0, 5.0)
    ts = score_run(truth(t, n, e, c, v, [tgt])).targets[0]
    assert ts.t_detect_s == 0.0 and ts.action == "course" and ts.first_side == "port"
    assert ts.observed_alteration_deg == pytest.approx(40.0, abs=0.5)


def test_a_turn_on_through_the_leg_beyond_an_intercept_is_an_alteration():
    # the swing onto the leg (from 25 deg to starboard of it) goes on turning to port, to 40 deg to
    # port of it: not AUTO's intercept of the line but an alteration, from where it crossed the leg
    fn = lambda x: max(-40.0, 25.0 - 3.1 * x) if x < 90 else 0.0   # noqa: E731
    t, n, e, c, v = own_track(fn)
    b = math.radians(25.0)
    tgt = straight_target(t, 1500.0 * math.cos(b), 1500.0 * math.sin(b), 205.0, 5.0)
    ts = score_run(truth(t, n, e, c, v, [tgt])).targets[0]
    assert ts.t_detect_s == 0.0 and ts.action == "course" and ts.first_side == "port"
    assert 8.0 <= ts.t_action_s <= 10.5 and ts.observed_alteration_deg == pytest.approx(40.0, abs=0.5)


def _stopped_at(t, north_m, east_m, course_deg, length_m=100.0, beam_m=16.0, name="STOPPED"):
    c = math.radians(course_deg)
    return TargetTruth(name, 200000009, np.full_like(t, north_m), np.full_like(t, east_m),
                       np.full_like(t, c), np.zeros_like(t), length_m, beam_m)


@pytest.mark.parametrize("north_m, east_m, occupied", [
    # a 100 x 16 m ship lying 090 (her hull 8 m either side of her axis, 50 m either way along it);
    # the waypoint is (1400, 0)
    (1460.0, 0.0, False),                     # 60 m off her axis: 52 m from her side, outside R = 50
    (1455.0, 40.0, True),                     # 55 m off her axis, abreast of her hull: 47 m, inside R
    (1400.0, 101.0, False),                   # on her axis, 51 m beyond her stern
    (1400.0, 99.0, True),                     # ... 49 m
])
def test_a_waypoint_a_stopped_ship_lies_on_is_not_reachable(north_m, east_m, occupied):
    t, n, e, c, v = own_track(lambda x: 0.0, T=400.0)
    n, e = np.minimum(n, 1300.0), e                       # the boat held 100 m short of the waypoint
    rs = score_run(truth(t, n, e, c, v, [_stopped_at(t, north_m, east_m, 90.0)]))
    assert not rs.mission_completed
    assert (rs.waypoint_occupied_by == "STOPPED") is occupied
    assert rs.mission_reachable is not occupied
    assert ("waypoint_occupied" in rs.flags) is occupied
    assert ("mission_not_completed" in rs.flags) is not occupied


def test_a_ship_under_way_past_the_waypoint_does_not_occupy_it():
    t, n, e, c, v = own_track(lambda x: 0.0, T=400.0)
    n = np.minimum(n, 1300.0)
    under_way = _stopped_at(t, 1455.0, 40.0, 90.0)
    under_way = TargetTruth(under_way.name, under_way.mmsi, under_way.north_m, under_way.east_m,
                            under_way.course_rad, np.full_like(t, 1.0), 100.0, 16.0)
    rs = score_run(truth(t, n, e, c, v, [under_way]))
    assert rs.waypoint_occupied_by is None and rs.mission_reachable and "mission_not_completed" in rs.flags


def _relative_target(t, own_n, own_e, points, name="WRONG WAY"):
    """A target at ``points`` [(t_s, north_m, east_m), ...] relative to a straight northbound own ship
    at 5 m/s (linear between them), with her course and speed from the track."""
    ts, rn, re = (np.array(x, float) for x in zip(*points))
    n = 5.0 * t + np.interp(t, ts, rn)
    e = np.interp(t, ts, re)
    vn, ve = np.gradient(n, t), np.gradient(e, t)
    return TargetTruth(name, 200000010, n, e, np.arctan2(ve, vn) % (2 * math.pi), np.hypot(vn, ve), 30.0, 8.0)


def test_rule17c_is_for_a_vessel_on_the_own_port_side_when_the_port_swing_begins():
    """Rule 17(c): "not alter course to port for a vessel on her own port side".  A vessel crossing
    from port at the onset that turned the wrong way and is on the starboard side when the own ship
    turns to port is not one (session 15: random-0-0153); the measure wherever she was is a figure."""
    t, n, e, c, v = own_track(lambda x: -30.0 if 80 <= x < 120 else 0.0)
    # on a collision course from the port bow for 40 s, then the wrong way: across ahead 180 m off, on
    # down the starboard side to her closest approach (117 m) on the starboard quarter at t = 130
    tgt = _relative_target(t, n, e, [(0.0, 424.0, -424.0), (40.0, 212.0, -212.0), (70.0, 170.0, 60.0),
                                     (100.0, 20.0, 140.0), (130.0, -40.0, 110.0), (300.0, 100.0, 200.0)])
    rs = score_run(truth(t, n, e, c, v, [tgt]))
    ts = rs.targets[0]
    assert ts.encounter == CROSSING_STAND_ON and ts.min_separation_m < 4 * rs.safety_radius_m
    k = int(np.searchsorted(t, 81.0))
    rel = math.degrees(math.atan2(tgt.east_m[k] - e[k], tgt.north_m[k] - n[k]) - c[k]) % 360.0
    assert 0.0 < rel < 180.0 and ts.t_min_separation_s > 81.0   # on the starboard side as it swings
    assert ts.port_turn_class_at_onset is True and ts.port_turn is False
    assert "rule17c_port_turn" not in rs.flags
