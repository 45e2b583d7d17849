"""Rule 15 on the way back (``ReturnToLeg._bow_crossing_hold`` / ``_hold`` in ``_decide_with_return``):
once clear at the mission velocity, the avoidance course is held while the mission course (and the
intercept back to the leg, if one is being asked about) would cross ahead of a vessel crossing from
starboard at close quarters and the course held would not (session 16; random-0-0303)."""

from __future__ import annotations

import asyncio
import math
from types import SimpleNamespace

import pytest

from service.app_return import ReturnToLeg
from service.decision.decide import decide
from service.decision.rule15 import crosses_ahead
from service.decision.types import Action, DecisionSettings, OwnShip, Target
from service.guidance import State
from service.guidance_events import VelocitySetpoint

S = DecisionSettings()
D = math.radians
MISSION = OwnShip(0.0, 0.0, 0.0, 5.0)
#: crossing from starboard to port outside the risk gate: the mission course 000 passes 130 m ahead of her
X = Target("x", 600.0, 380.0, D(270.0), 2.0)
HELD = VelocitySetpoint(D(40.0), 4.0)                   # the avoidance, to starboard and slower: passes astern


class _Svc(ReturnToLeg):
    def __init__(self, state=State.AVOID, setpoint=HELD):
        self.guidance = SimpleNamespace(state=state, setpoint=setpoint)
        self.stats = SimpleNamespace(bow_crossing_holds=0, port_return_waits=0, return_avoid_cycles=0,
                                     slow_approach_cycles=0)
        self._on_track, self._to_waypoint, self._slowing, self._leg_item = True, False, False, (3, 5)
        self._arrived_stand_on = False
        self.asked = []

    async def _call_decide(self, own, targets, settings, t_s):
        self.asked.append(round(math.degrees(own.course_rad) % 360.0, 1))
        return decide(own, targets, settings)

    async def _rejoin_clear(self, *a):
        return True

    def _port_return_waits(self, *a):
        return False


def _run(svc, back=None, targets=(X,)):
    return asyncio.run(svc._decide_with_return(MISSION, back, list(targets), S, 12.5, MISSION))


def test_the_geometry():
    held = OwnShip(0.0, 0.0, HELD.course_rad, HELD.speed_mps)
    assert decide(MISSION, [X], S).action is Action.KEEP          # no risk at the mission course ...
    assert crosses_ahead(MISSION, X, S) and not crosses_ahead(held, X, S)   # ... but it crosses her bow


def test_the_avoidance_course_is_held_off_the_track():
    svc = _Svc()
    d, used = _run(svc)
    assert d.action is Action.KEEP and d.course_rad == HELD.course_rad and d.speed_mps == HELD.speed_mps
    assert (used.course_rad, used.speed_mps, used.north_m, used.east_m) == (HELD.course_rad, 4.0, 0.0, 0.0)
    assert "Rule 15" in d.reason and svc._on_track is False and svc.stats.bow_crossing_holds == 1
    assert d.extra.get("hold") == "rule15"                       # the operator is told of the hold (guidance)
    assert svc._bow_holding and svc.asked == [0.0]
    _run(svc)
    assert svc.stats.bow_crossing_holds == 2                     # every cycle held is counted


def test_an_intercept_that_also_crosses_her_bow_is_not_flown():
    svc = _Svc()
    d, used = _run(svc, back=OwnShip(0.0, 0.0, D(5.0), 5.0))     # 5 deg to starboard: 78 m ahead of her
    assert crosses_ahead(OwnShip(0.0, 0.0, D(5.0), 5.0), X, S)
    assert d.course_rad == HELD.course_rad and svc.asked == [0.0]


def test_an_intercept_that_passes_astern_of_her_is_flown():
    back = OwnShip(0.0, 0.0, D(60.0), 5.0)
    assert not crosses_ahead(back, X, S)
    svc = _Svc()
    d, used = _run(svc, back=back)
    assert used is back and svc.asked == [0.0, 60.0] and svc.stats.bow_crossing_holds == 0


@pytest.mark.parametrize("svc, targets", [
    (_Svc(state=State.TRANSIT), (X,)),                           # not avoiding: AUTO's course is AUTO's
    (_Svc(state=State.ENGAGING), (X,)),
    (_Svc(setpoint=None), (X,)),                                 # nothing streamed yet
    (_Svc(setpoint=VelocitySetpoint(D(5.0), 5.0)), (X,)),      # the held course crosses her bow too
    (_Svc(), (Target("astern", 300.0, 200.0, D(270.0), 5.0),)),  # the mission course passes astern
    (_Svc(), ()),
])
def test_no_hold(svc, targets):
    d, used = _run(svc, targets=targets)
    assert used is MISSION and d.course_rad == 0.0 and svc.stats.bow_crossing_holds == 0
    assert not svc._bow_holding and "hold" not in d.extra


def test_the_rule17c_wait_is_a_hold_of_the_parallel_leg():
    class _Waits(_Svc):
        def _port_return_waits(self, *a):
            return True
    svc = _Waits()
    d, used = _run(svc, back=OwnShip(0.0, 0.0, D(300.0), 5.0), targets=())
    assert used is MISSION and d.extra.get("hold") == "rule17c" and svc.stats.port_return_waits == 1


def test_the_hold_ends_when_she_is_past(caplog):
    """Sailed on at the held course until she has crossed ahead of the own ship: the mission course no
    longer meets her bow, and the hold ends (the log says so once each way)."""
    import logging
    caplog.set_level(logging.INFO, logger="usv_colav.app")
    svc = _Svc()
    assert _run(svc)[0].course_rad == HELD.course_rad
    said = lambda: [r.getMessage() for r in caplog.records if "bow_crossing_hold" in r.getMessage()]   # noqa: E731
    assert said() == ["event=bow_crossing_hold on=True course_deg=40.0"]       # when it starts ...
    assert _run(svc)[0].course_rad == HELD.course_rad
    assert len(said()) == 1                                                  # ... not every cycle
    t_s = 150.0
    own = OwnShip(4.0 * t_s * math.cos(HELD.course_rad), 4.0 * t_s * math.sin(HELD.course_rad), 0.0, 5.0)
    x = Target("x", X.north_m, X.east_m - 2.0 * t_s, X.course_rad, X.speed_mps)
    assert not crosses_ahead(own, x, S)
    d, used = asyncio.run(svc._decide_with_return(own, None, [x], S, 12.5 + t_s, own))
    assert used is own and d.course_rad == 0.0 and not svc._bow_holding
    asyncio.run(svc._decide_with_return(own, None, [x], S, 12.7 + t_s, own))
    assert said() == ["event=bow_crossing_hold on=True course_deg=40.0", "event=bow_crossing_hold on=False course_deg=0.0"]
