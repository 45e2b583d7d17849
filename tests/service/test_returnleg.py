"""Return to the track (service.returnleg): the geometry checked against hand-worked cases."""

from __future__ import annotations

import math

import pytest

from service.returnleg import Leg, along_track_m, cross_track_m, rejoin, return_course, return_plan

D = math.radians


@pytest.mark.parametrize("course_deg, north, east, xte", [
    (0.0, 100.0, 30.0, 30.0),        # leg north: 30 m east is starboard
    (0.0, 100.0, -30.0, -30.0),
    (90.0, 30.0, 100.0, -30.0),      # leg east: north of it is port
    (90.0, -30.0, 100.0, 30.0),
    (180.0, -50.0, 20.0, -20.0),     # leg south: east of it is port
    (45.0, 0.0, math.sqrt(2) * 10, 10.0),
])
def test_cross_track_sign_is_starboard_positive(course_deg, north, east, xte):
    assert cross_track_m(Leg(0.0, 0.0, D(course_deg)), north, east) == pytest.approx(xte, abs=1e-9)


def test_return_course_turns_towards_the_leg_and_captures_it():
    leg = Leg(0.0, 0.0, D(10.0))
    c, xte, on = return_course(leg, 200.0, 120.0, D(30.0), 15.0)     # well to starboard of the leg
    assert xte > 15.0 and not on and math.degrees(c) == pytest.approx(340.0)
    c, xte, on = return_course(leg, 200.0, -60.0, D(30.0), 15.0)     # to port
    assert xte < -15.0 and not on and math.degrees(c) == pytest.approx(40.0)
    c, xte, on = return_course(leg, 500.0, 500.0 * math.tan(D(10.0)) + 5.0, D(30.0), 15.0)
    assert on and abs(xte) <= 15.0 and math.degrees(c) == pytest.approx(10.0)
    # the boundary is inclusive: exactly the capture distance to starboard counts as on the track
    n = 300.0 * math.cos(D(10.0)) - 15.0 * math.sin(D(10.0))
    e = 300.0 * math.sin(D(10.0)) + 15.0 * math.cos(D(10.0))
    _, xte, on = return_course(leg, n, e, D(30.0), 15.0 + 1e-9)
    assert on and xte == pytest.approx(15.0)
    _, _, on = return_course(leg, n, e, D(30.0), 15.0 - 1e-6)
    assert not on


def test_return_course_closes_the_cross_track_error_when_flown():
    """Flown for a while, the intercept course brings the boat onto the leg (an independent stepping check)."""
    leg = Leg(0.0, 0.0, D(300.0))
    n, e = 0.0, 80.0
    for _ in range(400):
        c, xte, on = return_course(leg, n, e, D(30.0), 15.0)
        if on:
            break
        n, e = n + 1.0 * math.cos(c), e + 1.0 * math.sin(c)
    assert on and abs(cross_track_m(leg, n, e)) <= 15.0


def test_rejoin_is_where_the_intercept_meets_the_leg():
    leg = Leg(0.0, 0.0, 0.0)                       # leg due north
    c, _, _ = return_course(leg, 0.0, 100.0, D(30.0), 15.0)
    t, n, e = rejoin(leg, 0.0, 100.0, c, 5.0, 15.0)
    assert t == pytest.approx(85.0 / (5.0 * math.sin(D(30.0))))
    assert e == pytest.approx(15.0) and n == pytest.approx(5.0 * math.cos(D(30.0)) * t)
    assert rejoin(leg, 0.0, 100.0, D(10.0), 5.0, 15.0)[0] == math.inf      # heading away: never
    assert rejoin(leg, 0.0, 10.0, c, 5.0, 15.0) == (0.0, 0.0, 10.0)         # already on it


