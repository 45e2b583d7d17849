"""``ReturnToLeg._stand_on_arrival`` (session 17; campaign random-0-0232): standing on (Rule 17(a)(i))
on the parallel leg abreast of or past the mission's last waypoint, the boat keeps its course and
slackens speed (Rule 17(a)(ii), Rule 8(e)), lets the vessel alongside draw ahead, and turns back for
the waypoint only once no vessel on its port side is before her CPA (Rule 17(c)).  Real decide()
calls on hand-built geometry; the app's I/O is replaced by the attributes the mixin reads."""

from __future__ import annotations

import asyncio
import dataclasses
import math
from types import SimpleNamespace

from service.app_return import SLOW_APPROACH_FRACTIONS, ReturnToLeg, with_margin
from service.decision.decide import decide
from service.decision.rule17c import port_vessel_before_cpa
from service.decision.types import Action, DecisionSettings, OwnShip, Target
from service.guidance import State, VelocitySetpoint
from service.returnleg import Leg

#: the in-extremis range gate off (Rule 17(b) in space, session 23): 100 m off, the vessel below would be
#: in extremis at once, and these tests are about standing on for her at the last waypoint
S = DecisionSettings(in_extremis_range_m=0.0)
D = math.radians
MISSION = OwnShip(0.0, 0.0, 0.0, 5.0)             # on the parallel leg, north at 5 m/s
BACK = OwnShip(0.0, 0.0, D(180.0), 5.0)           # the course back to the waypoint, astern
#: a vessel alongside on the port beam, on a course 10 deg to starboard of the own: converging,
#: crossing from port (the own ship stands on), DCPA 52 m, TCPA 91 s
ALONGSIDE = Target("p", 0.0, -100.0, D(10.0), 4.58)


class _Svc(ReturnToLeg):
    def __init__(self, waypoint_north_m=-100.0, items=(1, 1)):
        self.guidance = SimpleNamespace(state=State.AVOID, setpoint=VelocitySetpoint(0.0, 5.0))
        self.stats = SimpleNamespace(bow_crossing_holds=0, port_return_waits=0, return_avoid_cycles=0,
                                     slow_approach_cycles=0, stand_on_arrivals=0)
        self.leg = Leg(-1000.0, 0.0, 0.0, waypoint_north_m, 0.0)
        self._leg_item = items
        self._on_track, self._to_waypoint, self._slowing, self._steady = False, True, False, True
        self._arrived_stand_on, self._margin = False, None
        self.asked, self.passed = [], []

    async def _call_decide(self, own, targets, settings, t_s):
        self.asked.append((round(math.degrees(own.course_rad) % 360.0, 1), own.speed_mps))
        self.passed.append((settings, t_s))
        return decide(own, targets, settings)


def _arrive(svc, targets, own=MISSION, back=BACK):
    d = decide(own, targets, S)
    return asyncio.run(svc._stand_on_arrival(own, back, d, list(targets), S, 10.0)), d


def test_the_geometry():
    assert decide(MISSION, [ALONGSIDE], S).action is Action.STAND_ON
    assert port_vessel_before_cpa(MISSION, [ALONGSIDE], S)


def test_standing_on_abreast_of_the_last_waypoint_keeps_the_course_and_slows():
    svc = _Svc()
    out, d = _arrive(svc, [ALONGSIDE])
    assert d.action is Action.STAND_ON and out is not None
    dec, used = out
    assert used.course_rad == MISSION.course_rad and (used.north_m, used.east_m) == (0.0, 0.0)
    slowest = min(SLOW_APPROACH_FRACTIONS) * MISSION.speed_mps
    assert used.speed_mps == slowest and dec.speed_mps == slowest and dec.course_rad == MISSION.course_rad
    assert dec.action is Action.STAND_ON and "hold" not in dec.extra
    assert svc._arrived_stand_on and svc.stats.stand_on_arrivals == 1
    assert svc.asked[0] == (0.0, slowest)             # the port vessel before her CPA: no look at the way back


def test_not_before_the_waypoint_not_on_an_earlier_leg_not_without_a_way_back():
    for svc, back in ((_Svc(waypoint_north_m=50.0), BACK), (_Svc(items=(1, 2)), BACK), (_Svc(), None)):
        out, _ = _arrive(svc, [ALONGSIDE], back=back)
        assert out is None and not svc._arrived_stand_on and svc.stats.stand_on_arrivals == 0


