"""The stop at the mission's last waypoint while a speed reduction is held (service.app_arrival,
session 23; campaign random-0-0662, trafficgen 49): each condition on its own, and the check that
lying stopped is clear (decision.problem.clear_at_rest) against geometry worked out by hand."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import pytest

from service.app_arrival import (ON_LEG_CAPTURES, STOP_DECEL_MPS2, STOP_LEAD_MIN_M, STOP_LEAD_S, StopAtWaypoint,
                                 stop_lead_m)
from service.decision import DecisionSettings, OwnShip, Target, decide
from service.decision.problem import clear_at_rest
from service.decision.types import Action
from service.guidance import State
from service.returnleg import Leg

S = DecisionSettings()
D = math.radians
CAPTURE_M = 5.0


class _Svc(StopAtWaypoint):
    def __init__(self, waypoint_north_m=0.0, items=(1, 1), leg=True, state=State.AVOID):
        self.leg = Leg(-1000.0, 0.0, 0.0, waypoint_north_m, 0.0) if leg else None
        self.guidance = SimpleNamespace(state=state)
        self._leg_item = items
        self.cfg = SimpleNamespace(guidance=SimpleNamespace(return_capture_m=CAPTURE_M))
        self.stats = SimpleNamespace(waypoint_stops=0)

    def _final_leg(self):
        return self._leg_item is None or self._leg_item[0] >= self._leg_item[1]


def _slowing(own: OwnShip, dspeed=-3.0, dcourse_deg=0.0):
    """A speed reduction alone (or with ``dcourse_deg``) at the mission velocity ``own``, as decide() makes it."""
    d = decide(own, [], S)
    return dataclasses.replace(d, action=Action.AVOID, course_rad=(own.course_rad + D(dcourse_deg)) % (2 * math.pi),
                               speed_mps=own.speed_mps + dspeed, delta_speed_mps=dspeed,
                               delta_course_rad=D(dcourse_deg), reason="avoid: hold course, speed -3.00 m/s")


def _stop(svc, own, decision, targets=(), actual_speed=2.0):
    actual = dataclasses.replace(own, speed_mps=actual_speed)
    return svc._stop_at_last_waypoint(own, decision, list(targets), S, actual)


AT_WP = OwnShip(0.0, 0.0, 0.0, 5.0)     # on the leg (north), at its waypoint, mission speed 5 m/s


def test_a_speed_reduction_at_the_last_waypoint_becomes_a_stop():
    svc = _Svc()
    slow = dataclasses.replace(_slowing(AT_WP), extra={"commitment": "held"})
    out = _stop(svc, AT_WP, slow)
    assert out is not None
    d, used = out
    assert d.action is Action.AVOID and d.speed_mps == 0.0 and d.delta_speed_mps == -5.0
    assert d.course_rad == AT_WP.course_rad and used is AT_WP          # the velocity decided at: the record's input
    assert d.reason == "avoid: stopped at the last waypoint (Rule 8(e)); hold course, speed -3.00 m/s"
    assert d.extra == {"commitment": "held", "hold": "waypoint_stop"}
    assert svc.stats.waypoint_stops == 1 and svc._wp_stopped
    assert _stop(svc, AT_WP, slow) is not None and svc.stats.waypoint_stops == 2


def test_the_lead_is_two_seconds_and_the_stopping_distance():
    assert stop_lead_m(3.0) == pytest.approx(STOP_LEAD_S * 3.0 + 9.0 / (2.0 * STOP_DECEL_MPS2))
    assert (STOP_LEAD_S, STOP_DECEL_MPS2, STOP_LEAD_MIN_M) == (2.0, 1.0, 1.0)
    assert stop_lead_m(0.0) == STOP_LEAD_MIN_M and stop_lead_m(0.3) == STOP_LEAD_MIN_M


@pytest.mark.parametrize("to_go_m, actual_speed, stops", [
    (6.0, 2.0, True),                         # 2 s at 2 m/s and 2 m to stop from it: 6 m
    (6.01, 2.0, False),
    (-30.0, 2.0, True),                       # past it (the boat came on)
    (1.01, 0.0, False),                       # at rest short of it: at least 1 m ...
    (1.0, 0.0, True),                         # ... within it
])
def test_only_within_the_lead_of_the_waypoint(to_go_m, actual_speed, stops):
    own = OwnShip(-to_go_m, 0.0, 0.0, 5.0)
    assert (_stop(_Svc(), own, _slowing(own), actual_speed=actual_speed) is not None) is stops


def test_once_stopped_it_stays_stopped_through_the_hand_back():
    """The latch: at rest short of the lead (the boat stopped sooner than planned) it stays stopped, and
    a clear decision (KEEP) is flown at speed 0 so the hand-back's clear count finds her there; back in
    TRANSIT (handed back) the latch is gone; anything else releases it."""
    svc = _Svc()
    assert _stop(svc, AT_WP, _slowing(AT_WP)) is not None
    short = OwnShip(-3.0, 0.0, 0.0, 5.0)
    assert _stop(svc, short, _slowing(short), actual_speed=0.0) is not None         # 3 m short, at rest
    keep = decide(short, [], S)
    d, used = _stop(svc, short, keep, actual_speed=0.0)
    assert d.action is Action.KEEP and d.speed_mps == 0.0 and d.extra["hold"] == "waypoint_stop" and used is short
    assert d.reason == "keep: stopped at the last waypoint" and d.delta_speed_mps == -5.0
    assert _stop(svc, short, keep, actual_speed=0.0) is not None and svc._wp_stopped is True   # and on
    # standing on again for the vessel let draw ahead (back outside the in-extremis gates): still stopped
    stand = dataclasses.replace(keep, action=Action.STAND_ON)
    d, _ = _stop(svc, short, stand, actual_speed=0.0)
    assert d.action is Action.STAND_ON and d.speed_mps == 0.0 and d.reason == "stand on: stopped at the last waypoint"
    assert _stop(_Svc(), short, stand, actual_speed=0.0) is None                    # not stopped before
    # a latch left over is no stop away from the waypoint: beyond the lead at the mission speed, released
    far = OwnShip(-(stop_lead_m(5.0) + 0.01), 0.0, 0.0, 5.0)
    assert _stop(svc, far, keep, actual_speed=0.0) is None and not svc._wp_stopped
    svc._wp_stopped = True
    edge = OwnShip(-stop_lead_m(5.0), 0.0, 0.0, 5.0)
    assert _stop(svc, edge, keep, actual_speed=0.0) is not None
    assert _stop(_Svc(), short, keep, actual_speed=0.0) is None                     # not stopped before: AUTO's
    svc.guidance.state = State.TRANSIT
    assert _stop(svc, short, keep, actual_speed=0.0) is None and not svc._wp_stopped
    released = _Svc()
    assert _stop(released, AT_WP, _slowing(AT_WP)) is not None
    assert _stop(released, AT_WP, _slowing(AT_WP, dcourse_deg=30.0)) is None and not released._wp_stopped
    assert _stop(released, short, keep, actual_speed=0.0) is None


def test_only_a_speed_reduction_alone_on_the_final_leg():
    own = AT_WP
    assert _stop(_Svc(), own, _slowing(own, dcourse_deg=0.9)) is not None          # (a hundredth is no alteration)
    assert _stop(_Svc(), own, _slowing(own, dcourse_deg=1.1)) is None              # a course alteration
    assert _stop(_Svc(), own, _slowing(own, dcourse_deg=-1.1)) is None
    assert _stop(_Svc(), own, _slowing(own, dspeed=+1.0)) is None                  # faster
    assert _stop(_Svc(), own, _slowing(own, dspeed=0.0)) is None                   # the mission speed
    assert _stop(_Svc(), own, decide(own, [], S)) is None                          # KEEP
    for action in (Action.EMERGENCY, Action.STAND_ON):
        assert _stop(_Svc(), own, dataclasses.replace(_slowing(own), action=action)) is None
    no_wp = _Svc()
    no_wp.leg = Leg(-1000.0, 0.0, 0.0, None, None)
    assert _stop(no_wp, own, _slowing(own)) is None                                 # the waypoint not known
    assert _stop(_Svc(items=(1, 2)), own, _slowing(own)) is None                    # an earlier leg
    assert _stop(_Svc(items=None), own, _slowing(own)) is not None                 # (item unknown: final)
    assert _stop(_Svc(leg=False), own, _slowing(own)) is None                      # no leg


def test_on_any_leg_course():
    """The speed reduction alone is judged against the mission course, whatever it is (a leg east)."""
    svc = _Svc()
    svc.leg = Leg(0.0, -1000.0, D(90.0), 0.0, 0.0)
    own = OwnShip(0.0, 0.0, D(90.0), 5.0)
    assert _stop(svc, own, _slowing(own)) is not None
    own = OwnShip(0.0, 0.0, D(359.5), 5.0)
    assert _stop(_Svc(), own, _slowing(own, dcourse_deg=0.9)) is not None   # across north: 359.5 + 0.9 = 000.4


def test_only_on_the_leg():
    off = ON_LEG_CAPTURES * CAPTURE_M
    for east_m, stops in ((off - 0.01, True), (-(off - 0.01), True), (off + 0.01, False), (-(off + 0.01), False)):
        own = OwnShip(0.0, east_m, 0.0, 5.0)
        assert (_stop(_Svc(), own, _slowing(own)) is not None) is stops, east_m


def test_not_when_lying_stopped_there_would_not_be_clear():
    svc = _Svc()
    straight_at = Target("a", 0.0, 400.0, D(270.0), 5.0)          # from the east, heading at the stopped boat
    assert _stop(svc, AT_WP, _slowing(AT_WP), [straight_at]) is None and svc.stats.waypoint_stops == 0
    passing = Target("p", -300.0, 400.0, D(270.0), 5.0)           # crossing 300 m astern of it
    assert _stop(svc, AT_WP, _slowing(AT_WP), [passing]) is not None


@pytest.mark.parametrize("target, clear", [
    (Target("a", 0.0, 400.0, D(270.0), 5.0), False),       # straight at her: CPA 0 m in 80 s
    (Target("b", 30.0, 400.0, D(270.0), 5.0), False),      # passing 30 m off: inside the 50 m radius
    (Target("c", 300.0, 400.0, D(270.0), 5.0), True),      # passing 300 m off
    (Target("d", 0.0, 400.0, D(90.0), 5.0), True),         # heading away
    (Target("e", 0.0, 2000.0, D(270.0), 5.0), True),       # CPA 400 s ahead: beyond the 300 s horizon
])
def test_clear_at_rest_is_the_stopped_boats_cpa(target, clear):
    """The stopped boat's CPA with each vessel is her own track's distance from it (worked by hand):
    inside the safety radius within the horizon is not clear."""
    assert clear_at_rest(OwnShip(0.0, 0.0, 0.0, 5.0), [target], S) is clear
    assert clear_at_rest(OwnShip(0.0, 0.0, 0.0, 5.0), [], S) is True