def test_return_never_runs_past_the_legs_waypoint():
    """With the waypoint known, the return steers for it when the intercept would meet the leg beyond
    it, and counts as back on the track once abreast of it (the autopilot then takes the next leg)."""
    leg = Leg(0.0, 0.0, 0.0, 500.0, 0.0)                   # leg due north, waypoint 500 m ahead
    c, _, on = return_course(leg, 100.0, 200.0, D(30.0), 15.0)   # 400 m to go, 200 m off: intercept
    assert not on and math.degrees(c) == pytest.approx(330.0)
    c, _, on = return_course(leg, 300.0, 200.0, D(30.0), 15.0)   # 200 m to go: the intercept overshoots
    assert not on and math.degrees(c) == pytest.approx(math.degrees(math.atan2(-200.0, 200.0)) % 360.0)
    assert return_course(leg, 490.0, 200.0, D(30.0), 15.0)[2]    # abreast of the waypoint: hand back
    n, e = 300.0, 200.0
    for _ in range(600):                                          # flown, it reaches the waypoint's line
        c, _, on = return_course(leg, n, e, D(30.0), 15.0)
        if on:
            break
        n, e = n + math.cos(c), e + math.sin(c)
    assert on and n <= 500.0 and math.hypot(n - 500.0, e) <= 30.0


def test_the_plan_says_when_the_return_is_straight_for_the_waypoint():
    """``to_waypoint`` exactly when the course is the bearing to the waypoint (what AUTO itself would
    fly from here: the service may hand back then), never on the track or on the intercept."""
    leg = Leg(0.0, 0.0, 0.0, 500.0, 0.0)
    p = return_plan(leg, 300.0, 200.0, D(30.0), 15.0)              # the intercept would overshoot
    assert p.to_waypoint and not p.on_track
    assert math.degrees(p.course_rad) == pytest.approx(315.0) and p.xte_m == pytest.approx(200.0)
    edge = 500.0 - (200.0 - 15.0) / math.tan(D(30.0))             # where the intercept meets the leg at it
    assert not return_plan(leg, edge - 0.5, 200.0, D(30.0), 15.0).to_waypoint
    assert return_plan(leg, edge + 0.5, 200.0, D(30.0), 15.0).to_waypoint
    assert not return_plan(leg, 100.0, 200.0, D(30.0), 15.0).to_waypoint       # intercept
    assert not return_plan(leg, 300.0, 10.0, D(30.0), 15.0).to_waypoint        # on the track
    assert not return_plan(Leg(0.0, 0.0, 0.0), 300.0, 200.0, D(30.0), 15.0).to_waypoint   # no waypoint known
    assert return_course(leg, 300.0, 200.0, D(30.0), 15.0) == tuple(p[:3])


def test_an_intercept_meeting_the_leg_just_short_of_the_waypoint_is_the_course_for_it():
    """``settle_m`` (session 19; random-0-0462): the intercept must meet the leg at least that far
    before the waypoint, else the return is straight for the waypoint; the edge moves back by it."""
    leg = Leg(0.0, 0.0, 0.0, 500.0, 0.0)
    edge = 500.0 - (200.0 - 15.0) / math.tan(D(15.0))             # the 15 deg intercept meets the leg at it
    for settle in (0.0, 50.0):
        short = return_plan(leg, edge - settle - 0.5, 200.0, D(15.0), 15.0, settle_m=settle)
        assert not short.to_waypoint and math.degrees(short.course_rad) == pytest.approx(345.0)
        near = return_plan(leg, edge - settle + 0.5, 200.0, D(15.0), 15.0, settle_m=settle)
        assert near.to_waypoint
        assert near.course_rad == pytest.approx(math.atan2(-200.0, 500.0 - (edge - settle + 0.5)) % (2 * math.pi))
    # abreast of the waypoint (to go within capture, off the leg) the margin changes nothing; negative is 0
    abreast = return_plan(leg, 490.0, 100.0, D(15.0), 15.0, settle_m=50.0)
    assert abreast.on_track and not abreast.to_waypoint
    assert return_plan(leg, edge - 0.5, 200.0, D(15.0), 15.0, settle_m=-1e6) == \
        return_plan(leg, edge - 0.5, 200.0, D(15.0), 15.0)
    assert not return_plan(Leg(0.0, 0.0, 0.0), 300.0, 200.0, D(15.0), 15.0, settle_m=1e6).to_waypoint


# -- issue 12: the edges of the return (mutation testing of service/returnleg.py) -------------------------