def test_not_when_the_decision_is_no_stand_on_unless_already_arrived():
    svc = _Svc()
    out, d = _arrive(svc, [])                         # nothing about: KEEP, the other ways back decide
    assert d.action is Action.KEEP and out is None and svc.asked == []


def test_not_into_a_slow_approach_already_under_way():
    svc = _Svc()
    svc._slowing = True                               # making for the waypoint slowed (random-0-0375)
    out, d = _arrive(svc, [ALONGSIDE])
    assert d.action is Action.STAND_ON and out is None and svc.asked == [] and not svc._arrived_stand_on
    svc._arrived_stand_on = True                      # ... but an arrival under way goes on
    out, _ = _arrive(svc, [ALONGSIDE])
    assert out is not None and svc._arrived_stand_on


def test_once_arrived_it_waits_for_her_cpa_and_then_turns_back():
    svc = _Svc()
    svc._arrived_stand_on = True
    slowed = dataclasses.replace(MISSION, speed_mps=1.25)
    # she is abeam and clear of the slowed own ship: KEEP there, but the turn back closes her, 13 s
    # before her CPA at the course back (the case's numbers): wait, the parallel leg slowed, "held"
    abeam = Target("a", 0.0, -149.0, D(10.0), 1.25)
    assert port_vessel_before_cpa(slowed, [abeam], S, BACK) and not port_vessel_before_cpa(slowed, [abeam], S)
    (dec, used), _ = _arrive(svc, [abeam])
    assert used.course_rad == 0.0 and used.speed_mps == 1.25 and svc._arrived_stand_on
    assert dec.action is Action.KEEP and dec.extra.get("hold") == "rule17c"     # the operator hears the hold
    # she is past: the course back, clear with the margin - flown, and the boat steady on it is on track
    past = Target("q", 300.0, -100.0, D(10.0), 4.58)
    assert not port_vessel_before_cpa(slowed, [past], S, BACK)
    (dec, used), _ = _arrive(svc, [past])
    assert used is BACK and dec.action is Action.KEEP and svc._on_track and svc._arrived_stand_on
    assert svc.asked[-1] == (180.0, 5.0)


def test_the_way_back_not_clear_keeps_it_slowed_on_the_parallel_leg():
    svc = _Svc()
    svc._arrived_stand_on = True
    astern = Target("h", -400.0, 0.0, 0.0, 5.0)     # dead astern, coming up at our speed: meets the way back
    assert decide(BACK, [astern], with_margin(S)).action is not Action.KEEP
    (dec, used), _ = _arrive(svc, [astern])
    assert used.course_rad == 0.0 and used.speed_mps < MISSION.speed_mps


def test_what_decide_is_asked_with_and_every_arrival_cycle_counted():
    """The waits are asked about at the settings as given, the course back with the margin (as every
    way back, ``with_margin``), each at the cycle's time; every cycle of an arrival is counted."""
    svc = _Svc()
    _arrive(svc, [ALONGSIDE])
    _arrive(svc, [ALONGSIDE])
    assert svc.stats.stand_on_arrivals == 2 and svc.passed == [(S, 10.0), (S, 10.0)]
    past = Target("q", 300.0, -100.0, D(10.0), 4.58)
    (_, used), _ = _arrive(svc, [past])
    assert used is BACK and svc.passed[-1] == (with_margin(S), 10.0)


def test_the_cpa_that_frees_the_way_back_is_the_one_at_the_slowest_speed():
    """The boat waits at the slowest of ``SLOW_APPROACH_FRACTIONS``: the port vessel's CPA is judged
    there.  At 1.25 m/s this one (2 m/s, 100 m ahead of the port beam) is past her CPA, at 2.5 m/s
    she would still be before it: the course back is flown."""
    svc = _Svc()
    svc._arrived_stand_on = True
    b = Target("b", 100.0, -149.0, D(10.0), 2.0)
    at = lambda f: dataclasses.replace(MISSION, speed_mps=f * MISSION.speed_mps)   # noqa: E731
    assert not port_vessel_before_cpa(at(0.25), [b], S, BACK) and port_vessel_before_cpa(at(0.5), [b], S, BACK)
    (dec, used), _ = _arrive(svc, [b])
    assert used is BACK and dec.action is Action.KEEP


