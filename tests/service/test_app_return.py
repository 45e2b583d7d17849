"""Handing back past the leg's waypoint: the next mission item is made current first (service.app_return).

Rover's AR_WPNav counts a waypoint reached within WP_RADIUS or once past the finish line through it,
square to the leg; resumed on a waypoint the avoidance carried the boat past, AUTO restarts the leg
from where the boat is and turns back for it.  The oracle here is that rule, written out: advance
exactly when the boat is abreast of / past the waypoint (within the capture distance of the finish
line) and off the leg, or past it on the leg; never for the last item or an unknown mission.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from service.app_return import MAV_CMD_DO_SET_MISSION_CURRENT, ReturnToLeg
from service.guidance import SetMode, StatusText
from service.returnleg import Leg

CAPTURE_M = 15.0
AUTO = SetMode(10, "AUTO", 1)


class _Link:
    def __init__(self):
        self.commands: list[tuple] = []

    def send_command_long(self, command, params=(), confirmation=0):
        self.commands.append((command, tuple(params)))


class _Svc(ReturnToLeg):
    """Just the state ``_advance_past_waypoint`` reads (the service's attributes)."""

    def __init__(self, north_m, east_m, item=(1, 2), leg=Leg(0.0, 0.0, 0.0, 800.0, 0.0)):
        self.leg, self._leg_item, self._advanced_from = leg, item, None
        self.link = _Link()
        self.texts: list[str] = []
        self.stats = SimpleNamespace(mission_advances=0)
        self.cfg = SimpleNamespace(guidance=SimpleNamespace(return_capture_m=CAPTURE_M))
        own = SimpleNamespace(north_m=north_m, east_m=east_m)
        self.ownship = SimpleNamespace(state_at=lambda t: own)

    def now_s(self):
        return 100.0

    def _execute(self, cmds):
        self.texts += [c.text for c in cmds if isinstance(c, StatusText)]


def oracle(north_m, east_m, seq, total, leg_end_n=800.0):
    """From the rule: past the finish line (to go <= 0), or abreast of it (to go <= capture) off the
    leg; a next item must exist (seq < total; MAVLink: on the last item seq == total)."""
    to_go = leg_end_n - north_m
    off = abs(east_m) > CAPTURE_M
    passed = to_go <= 0.0 or (to_go <= CAPTURE_M and off)
    return passed and 0 < seq < total < 65535


@pytest.mark.parametrize("north_m, east_m", [
    (700.0, 150.0), (784.0, 150.0), (785.0, 150.0), (786.0, 150.0), (800.0, 150.0), (900.0, -150.0),
    (790.0, 10.0), (800.0, 10.0), (801.0, 0.0), (799.0, 0.0), (500.0, 0.0)])
@pytest.mark.parametrize("seq, total", [(1, 2), (2, 2), (1, 0), (3, 7), (0, 2)])
def test_advances_exactly_when_the_rule_says(north_m, east_m, seq, total):
    svc = _Svc(north_m, east_m, item=(seq, total))
    svc._advance_past_waypoint(AUTO)
    want = oracle(north_m, east_m, seq, total)
    assert svc.link.commands == ([(MAV_CMD_DO_SET_MISSION_CURRENT, (seq + 1,))] if want else [])
    assert svc.stats.mission_advances == int(want)
    if want:
        assert svc.texts == [f"COLAV: WP {seq} passed abeam, on to WP {seq + 1}"]


def test_once_per_item_and_only_for_auto():
    svc = _Svc(850.0, 150.0)
    svc._advance_past_waypoint(SetMode(4, "HOLD", 1))          # handing back to another mode: no
    assert svc.link.commands == []
    svc._advance_past_waypoint(AUTO)
    svc._advance_past_waypoint(SetMode(10, "AUTO", 2))         # the SET_MODE retry: not again
    assert svc.link.commands == [(MAV_CMD_DO_SET_MISSION_CURRENT, (2,))]


def test_nothing_without_a_known_leg_end_item_or_own_ship():
    for svc in (_Svc(850.0, 150.0, item=None), _Svc(850.0, 150.0, leg=Leg(0.0, 0.0, 0.0)),
                _Svc(850.0, 150.0, leg=None)):
        svc._advance_past_waypoint(AUTO)
        assert svc.link.commands == []
    svc = _Svc(850.0, 150.0)
    svc.ownship = SimpleNamespace(state_at=lambda t: None)
    svc._advance_past_waypoint(AUTO)
    assert svc.link.commands == []


def test_a_leg_in_any_direction():
    """The finish line is square to the leg, whatever its course (a leg to the south-west here)."""
    c = math.radians(225.0)
    end = (800.0 * math.cos(c), 800.0 * math.sin(c))
    leg = Leg(0.0, 0.0, c, *end)
    side = (-150.0 * math.sin(c), 150.0 * math.cos(c))             # 150 m to starboard of the leg
    before = _Svc(700.0 * math.cos(c) + side[0], 700.0 * math.sin(c) + side[1], leg=leg)
    after = _Svc(810.0 * math.cos(c) + side[0], 810.0 * math.sin(c) + side[1], leg=leg)
    before._advance_past_waypoint(AUTO)
    after._advance_past_waypoint(AUTO)
    assert before.link.commands == [] and after.link.commands == [(MAV_CMD_DO_SET_MISSION_CURRENT, (2,))]


# -- the return straight for the waypoint: the helm goes back only when clear and steady on it ---------

class _Engaged(ReturnToLeg):
    """An engaged service 250 m off a northbound leg whose waypoint is 150 m ahead (so the return is
    straight for the waypoint), with a decide() that says KEEP (clear) or AVOID for every velocity."""

    def __init__(self, own_course_deg, clear=True):
        from service.guidance import State
        self.guidance = SimpleNamespace(state=State.AVOID)
        self.reference = (0.0, 5.0)
        self.leg = Leg(0.0, 0.0, 0.0, 800.0, 0.0)
        self.cfg = SimpleNamespace(guidance=SimpleNamespace(return_intercept_deg=30.0, return_capture_m=CAPTURE_M,
                                                            replan_reference="mission"))
        self.own = SimpleNamespace(north_m=650.0, east_m=250.0, course_rad=math.radians(own_course_deg),
                                   speed_mps=5.0)
        self.clear, self.asked = clear, []

    async def _call_decide(self, own, targets, settings, t_s):
        from service.decision.types import Action
        self.asked.append(round(math.degrees(own.course_rad) % 360.0, 1))
        return SimpleNamespace(action=Action.KEEP if self.clear else Action.AVOID, memory=None)

    async def _rejoin_clear(self, *a):
        raise AssertionError("straight for the waypoint: no rejoin probe (the next leg is AUTO's)")


@pytest.mark.parametrize("own_course_deg, clear, handed_back", [
    (301.0, True, True),        # steady on the waypoint course (bearing 301 deg)
    (292.0, True, True), (310.0, True, True),       # within 10 deg of it
    (289.0, True, False), (313.0, True, False),     # still turning onto it: the service keeps the helm
    (30.0, True, False),
    (301.0, False, False),      # not clear: never
])
def test_hand_back_on_the_waypoint_course_only_when_clear_and_steady(own_course_deg, clear, handed_back):
    import asyncio
    import dataclasses

    svc = _Engaged(own_course_deg, clear)
    own = dataclasses.make_dataclass("O", ["north_m", "east_m", "course_rad", "speed_mps"])(
        svc.own.north_m, svc.own.east_m, svc.own.course_rad, svc.own.speed_mps)
    ref, back = svc._reference_own(own)
    brg = math.degrees(math.atan2(-250.0, 150.0)) % 360.0
    assert svc._to_waypoint and math.degrees(back.course_rad) == pytest.approx(brg)
    assert math.degrees(ref.course_rad) == pytest.approx(0.0)          # decided at the mission velocity
    decision, used = asyncio.run(svc._decide_with_return(ref, back, [], None, 0.0))
    assert svc._on_track is handed_back
    assert (used is back) is clear and svc.asked == ([0.0, round(brg, 1)] if clear else [0.0])