def test_on_the_track_the_course_is_the_legs_whatever_its_direction():
    for course_deg in (10.0, 95.0, 200.0, 359.0):
        leg = Leg(0.0, 0.0, D(course_deg))
        c, xte, on = return_course(leg, 100.0 * math.cos(D(course_deg)), 100.0 * math.sin(D(course_deg)),
                                   D(30.0), 15.0)
        assert on and abs(xte) < 1e-9 and math.degrees(c) == pytest.approx(course_deg)
    # abreast of the waypoint, off the leg: the leg's course too (the autopilot takes over from there)
    leg = Leg(0.0, 0.0, D(200.0), -500.0 * math.cos(D(20.0)), -500.0 * math.sin(D(20.0)))
    n, e = -490.0 * math.cos(D(20.0)) + 100.0 * math.sin(D(20.0)), -490.0 * math.sin(D(20.0)) - 100.0 * math.cos(D(20.0))
    c, xte, on = return_course(leg, n, e, D(30.0), 15.0)
    assert on and abs(xte) == pytest.approx(100.0) and math.degrees(c) == pytest.approx(200.0)


def test_exactly_abreast_of_the_waypoint_counts_as_back():
    """'counts as back on the track once abreast of it' - within the capture distance, inclusive."""
    leg = Leg(0.0, 0.0, 0.0, 500.0, 0.0)
    assert return_course(leg, 485.0, 200.0, D(30.0), 15.0)[2]           # 15 m to go: abreast
    assert not return_course(leg, 484.0, 200.0, D(30.0), 15.0)[2]


def test_rejoin_exactly_at_the_capture_distance_is_now():
    leg = Leg(0.0, 0.0, 0.0)
    assert rejoin(leg, 50.0, 15.0, D(330.0), 5.0, 15.0) == (0.0, 50.0, 15.0)
    assert rejoin(leg, 50.0, 15.0, D(30.0), 5.0, 15.0) == (0.0, 50.0, 15.0)          # on it, even heading away
    assert rejoin(leg, 50.0, 15.5, D(330.0), 5.0, 15.0)[0] == pytest.approx(0.5 / (5.0 * math.sin(D(30.0))))


def test_rejoin_slow_boats_and_courses_barely_away_from_the_leg():
    leg = Leg(0.0, 0.0, 0.0)                              # 100 m to starboard of a leg due north
    t, n, e = rejoin(leg, 0.0, 100.0, D(330.0), 1.0, 15.0)  # 1 m/s: 0.5 m/s towards the leg
    assert t == pytest.approx(170.0) and e == pytest.approx(15.0) and n == pytest.approx(170.0 * math.cos(D(30.0)))
    assert rejoin(leg, 0.0, 100.0, D(0.5), 1.0, 15.0) == (math.inf, 0.0, 100.0)    # slowly away: never
    assert rejoin(leg, 0.0, 100.0, 0.0, 5.0, 15.0) == (math.inf, 0.0, 100.0)       # parallel: never
    assert rejoin(leg, 0.0, -100.0, D(0.5), 2.0, 15.0)[0] == pytest.approx(85.0 / (2.0 * math.sin(D(0.5))))


def test_a_leg_anywhere_and_its_course_given_outside_one_turn():
    """The leg's point is not the origin, and its course may come as -10 deg or 370 deg: the same leg."""
    for course_deg in (-10.0, 350.0, 710.0):
        leg = Leg(1000.0, -2000.0, D(course_deg), 1000.0 + 500.0 * math.cos(D(350.0)),
                  -2000.0 + 500.0 * math.sin(D(350.0)))
        n = 1000.0 + 100.0 * math.cos(D(350.0)) + 50.0 * math.cos(D(80.0))   # 100 m along, 50 m to starboard
        e = -2000.0 + 100.0 * math.sin(D(350.0)) + 50.0 * math.sin(D(80.0))
        assert cross_track_m(leg, n, e) == pytest.approx(50.0)
        assert along_track_m(leg, n, e) == pytest.approx(100.0)          # from the leg's point, not the origin
        assert along_track_m(leg, leg.north_m, leg.east_m) == pytest.approx(0.0, abs=1e-9)
        p = return_plan(leg, n, e, D(30.0), 15.0)
        assert not p.on_track and math.degrees(p.course_rad) == pytest.approx(320.0)
        on = return_plan(leg, 1000.0 + 490.0 * math.cos(D(350.0)) + 40.0 * math.cos(D(80.0)),
                         -2000.0 + 490.0 * math.sin(D(350.0)) + 40.0 * math.sin(D(80.0)), D(30.0), 15.0)
        assert on.on_track and math.degrees(on.course_rad) == pytest.approx(350.0)     # abreast: the leg's course