def test_past_the_last_waypoint_the_way_back_is_asked_about_though_the_mission_course_is_not_clear():
    """Abreast of the last waypoint or past it, the mission course only leads away from it: a vessel
    ahead on it (overtaken, so the mission course is not clear) does not keep the boat off the way back
    when that way is clear (random-0-0344: 175 s on at half speed past the waypoint, the mission not
    completed).  Before the waypoint's line the mission course's decision gates the way back, as before."""
    ahead = Target("o", 300.0, 0.0, 0.0, 2.0)            # 300 m ahead on the mission course, 3 m/s slower
    assert decide(MISSION, [ahead], S).action is Action.AVOID
    assert decide(BACK, [ahead], with_margin(S)).action is Action.KEEP
    svc = _Svc()                                           # the waypoint 100 m astern: past its line
    svc._slowing = True                                    # on the slow approach (not flying the avoidance)
    d, flown = asyncio.run(svc._decide_with_return(MISSION, BACK, [ahead], S, 10.0))
    assert flown == BACK and d.action is Action.KEEP
    assert (180.0, 5.0) in svc.asked
    svc = _Svc()                                           # flying the mission course's avoidance: no U-turn
    d, flown = asyncio.run(svc._decide_with_return(MISSION, BACK, [ahead], S, 10.0))   # (trafficgen 53)
    assert d.action is Action.AVOID and flown == MISSION
    svc = _Svc(waypoint_north_m=500.0)                     # 500 m ahead, beyond her: not past its line
    svc._slowing = True
    d, flown = asyncio.run(svc._decide_with_return(MISSION, OwnShip(0.0, 0.0, 0.0, 5.0), [ahead], S, 10.0))
    assert d.action is Action.AVOID and flown == MISSION
    svc = _Svc(items=(1, 2))                               # past the line of an intermediate waypoint: AUTO goes on
    svc._slowing = True
    d, flown = asyncio.run(svc._decide_with_return(MISSION, BACK, [ahead], S, 10.0))
    assert d.action is Action.AVOID and flown == MISSION


def test_past_the_last_waypoint_no_turn_for_it_near_a_threats_cpa_or_across_a_bow():
    """On the slow approach, the way back past the waypoint's line is not taken at the mission speed over the
    mission course's threat when she is
    within the in-extremis time of her CPA (the turn takes 10-20 s; review: a U-turn 141 m from a vessel
    on a collision course 20 s off), nor when it crosses ahead of a vessel crossing from starboard at
    close quarters (Rule 15)."""
    from service.decision.rule15 import crosses_ahead
    svc = _Svc()
    svc._slowing = True
    close = Target("x", 100.0, 100.0, D(270.0), 5.0)     # from starboard, DCPA 0 m, TCPA 20 s at the mission course
    assert decide(MISSION, [close], S).action is not Action.KEEP
    assert decide(BACK, [close], with_margin(S)).action is Action.KEEP     # the way back alone would be "clear"
    d, flown = asyncio.run(svc._decide_with_return(MISSION, BACK, [close], S, 10.0))
    assert flown != BACK               # not the way back at the mission speed (the slow approach's own probes may be)
    # 61 s from her CPA instead of 20: the way back is flown
    far = Target("x", 305.0, 305.0, D(270.0), 5.0)
    svc = _Svc()
    svc._slowing = True
    d, flown = asyncio.run(svc._decide_with_return(MISSION, BACK, [far], S, 10.0))
    assert flown == BACK and d.action is Action.KEEP
    # the way back crossing ahead of a vessel crossing from starboard (to the own port side, on the course back)
    ahead = Target("o", 300.0, 0.0, 0.0, 2.0)
    xing = Target("c", -300.0, -250.0, D(90.0), 2.0)    # passing 121 m off the course back, ahead of her
    assert crosses_ahead(BACK, xing, S) and decide(BACK, [ahead, xing], with_margin(S)).action is Action.KEEP
    svc = _Svc()
    svc._slowing = True
    d, flown = asyncio.run(svc._decide_with_return(MISSION, BACK, [ahead, xing], S, 10.0))
    assert flown != BACK