@pytest.mark.parametrize("north, east, course_deg", [
    (800.0, 60.0, 270.0),            # abreast, 60 m to starboard: straight for it, west
    (840.0, -60.0, 180.0 - math.degrees(math.atan2(60.0, 40.0))),   # past it, to port: back for it
    (797.0, 3.0, None),              # within 5 m of the leg (so of the waypoint): there
])
def test_the_last_waypoint_abreast_or_past_off_the_leg_is_still_made_for(north, east, course_deg):
    """For the mission's last waypoint AUTO goes to the waypoint, not on past it: abreast of it off the
    leg the return is the course for it (an intermediate one is 'back' abreast: AUTO goes on)."""
    leg = Leg(0.0, 0.0, 0.0, 800.0, 0.0)
    p = return_plan(leg, north, east, math.radians(30.0), 5.0, final=True)
    if course_deg is None:
        assert p.on_track and not p.to_waypoint and p.course_rad == pytest.approx(0.0)
    else:
        assert p.to_waypoint and not p.on_track
        assert math.degrees(p.course_rad) == pytest.approx(course_deg % 360.0)
    q = return_plan(leg, north, east, math.radians(30.0), 5.0)
    assert q.on_track and not q.to_waypoint                  # not final: abreast is back


def test_the_last_waypoint_plan_flags_are_exact_and_the_course_within_one_turn():
    leg = Leg(0.0, 0.0, 2.0 * math.pi + 0.3, 800.0 * math.cos(0.3), 800.0 * math.sin(0.3))
    end_n, end_e = leg.end_north_m, leg.end_east_m
    at = return_plan(leg, end_n - 3.0, end_e, math.radians(30.0), 5.0, final=True)    # 0.9 m off the leg
    assert at.on_track is True and at.to_waypoint is False and at.course_rad == pytest.approx(0.3)
    side = (-60.0 * math.sin(0.3), 60.0 * math.cos(0.3))                   # abreast, 60 m to starboard
    p = return_plan(leg, end_n + side[0], end_e + side[1], math.radians(30.0), 5.0, final=True)
    assert p.on_track is False and p.to_waypoint is True
    assert p.xte_m == pytest.approx(60.0)                  # the cross-track error is still told (session 9)
    q = return_plan(leg, end_n + side[0], end_e + side[1], math.radians(30.0), 5.0)
    assert q.on_track is True and q.to_waypoint is False and q.course_rad == pytest.approx(0.3)


def test_the_exact_edges_of_capture_and_of_the_last_waypoint():
    """Session 19's mutation round: exactly ``capture_m`` off a northbound leg (cross-track error
    exact in floating point) is on the track; on the final leg exactly ``capture_m`` to go and off the
    leg is straight for the waypoint (not "abreast"); flags are booleans."""
    leg = Leg(0.0, 0.0, 0.0, 500.0, 0.0)
    on = return_plan(leg, 100.0, 15.0, D(15.0), 15.0)
    assert on.on_track is True and on.to_waypoint is False and on.xte_m == 15.0
    off = return_plan(leg, 100.0, 15.5, D(15.0), 15.0)
    assert off.on_track is False and off.to_waypoint is False
    last = return_plan(leg, 485.0, 100.0, D(15.0), 15.0, final=True)     # to go 15 m exactly, 100 m off
    assert last.to_waypoint is True and last.on_track is False
    assert last.course_rad == pytest.approx(math.atan2(-100.0, 15.0) % (2 * math.pi))
    mid = return_plan(leg, 485.0, 100.0, D(15.0), 15.0)                  # not the last: abreast, back
    assert mid.on_track is True and mid.to_waypoint is False and mid.course_rad == 0.0
