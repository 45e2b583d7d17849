"""Handing back past the leg's waypoint: the next mission item is made current first (service.app_return).

Rover's AR_WPNav counts a waypoint reached within WP_RADIUS or once past the finish line through it,
square to the leg; resumed on a waypoint the avoidance carried the boat past, AUTO restarts the leg
from where the boat is and turns back for it.  The oracle here is that rule, written out: advance
exactly when the boat is abreast of / past the waypoint (within the capture distance of the finish
line) and off the leg, or past it on the leg; never for the last item or an unknown mission.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import pytest

from service.app_return import MAV_CMD_DO_SET_MISSION_CURRENT, ReturnToLeg, with_margin
from service.decision.types import DecisionSettings
from service.guidance import SetMode, StatusText
from service.returnleg import Leg

CAPTURE_M = 15.0
AUTO = SetMode(10, "AUTO", 1)
_SETTINGS = DecisionSettings(min_speed_mps=0.0)      # the cycle's settings, handed to every decide()
_MARGIN = with_margin(_SETTINGS)                      # ... widened for the way back (the return, the rejoin)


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
    (790.0, 10.0), (800.0, 10.0), (801.0, 0.0), (799.0, 0.0), (500.0, 0.0),
    (790.0, CAPTURE_M), (790.0, -CAPTURE_M), (790.0, CAPTURE_M + 0.01)])       # the capture edge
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

@dataclasses.dataclass(frozen=True)
class _ScriptedDecision:
    """What the scripted decide() says (the fields ReturnToLeg reads; a dataclass: it adds a hold)."""
    action: object
    memory: object = None
    extra: dict = dataclasses.field(default_factory=dict)


class _Engaged(ReturnToLeg):
    """An engaged service 250 m off a northbound leg whose waypoint is 150 m ahead (so the return is
    straight for the waypoint), with a decide() that says KEEP (clear) or AVOID for every velocity."""

    def __init__(self, own_course_deg, clear=True):
        from service.guidance import State
        self.guidance = SimpleNamespace(state=State.AVOID, setpoint=None)
        self.reference = (0.0, 5.0)
        self.leg = Leg(0.0, 0.0, 0.0, 800.0, 0.0)
        self.cfg = SimpleNamespace(guidance=SimpleNamespace(return_intercept_deg=30.0, return_capture_m=CAPTURE_M,
                                                            replan_reference="mission"))
        self.own = SimpleNamespace(north_m=650.0, east_m=250.0, course_rad=math.radians(own_course_deg),
                                   speed_mps=5.0)
        self.clear, self.asked, self.seen = clear, [], []
        self._leg_item, self._slowing = (3, 5), False          # not the mission's last item
        self._arrived_stand_on = False

    async def _call_decide(self, own, targets, settings, t_s):
        from service.decision.types import Action
        assert targets == ["the targets"] and settings in (_SETTINGS, _MARGIN) and t_s == 12.5   # passed through
        self.seen.append(settings)
        self.asked.append(round(math.degrees(own.course_rad) % 360.0, 1))
        return _ScriptedDecision(Action.KEEP if self.clear else Action.AVOID)

    async def _rejoin_clear(self, *a):
        raise AssertionError("straight for the waypoint: no rejoin probe (the next leg is AUTO's)")

    def _port_return_waits(self, *a):       # (the scripted decide() stands for the traffic: no vessel)
        return False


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
    assert ref.speed_mps == 5.0 and back.speed_mps == 5.0                  # the mission speed, both
    decision, used = asyncio.run(svc._decide_with_return(ref, back, ["the targets"], _SETTINGS, 12.5, own))
    assert svc._on_track is handed_back
    assert (used is back) is clear and svc.asked == ([0.0, round(brg, 1)] if clear else [0.0])
    assert svc.seen == ([_SETTINGS, _MARGIN] if clear else [_SETTINGS])     # the return: with the margin


class _Gated(_Engaged):
    """``_Engaged`` with real settings and decide() scripted as a vessel whose CPA on the way back is
    ``dcpa_m`` off, ``tcpa_s`` ahead: a risk when inside the settings' gates."""

    def __init__(self, own_course_deg, dcpa_m, tcpa_s):
        super().__init__(own_course_deg, True)
        self.dcpa_m, self.tcpa_s, self.seen = dcpa_m, tcpa_s, []

    async def _call_decide(self, own, targets, settings, t_s):
        from service.decision.types import Action
        self.seen.append(settings)
        self.asked.append(round(math.degrees(own.course_rad) % 360.0, 1))
        risk = self.dcpa_m < settings.dcpa_threshold_m and 0.0 <= self.tcpa_s <= settings.tcpa_threshold_s
        return SimpleNamespace(action=Action.AVOID if risk else Action.KEEP, memory=None, feasible=False,
                               assessments=())


@pytest.mark.parametrize("dcpa_m, tcpa_s, handed_back", [
    (105.0, 60.0, True),      # outside the 100 m gate: handed back (the DCPA gate is not widened)
    (99.0, 60.0, False),      # inside it: kept
    (20.0, 320.0, False),     # CPA beyond the 300 s gate, within it widened (330 s): kept
    (20.0, 331.0, True),
])
def test_the_way_back_must_be_clear_with_the_release_margin(dcpa_m, tcpa_s, handed_back):
    """Session 14: the helm goes back only when the course back is clear with the risk gate's TCPA and
    the horizon widened by ``clear_margin_frac`` - hysteresis in time, so a vessel closing slowly just
    beyond the time gates at the hand-back is not a risk again a few cycles later (random-0-0187).
    The DCPA gate stays; the mission-velocity decision (the avoidance itself) keeps the plain gates."""
    import asyncio
    import dataclasses

    from service.app_return import with_margin
    from service.decision.types import DecisionSettings
    s = DecisionSettings()
    svc = _Gated(301.0, dcpa_m, tcpa_s)
    svc.asked = []
    own = dataclasses.make_dataclass("O", ["north_m", "east_m", "course_rad", "speed_mps"])(
        svc.own.north_m, svc.own.east_m, svc.own.course_rad, svc.own.speed_mps)
    ref, back = svc._reference_own(own)
    decision, used = asyncio.run(svc._decide_with_return(ref, back, ["the targets"], s, 12.5, own))
    assert svc.seen[0] is s                                           # the avoidance: the plain gates
    if len(svc.seen) > 1:
        m = svc.seen[1]
        assert m == with_margin(s) and m.dcpa_threshold_m == s.dcpa_threshold_m
        assert m.tcpa_threshold_s == pytest.approx(330.0) and m.horizon_s == pytest.approx(330.0)
    assert svc._on_track is handed_back and (used is back) is handed_back


# -- the leg taken at takeover, the rejoin probe, "clear" (mutation testing: written from the docstrings) --

def _decision(action, active=None):
    from service.decision.types import Action
    mem = None if active is None else SimpleNamespace(active=active)
    return SimpleNamespace(action=getattr(Action, action), memory=mem)


def test_clear_is_keep_with_nothing_remembered():
    from service.app_return import _clear
    assert _clear(_decision("KEEP")) and _clear(_decision("KEEP", active=False))
    assert not _clear(_decision("KEEP", active=True))
    for a in ("AVOID", "STAND_ON", "EMERGENCY"):
        assert not _clear(_decision(a)) and not _clear(_decision(a, active=False))


class _Taking(ReturnToLeg):
    def __init__(self, nav=None, item=None):
        self._nav, self._mission_item = nav, item
        self.reference = self.leg = self._leg_item = None


def test_take_leg_ends_at_the_fresh_waypoint_and_remembers_its_item():
    own = SimpleNamespace(north_m=100.0, east_m=-50.0, course_rad=math.radians(30.0), speed_mps=4.5)
    t = 500.0
    svc = _Taking(nav=(t - 2.9, 400.0, math.radians(40.0), 0.5), item=(t - 4.9, 3, 5))
    svc._take_leg(own, t)
    assert svc.reference == (own.course_rad, 4.5)
    leg = svc.leg
    # 10 deg off the bearing to the waypoint: the leg is the line to it
    assert (leg.north_m, leg.east_m) == (100.0, -50.0) and leg.course_rad == pytest.approx(math.radians(40.0))
    assert leg.end_north_m == pytest.approx(100.0 + 400.0 * math.cos(math.radians(40.0)))
    assert leg.end_east_m == pytest.approx(-50.0 + 400.0 * math.sin(math.radians(40.0)))
    assert svc._leg_item == (3, 5)
    for nav, item in (((t - 3.1, 400.0, 0.7, 0.7), (t, 3, 5)),       # stale NAV_CONTROLLER_OUTPUT: no end
                      ((t, 0.0, 0.7, 0.7), (t, 3, 5)),               # no distance: no end
                      (None, (t, 3, 5))):
        svc = _Taking(nav=nav, item=item)
        svc._take_leg(own, t)
        assert svc.leg.end_north_m is None and svc.leg.end_east_m is None and svc._leg_item is None
    svc = _Taking(nav=(t, 400.0, 0.7, 0.7), item=(t - 5.0, 3, 5))    # 5 s old: still fresh
    svc._take_leg(own, t)
    assert svc._leg_item == (3, 5)
    svc = _Taking(nav=(t, 400.0, 0.7, 0.7), item=(t - 5.1, 3, 5))    # stale MISSION_CURRENT: no item
    svc._take_leg(own, t)
    assert svc.leg.end_north_m is not None and svc._leg_item is None


class _Rejoining(ReturnToLeg):
    def __init__(self, clear=True):
        self.reference = (0.0, 5.0)                               # the mission: north at 5 m/s
        self.leg = Leg(0.0, 0.0, 0.0)
        self.cfg = SimpleNamespace(guidance=SimpleNamespace(return_capture_m=CAPTURE_M))
        self.clear, self.asked = clear, []

    async def _call_decide(self, own, targets, settings, t_s):
        self.asked.append((own, targets))
        return _decision("KEEP" if self.clear else "AVOID")


def _rejoin(svc, back):
    """``_rejoin_clear`` for the return velocity ``back`` and one target 1 km north going 060 at 2 m/s."""
    import asyncio
    import dataclasses
    V = dataclasses.make_dataclass("V", ["north_m", "east_m", "course_rad", "speed_mps"])
    return asyncio.run(svc._rejoin_clear(V(*back), [V(1000.0, 0.0, math.radians(60.0), 2.0)], _SETTINGS, 0.0))


def test_rejoin_probe_asks_about_the_mission_course_where_the_return_meets_the_leg():
    svc = _Rejoining()
    c = math.radians(-30.0)
    assert _rejoin(svc, (200.0, 115.0, c, 5.0)) is True            # 100 m to close at 2.5 m/s: 40 s
    (own, (tgt,)), = svc.asked
    assert own.course_rad == 0.0 and own.speed_mps == 5.0           # the mission velocity ...
    assert own.east_m == pytest.approx(CAPTURE_M) and own.north_m == pytest.approx(200.0 + 5.0 * math.cos(c) * 40.0)
    assert tgt.east_m == pytest.approx(2.0 * math.sin(math.radians(60.0)) * 40.0)            # ... targets moved on
    assert tgt.north_m == pytest.approx(1000.0 + 2.0 * math.cos(math.radians(60.0)) * 40.0)
    assert _rejoin(_Rejoining(clear=False), (200.0, 115.0, c, 5.0)) is False


def test_rejoin_probe_passes_the_settings_and_the_time_through():
    import asyncio
    import dataclasses
    V = dataclasses.make_dataclass("V", ["north_m", "east_m", "course_rad", "speed_mps"])
    seen = []

    class _Seeing(_Rejoining):
        async def _call_decide(self, own, targets, settings, t_s):
            seen.append((settings, t_s))
            return _decision("KEEP")

    svc = _Seeing()
    back = V(200.0, 115.0, math.radians(-30.0), 5.0)
    assert asyncio.run(svc._rejoin_clear(back, [], _SETTINGS, 12.5)) is True
    assert seen == [(_MARGIN, 12.5)]                 # the settings widened by the release margin


def test_an_intercept_is_flown_only_when_the_mission_course_is_clear_where_it_meets_the_leg():
    """Off the leg on an intercept (not straight for the waypoint): the return course is used when
    it is clear and the rejoin probe says the mission course is clear there too - three decisions,
    the last at the mission velocity on the leg; with the probe not clear, the mission velocity."""
    import asyncio
    import dataclasses
    V = dataclasses.make_dataclass("V", ["north_m", "east_m", "course_rad", "speed_mps"])
    for probe_clear in (True, False):
        asked = []

        class _Intercepting(_Rejoining):
            async def _call_decide(self, own, targets, settings, t_s):
                asked.append((own.course_rad, settings, t_s))
                return _decision("KEEP" if (probe_clear or len(asked) < 3) else "AVOID")

        svc = _Intercepting()
        svc._to_waypoint, svc._on_track, svc._slowing, svc._leg_item = False, False, False, (3, 5)
        svc._arrived_stand_on = False
        ref, back = V(200.0, 115.0, 0.0, 5.0), V(200.0, 115.0, math.radians(-30.0), 5.0)
        d, used = asyncio.run(svc._decide_with_return(ref, back, [], _SETTINGS, 12.5))
        assert (used is back) is probe_clear and (used is ref) is not probe_clear
        assert [a[0] for a in asked] == [0.0, math.radians(-30.0), 0.0]
        assert [a[1:] for a in asked] == [(_SETTINGS, 12.5), (_MARGIN, 12.5), (_MARGIN, 12.5)]
        assert svc._on_track is False


def test_rejoin_probe_on_the_leg_or_never_meeting_it():
    svc = _Rejoining()
    assert _rejoin(svc, (200.0, 10.0, math.radians(-30.0), 5.0)) is True and svc.asked == []   # already on it
    assert _rejoin(svc, (200.0, 115.0, math.radians(30.0), 5.0)) is False and svc.asked == []  # heading away


def test_no_return_course_when_the_intercept_is_off():
    """``guidance.return_intercept_deg = 0`` turns the return off: no return course is asked about."""
    import dataclasses
    svc = _Engaged(301.0)
    svc.cfg.guidance.return_intercept_deg = 0.0
    own = dataclasses.make_dataclass("O", ["north_m", "east_m", "course_rad", "speed_mps"])(650.0, 250.0, 1.0, 5.0)
    ref, back = svc._reference_own(own)
    assert back is None and svc._on_track and not svc._to_waypoint


# -- TRANSIT: decided at the course AUTO is turning to ----------------------------------------------------

class _Transit(ReturnToLeg):
    def __init__(self, nav, state=None):
        from service.guidance import State
        self._intent, self.t = (None if nav is None else (nav[0], nav[3], math.radians(10.0))), 100.0
        self.guidance = SimpleNamespace(state=state or State.TRANSIT, setpoint=None)
        self.settings = SimpleNamespace(safety_radius_m=50.0)
        self.reference = self.leg = None

    def now_s(self):
        return self.t


def _own(course_deg):
    from service.decision.types import OwnShip
    return OwnShip(north_m=0.0, east_m=0.0, course_rad=math.radians(course_deg), speed_mps=4.0)


def _tgt(north_m, east_m):
    return SimpleNamespace(north_m=north_m, east_m=east_m)


def test_transit_mid_turn_decides_at_the_autopilots_desired_course():
    """AUTO turning back to its waypoint (desired course 180, boat swinging through 090): decide() is
    asked about 180 at the present speed and position; within 10 deg of it (steady, or converging onto
    its line), about the course over ground."""
    svc = _Transit(nav=(99.0, 60.0, math.radians(185.0), math.radians(180.0)))
    ref, back = svc._reference_own(_own(90.0), [_tgt(300.0, 300.0)])
    assert back is None and math.degrees(ref.course_rad) == pytest.approx(180.0)
    assert (ref.north_m, ref.east_m, ref.speed_mps) == (0.0, 0.0, 4.0)
    for course in (171.0, 189.0):                       # steady on it: the actual course
        ref, _ = svc._reference_own(_own(course), [_tgt(300.0, 300.0)])
        assert math.degrees(ref.course_rad) == pytest.approx(course)
    for course in (168.0, 192.0):
        ref, _ = svc._reference_own(_own(course), [])
        assert math.degrees(ref.course_rad) == pytest.approx(180.0)


def test_transit_mid_turn_keeps_the_actual_course_near_a_target_stale_output_or_engaged():
    from service.guidance import State
    nav = (99.0, 60.0, math.radians(185.0), math.radians(180.0))
    svc = _Transit(nav)
    ref, _ = svc._reference_own(_own(90.0), [_tgt(100.0, 100.0)])          # 141 m < 3 R: the actual course
    assert math.degrees(ref.course_rad) == pytest.approx(90.0)
    ref, _ = svc._reference_own(_own(90.0), [_tgt(120.0, 100.0)])          # 156 m: the desired one
    assert math.degrees(ref.course_rad) == pytest.approx(180.0)
    svc.t = 99.0 + 2.6                                                       # NAV_CONTROLLER_OUTPUT 2.6 s old
    ref, _ = svc._reference_own(_own(90.0), [])
    assert math.degrees(ref.course_rad) == pytest.approx(90.0)
    svc.t = 99.0 + 2.4
    ref, _ = svc._reference_own(_own(90.0), [])
    assert math.degrees(ref.course_rad) == pytest.approx(180.0)
    for st in (State.STANDBY, State.RESUMING, State.OVERRIDE):               # only while AUTO has the helm
        ref, _ = _Transit(nav, st)._reference_own(_own(90.0), [])
        assert math.degrees(ref.course_rad) == pytest.approx(90.0)
    ref, _ = _Transit(None)._reference_own(_own(90.0), [])
    assert math.degrees(ref.course_rad) == pytest.approx(90.0)


# -- the last waypoint with the way to it not yet clear: slacken speed (Rule 8(e)) --------------------------

class _Final(_Engaged):
    """``_Engaged`` on the mission's last item, with decide() scripted per (course, speed):
    ``verdicts`` maps (course_deg, speed_mps) to "clear", "keep" (KEEP, an encounter still remembered)
    or "avoid"; anything else is "keep"."""

    def __init__(self, verdicts, item=(1, 1)):
        super().__init__(0.0)
        self._leg_item, self.verdicts = item, verdicts
        self.stats = SimpleNamespace(slow_approach_cycles=0)
        self.times = set()

    async def _call_decide(self, own, targets, settings, t_s):
        from service.decision.types import Action
        key = (round(math.degrees(own.course_rad) % 360.0), round(own.speed_mps, 2))
        self.asked.append(key)
        self.times.add(t_s)
        assert settings is _SETTINGS or settings == _MARGIN              # passed through (seed 26)
        v = self.verdicts.get(key, "keep")
        return SimpleNamespace(action=Action.AVOID if v == "avoid" else Action.KEEP,
                               memory=SimpleNamespace(active=v != "clear"), name=v, key=key, assessments=())


def _final_cycle(svc):
    import asyncio
    from service.decision.types import OwnShip
    own = OwnShip(north_m=svc.own.north_m, east_m=svc.own.east_m, course_rad=svc.own.course_rad, speed_mps=5.0)
    ref, back = svc._reference_own(own)
    d, used = asyncio.run(svc._decide_with_return(ref, back, ["the targets"], _SETTINGS, 12.5, own))
    return d, used


WP_DEG = round(math.degrees(math.atan2(-250.0, 150.0)) % 360.0)      # the course straight for the waypoint


def test_last_waypoint_not_clear_at_full_speed_slows_on_the_course_for_it():
    svc = _Final({(WP_DEG, 2.5): "clear"})
    d, used = _final_cycle(svc)
    assert d.key == (WP_DEG, 2.5) and used.speed_mps == 2.5 and not svc._on_track      # helm kept
    assert svc.asked == [(0, 5.0), (WP_DEG, 2.5)] and svc._slowing and svc.stats.slow_approach_cycles == 1
    assert svc.times == {12.5}                                       # every probe asked about now
    _final_cycle(svc)
    assert svc.stats.slow_approach_cycles == 2                       # every slowed cycle counted
    svc = _Final({(WP_DEG, 1.25): "clear"})
    d, _ = _final_cycle(svc)
    assert d.key == (WP_DEG, 1.25) and svc.asked == [(0, 5.0), (WP_DEG, 2.5), (WP_DEG, 1.25)]


def test_last_waypoint_blocked_waits_at_the_slowest_speed_that_needs_no_avoidance():
    """Nothing slow is clear: on the course for the waypoint at the slowest speed needing no avoidance,
    else on the parallel leg; once slowed, else stopped; else the mission velocity's decision."""
    svc = _Final({})
    d, used = _final_cycle(svc)
    assert d.key == (WP_DEG, 1.25) and not svc._on_track and svc._slowing
    assert svc.stats.slow_approach_cycles == 1
    d, _ = _final_cycle(svc)                                         # still waiting: every cycle counted
    assert d.key == (WP_DEG, 1.25) and svc.stats.slow_approach_cycles == 2
    svc = _Final({(WP_DEG, 1.25): "avoid"})
    d, _ = _final_cycle(svc)
    assert d.key == (WP_DEG, 2.5)
    svc = _Final({(WP_DEG, 1.25): "avoid", (WP_DEG, 2.5): "avoid", (0, 1.25): "avoid"})
    d, used = _final_cycle(svc)
    assert d.key == (0, 2.5) and used.course_rad == 0.0
    blocked = {(WP_DEG, 1.25): "avoid", (WP_DEG, 2.5): "avoid", (0, 1.25): "avoid", (0, 2.5): "avoid"}
    svc = _Final(blocked)
    d, used = _final_cycle(svc)
    assert d.key == (0, 5.0) and used.speed_mps == 5.0 and not svc._slowing      # never slowed: no stop
    assert (WP_DEG, 0.0) not in svc.asked
    svc = _Final(blocked)
    svc._slowing = True                                              # slowed already: all way off
    d, used = _final_cycle(svc)
    assert d.key == (WP_DEG, 0.0) and used.speed_mps == 0.0 and svc._slowing
    svc = _Final({**blocked, (WP_DEG, 0.0): "avoid"})
    svc._slowing = True
    d, _ = _final_cycle(svc)
    assert d.key == (0, 5.0) and not svc._slowing


def test_full_speed_return_clear_hands_back_without_slowing():
    svc = _Final({(0, 5.0): "clear", (WP_DEG, 5.0): "clear"})
    svc.own.course_rad = math.radians(WP_DEG)                        # steady on it
    d, used = _final_cycle(svc)
    assert d.key == (WP_DEG, 5.0) and svc._on_track and not svc._slowing and svc.stats.slow_approach_cycles == 0


def test_no_slowing_for_an_intermediate_waypoint_or_a_threat_at_the_mission_velocity():
    svc = _Final({}, item=(3, 5))                                      # AUTO goes on past it: not the last
    d, _ = _final_cycle(svc)
    assert d.key == (0, 5.0) and svc.asked == [(0, 5.0)]
    svc = _Final({(0, 5.0): "avoid", (WP_DEG, 2.5): "clear"})        # a threat: the avoidance, not a slow-down
    d, _ = _final_cycle(svc)
    assert d.key == (0, 5.0) and svc.asked == [(0, 5.0)]
    svc._slowing = True                                               # ... unless already slowed for it
    d, _ = _final_cycle(svc)
    assert d.key == (WP_DEG, 2.5)
    svc = _Final({}, item=None)                                       # the item not known: as the last
    d, _ = _final_cycle(svc)
    assert d.key == (WP_DEG, 1.25)


def test_hand_back_notes_the_course_for_the_waypoint_as_autos_intent():
    """Until AUTO's first NAV_CONTROLLER_OUTPUT, TRANSIT decides at the course straight for the leg's
    waypoint from where the boat was handed back (Rover restarts the leg from there); the leg's course
    when the waypoint is not known."""
    import dataclasses
    from service.guidance import State
    from service.decision.types import OwnShip
    svc = _Transit(None)
    svc.leg = Leg(0.0, 0.0, 0.0, 400.0, 100.0)
    own = OwnShip(north_m=100.0, east_m=200.0, course_rad=math.radians(300.0), speed_mps=5.0)
    svc._note_hand_back(own, 100.0)
    assert svc._intent[0] == 100.0
    assert math.degrees(svc._intent[1]) == pytest.approx(math.degrees(math.atan2(-100.0, 300.0)) % 360.0)
    svc.guidance.state = State.TRANSIT
    ref, _ = svc._reference_own(own, [])
    assert math.degrees(ref.course_rad) == pytest.approx(math.degrees(math.atan2(-100.0, 300.0)) % 360.0)
    svc.leg = Leg(0.0, 0.0, math.radians(20.0))
    svc._note_hand_back(own, 101.0)
    assert svc._intent == (101.0, pytest.approx(math.radians(20.0)), 0.0)
    ref, _ = svc._reference_own(dataclasses.replace(own, course_rad=math.radians(22.0)), [])
    assert math.degrees(ref.course_rad) == pytest.approx(20.0)        # after a hand-back: even 2 deg off
    svc.leg = None
    svc._note_hand_back(own, 102.0)
    assert svc._intent[0] == 101.0                       # no leg: nothing noted


def test_no_slowing_farther_than_a_minute_from_the_last_waypoint():
    """800 m short of the waypoint and 600 m off the leg the return is straight for it, but a slow
    approach from there is following a slower vessel for a kilometre (random-0-0004)."""
    svc = _Final({})
    svc.own.north_m, svc.own.east_m = 0.0, 600.0
    d, _ = _final_cycle(svc)
    assert svc._to_waypoint and d.key[1] == 5.0 and len(svc.asked) == 1
    svc.own.north_m, svc.own.east_m = 560.0, 180.0               # 300 m (60 s at 5 m/s): slows
    d, _ = _final_cycle(svc)
    assert svc._to_waypoint and d.key[1] < 5.0


def test_past_the_last_waypoints_line_it_slows_however_far_off_but_paces_no_vessel():
    """Session 15: abreast of or past the waypoint (beyond the line through it square to the leg) the
    parallel leg leads away from it, however far off the leg (random-0-0375: 330 m off); slowed there,
    the parallel leg is taken only at the slowest speed, at which a vessel not much slower draws ahead
    (random-0-0505: at half speed it paced a 2.44 m/s ship for 130 s)."""
    svc = _Final({})
    svc.own.north_m, svc.own.east_m = 900.0, 400.0                  # 100 m past the line, 412 m from it
    back = round(math.degrees(math.atan2(-400.0, -100.0)) % 360.0)
    d, used = _final_cycle(svc)
    assert svc._to_waypoint and d.key == (back, 1.25) and svc._slowing      # slowed, on the way back
    pace = {(back, 2.5): "avoid", (back, 1.25): "avoid", (0, 1.25): "avoid"}
    svc = _Final(pace)
    svc.own.north_m, svc.own.east_m = 900.0, 400.0
    d, used = _final_cycle(svc)
    assert (0, 2.5) not in svc.asked and d.key == (0, 5.0) and not svc._slowing  # no half-speed parallel leg
    svc = _Final({k: v for k, v in pace.items() if k != (0, 1.25)})
    svc.own.north_m, svc.own.east_m = 900.0, 400.0
    d, used = _final_cycle(svc)
    assert d.key == (0, 1.25) and used.course_rad == 0.0              # the slowest one: taken
    svc = _Final(pace)                                                # 1 m short of the line, 412 m off:
    svc.own.north_m, svc.own.east_m = 799.0, 412.0                    # too far to slow at all
    d, _ = _final_cycle(svc)
    assert d.key == (0, 5.0) and len(svc.asked) == 1
    near = round(math.degrees(math.atan2(-250.0, 100.0)) % 360.0)   # within 300 m, short of the line:
    svc = _Final({(near, 2.5): "avoid", (near, 1.25): "avoid", (0, 1.25): "avoid"})
    svc.own.north_m, svc.own.east_m = 700.0, 250.0                    # the half-speed parallel leg too
    d, _ = _final_cycle(svc)
    assert d.key == (0, 2.5)


class _Inputs:
    """The NAV_CONTROLLER_OUTPUT handling of ``service.app_inputs.InputHandlers`` on a stub service."""

    def __init__(self, state):
        from service.app_inputs import InputHandlers
        self.h = InputHandlers
        self.guidance = SimpleNamespace(state=state, setpoint=None)
        self.link = SimpleNamespace(target_component=1)
        self._nav = self._intent = None
        self.t = 50.0

    def now_s(self):
        return self.t

    def nav(self, nav_bearing_deg, comp=1):
        from protocols.mavlink import mav
        m = mav.MAVLink_nav_controller_output_message(0.0, 0.0, int(nav_bearing_deg), 90, 120, 0.0, 0.0, 0.0)
        m.get_srcComponent = lambda: comp
        self.h._on_mavlink(self, m, 0.0)


def test_nav_controller_output_is_autos_intent_in_transit_from_the_autopilot_only():
    from service.guidance import State
    svc = _Inputs(State.TRANSIT)
    svc.nav(200.0, comp=2)                                    # another component: not the autopilot's
    assert svc._nav is None and svc._intent is None
    svc.nav(200.0)
    assert svc._nav == (50.0, 120.0, pytest.approx(math.radians(90.0)), pytest.approx(math.radians(200.0)))
    assert svc._intent == (50.0, pytest.approx(math.radians(200.0)), pytest.approx(math.radians(10.0)))
    svc = _Inputs(State.AVOID)                                # engaged: AUTO is not steering
    svc.nav(200.0)
    assert svc._nav is None and svc._intent is None


def test_a_fresh_hand_back_intent_is_not_replaced_by_autos_first_report():
    """The course handed back on holds for NAV_FRESH_S (the boat is turning onto it, though within
    10 deg of AUTO's desired course: random-0-0034); after that AUTO's report replaces it."""
    from service.guidance import State
    svc = _Inputs(State.TRANSIT)
    svc._intent = (49.0, math.radians(98.0), 0.0)
    svc.nav(100.0)
    assert svc._intent == (49.0, math.radians(98.0), 0.0)
    svc.t = 49.0 + 2.6
    svc.nav(100.0)
    assert svc._intent == (51.6, pytest.approx(math.radians(100.0)), pytest.approx(math.radians(10.0)))


def test_each_advance_is_counted():
    svc = _Svc(850.0, 150.0, item=(1, 3))
    svc._advance_past_waypoint(AUTO)
    svc._leg_item = (2, 3)                                     # the next leg, its waypoint passed too
    svc._advance_past_waypoint(AUTO)
    assert svc.stats.mission_advances == 2
    assert svc.link.commands == [(MAV_CMD_DO_SET_MISSION_CURRENT, (2,)), (MAV_CMD_DO_SET_MISSION_CURRENT, (3,))]


def test_a_stale_reference_outside_an_avoidance_is_dropped_and_not_flown():
    """Back in TRANSIT (or STANDBY, OVERRIDE) the reference and leg of the last avoidance are forgotten
    and decide() is asked about the boat as it is: no return course."""
    from service.guidance import State
    for st in (State.TRANSIT, State.STANDBY, State.OVERRIDE):
        svc = _Engaged(301.0)
        svc.guidance.state = st
        svc._intent = None
        svc.settings = SimpleNamespace(safety_radius_m=50.0)
        svc.now_s = lambda: 12.5
        own = _own(301.0)
        ref, back = svc._reference_own(own, [])
        assert ref is own and back is None and svc.reference is None and svc.leg is None
    svc = _Engaged(301.0)
    svc.guidance.state, svc._intent = State.RESUMING, None     # handing back: kept until AUTO confirms
    ref, back = svc._reference_own(_own(301.0), [])
    assert back is None and svc.reference == (0.0, 5.0) and svc.leg is not None


def test_abreast_of_the_last_waypoint_off_the_leg_the_return_is_still_for_it():
    """issue 12, seed-25 triage: ``_reference_own`` tells ``return_plan`` that the leg's waypoint is the
    mission's last - abreast of it 60 m off the leg, the return is straight for it (west), not 'back on
    the leg' as for an intermediate waypoint (AUTO goes on past that one)."""
    from service.decision.types import OwnShip
    svc = _Engaged(0.0)
    own = OwnShip(north_m=800.0, east_m=60.0, course_rad=0.0, speed_mps=5.0)
    svc._leg_item = (1, 1)                                           # the last item
    _, back = svc._reference_own(own)
    assert svc._to_waypoint and not svc._on_track and math.degrees(back.course_rad) == pytest.approx(270.0)
    svc._leg_item = (3, 5)
    _, back = svc._reference_own(own)
    assert svc._on_track and not svc._to_waypoint and back is None


# -- issue 12, session 10: survivors of the whole-scope mutation run ---------------------------------

def test_the_log_says_where_the_leg_was_taken_and_which_item_was_advanced_to(caplog):
    """docs/service.md: the service's log lines are ``event=...`` key=value records an operator reads
    after a run: the reference velocity at the takeover, and each mission advance (from, to, to go)."""
    import logging
    own = SimpleNamespace(north_m=100.0, east_m=-50.0, course_rad=math.radians(30.0), speed_mps=4.5)
    with caplog.at_level(logging.INFO, logger="usv_colav.app"):
        _Taking(nav=(500.0, 400.0, 0.7, 0.7), item=(500.0, 3, 5))._take_leg(own, 500.0)
        svc = _Svc(810.0, 150.0, item=(3, 7))
        svc._advance_past_waypoint(AUTO)
    msgs = [r.getMessage() for r in caplog.records if r.name == "usv_colav.app"]
    assert msgs == ["event=reference course_deg=30.0 speed_mps=4.50 leg_course_deg=40.1",
                    "event=mission_advance from_seq=3 to_seq=4 to_go_m=-10"]


def test_no_advance_when_the_autopilot_says_it_has_no_mission():
    """MAVLink MISSION_CURRENT.total: UINT16_MAX (65535) "if no mission is present on the vehicle" - no
    next item to make current; a mission of 65534 items is one."""
    for total, want in ((65535, []), (65534, [(MAV_CMD_DO_SET_MISSION_CURRENT, (4,))])):
        svc = _Svc(810.0, 150.0, item=(3, total))
        svc._advance_past_waypoint(AUTO)
        assert svc.link.commands == want


def test_the_advance_judges_where_the_boat_is_now():
    """The own ship is taken at the service's time now (here: past the waypoint at t = 100 s; no state
    at any other time)."""
    svc = _Svc(810.0, 150.0)
    own = SimpleNamespace(north_m=810.0, east_m=150.0)
    svc.ownship = SimpleNamespace(state_at=lambda t: own if t == 100.0 else None)
    svc._advance_past_waypoint(AUTO)
    assert svc.link.commands == [(MAV_CMD_DO_SET_MISSION_CURRENT, (2,))]


def test_take_leg_at_the_edges_of_fresh_and_of_a_waypoint_one_metre_ahead():
    """NAV_CONTROLLER_OUTPUT exactly NAV_LEG_FRESH_S (3 s) old is still fresh; a waypoint 1 m ahead
    (wp_dist is whole metres) ends the leg."""
    own = SimpleNamespace(north_m=0.0, east_m=0.0, course_rad=0.0, speed_mps=4.5)
    for nav in ((497.0, 400.0, 0.0, 0.0), (500.0, 1.0, 0.0, 0.0)):
        svc = _Taking(nav=nav, item=(500.0, 3, 5))
        svc._take_leg(own, 500.0)
        assert svc.leg.end_north_m == pytest.approx(nav[1]) and svc._leg_item == (3, 5)


def test_near_the_waypoint_is_a_minute_away_in_any_direction_or_past_its_line():
    """``_near_waypoint``: within 60 s at the mission speed (5 m/s: 300 m) of the leg's waypoint, the
    distance counting north and east alike - or abreast of it or past it, however far off the leg
    (session 15: random-0-0375 passed it 330 m off on the parallel leg and sailed on)."""
    svc = _Engaged(0.0)
    svc.leg = Leg(0.0, 0.0, math.radians(90.0), 0.0, 1000.0)       # an eastbound leg, its waypoint 1 km east
    for n, e, near in ((0.0, 800.0, True), (290.0, 1000.0, True), (0.0, 600.0, False), (-250.0, 1150.0, True),
                       (400.0, 999.0, False), (-400.0, 999.0, False),      # 1 m short of the line, 400 m off
                       (400.0, 1000.0, True), (-400.0, 1000.0, True),      # on it
                       (0.0, 1350.0, True), (-900.0, 2000.0, True),        # past it
                       (400.0, 900.0, False)):
        assert svc._near_waypoint(SimpleNamespace(north_m=n, east_m=e, speed_mps=5.0)) is near, (n, e)
    svc.leg = Leg(0.0, 0.0, math.radians(90.0))                         # no waypoint known: never
    assert not svc._near_waypoint(SimpleNamespace(north_m=0.0, east_m=2000.0, speed_mps=5.0))


def test_rejoin_probe_is_asked_at_the_mission_speed_and_even_for_a_rejoin_within_a_second():
    """Where the return meets the leg the mission velocity is what AUTO will fly (5 m/s here), whatever
    the return speed; a return that meets the leg half a second on is probed like any other."""
    svc = _Rejoining()
    assert _rejoin(svc, (200.0, 115.0, math.radians(-30.0), 3.0)) is True
    (own, _), = svc.asked
    assert (own.course_rad, own.speed_mps) == (0.0, 5.0)
    assert _rejoin(_Rejoining(clear=False), (200.0, CAPTURE_M + 1.25, math.radians(-30.0), 5.0)) is False


def test_hand_back_on_a_leg_without_a_waypoint_notes_the_legs_course():
    """No waypoint known: AUTO's intent until its first report is the leg's course (here 100 deg)."""
    from service.decision.types import OwnShip
    svc = _Transit(None)
    svc.leg = Leg(0.0, 0.0, math.radians(100.0))
    svc._note_hand_back(OwnShip(north_m=10.0, east_m=20.0, course_rad=math.radians(120.0), speed_mps=5.0), 100.0)
    assert svc._intent == (100.0, pytest.approx(math.radians(100.0)), 0.0)


def test_transit_turn_is_judged_by_the_difference_of_courses_and_the_range_from_where_the_boat_is():
    """AUTO turning from 030 to 330 (60 deg to port): decided at 330.  The boat 1 km north-east of the
    origin with a vessel 100 m from her (not from the origin): the actual course."""
    from service.decision.types import OwnShip
    svc = _Transit(nav=(99.0, 60.0, 0.0, math.radians(330.0)))
    ref, _ = svc._reference_own(_own(30.0), [])
    assert math.degrees(ref.course_rad) == pytest.approx(330.0)
    there = OwnShip(north_m=1000.0, east_m=1000.0, course_rad=math.radians(90.0), speed_mps=4.0)
    svc = _Transit(nav=(99.0, 60.0, 0.0, math.radians(180.0)))
    for tgt in (_tgt(1100.0, 1000.0), _tgt(1000.0, 1100.0)):
        ref, _ = svc._reference_own(there, [tgt])
        assert math.degrees(ref.course_rad) == pytest.approx(90.0)


def test_engaged_both_velocities_asked_about_are_at_the_mission_speed_whatever_the_boat_makes():
    """Engaged and slowed to 2 m/s by the avoidance: the mission velocity and the return course are
    both asked about at the mission's 5 m/s (``replan_reference = "mission"``); a return intercept of
    only 1 deg is still a return course."""
    import dataclasses
    O = dataclasses.make_dataclass("O", ["north_m", "east_m", "course_rad", "speed_mps"])
    svc = _Engaged(301.0)
    ref, back = svc._reference_own(O(650.0, 250.0, math.radians(301.0), 2.0))
    assert ref.speed_mps == 5.0 and back is not None and back.speed_mps == 5.0
    svc.cfg.guidance.return_intercept_deg = 1.0
    svc.leg = Leg(0.0, 0.0, 0.0)                                   # no waypoint: an intercept of the line
    _, back = svc._reference_own(O(300.0, 250.0, 0.0, 5.0))
    assert back is not None and back.speed_mps == 5.0


class _FinalStrict(_Final):
    """``_Final`` whose decide() checks that every probe gets the cycle's targets and time."""

    async def _call_decide(self, own, targets, settings, t_s):
        assert targets == ["the targets"] and t_s == 12.5
        return await super()._call_decide(own, targets, settings, t_s)


def test_every_slow_approach_probe_is_about_the_cycles_targets_at_the_cycles_time():
    svc = _FinalStrict({(WP_DEG, 2.5): "clear"})
    d, used = _final_cycle(svc)
    assert used.speed_mps == 2.5
    svc = _FinalStrict({})                                          # nothing clear: the waits are probed
    d, used = _final_cycle(svc)
    assert used.speed_mps < 5.0
    svc._slowing = True
    d, used = _final_cycle(svc)
    assert used.speed_mps < 5.0


def test_the_port_return_waits_on_the_parallel_leg_for_a_vessel_crossing_from_port():
    """Rule 17(c) (service.decision.rule17c.port_return_waits): while the return to the leg would be a
    port turn towards a vessel crossing from port before her CPA, the mission course (the parallel
    leg) is flown and the return course is not even asked about; without her the return is flown."""
    import asyncio
    import dataclasses

    for waits in (True, False):
        svc = _Engaged(301.0)
        svc.stats = SimpleNamespace(port_return_waits=0, slow_approach_cycles=0)
        svc._port_return_waits = lambda *a, w=waits: w
        own = dataclasses.make_dataclass("O", ["north_m", "east_m", "course_rad", "speed_mps"])(
            svc.own.north_m, svc.own.east_m, svc.own.course_rad, svc.own.speed_mps)
        ref, back = svc._reference_own(own)
        decision, used = asyncio.run(svc._decide_with_return(ref, back, ["the targets"], _SETTINGS, 12.5, own))
        assert (used is ref) is waits and (used is back) is (not waits)
        assert svc.asked == ([0.0] if waits else [0.0, round(math.degrees(back.course_rad) % 360.0, 1)])
        assert svc.stats.port_return_waits == int(waits)
        assert svc._on_track is (not waits)         # handed back only when the return was flown
        assert decision.extra == ({"hold": "rule17c"} if waits else {})   # the operator hears the hold


@pytest.mark.parametrize("cog_deg, brg_deg, leg_deg", [
    (58.0, 60.0, 58.0), (57.1, 60.0, 57.1), (56.9, 60.0, 60.0), (55.0, 60.0, 60.0),   # within 3 deg: the course
    (62.9, 60.0, 62.9), (63.1, 60.0, 60.0), (1.0, 359.0, 1.0), (2.0, 358.0, 358.0),   # across north too
    (2.0, -2.0, 358.0),   # target_bearing is a signed int16 on the wire: the leg's course is compass
])
def test_take_leg_mid_swing_is_the_line_to_the_waypoint(cog_deg, brg_deg, leg_deg):
    """Within LEG_BEARING_TOL_RAD (3 deg) of the bearing to the waypoint the boat is running down its
    leg: the leg's course is its course over ground (the bearing is whole degrees); farther off it is
    swinging onto the leg (table3 at takeover: 055 for a 060 leg), and the leg is the line to the
    waypoint, the one AUTO steers for after the hand-back."""
    own = SimpleNamespace(north_m=0.0, east_m=0.0, course_rad=math.radians(cog_deg), speed_mps=5.0)
    svc = _Taking(nav=(500.0, 600.0, math.radians(brg_deg), 0.0), item=(500.0, 1, 2))
    svc._take_leg(own, 500.0)
    assert math.degrees(svc.leg.course_rad) == pytest.approx(leg_deg, abs=1e-9)
    assert svc.reference == (own.course_rad, 5.0)        # the mission velocity is still the one measured
    no_end = _Taking(nav=None, item=None)                   # no waypoint: the course over ground
    no_end._take_leg(own, 500.0)
    assert no_end.leg.course_rad == own.course_rad


def test_own_with_and_target_at_are_dataclasses_replace():
    """The hand-back's copies of the own ship and the targets (``_own_with`` / ``_target_at``) are the
    objects ``dataclasses.replace`` makes, every field, on random values (None headings and hints too)."""
    import dataclasses as _dc

    import numpy as _np

    from service import app_return as _ar
    from service.decision.types import Encounter, OwnShip, Target

    rng = _np.random.default_rng(8)
    for i in range(500):
        v = rng.normal(0.0, 100.0, 12).tolist()
        own = OwnShip(*v[:6], None if i % 3 == 0 else v[6])
        got = _ar._own_with(own, v[7], v[8], v[9], v[10])
        want = _dc.replace(own, north_m=v[7], east_m=v[8], course_rad=v[9], speed_mps=v[10])
        assert got == want and type(got) is OwnShip and repr(got) == repr(want)
        tg = Target(f"t{i}", *v[:6], None if i % 2 else list(Encounter)[i % len(Encounter)])
        got = _ar._target_at(tg, v[11], v[7])
        want = _dc.replace(tg, north_m=v[11], east_m=v[7])
        assert got == want and type(got) is Target and repr(got) == repr(want)


# -- the way back to the last waypoint not clear: avoid from it, not the parallel leg on (session 15) ----

def _assessment(tcpa_s, risk=True):
    from service.decision.types import Encounter, Role, Side, TargetAssessment
    return TargetAssessment("mmsi:1", Encounter.CROSSING_GIVE_WAY, Role.GIVE_WAY, Side.PORT, 300.0, 0.0, 0.0,
                            40.0, tcpa_s, risk, True)


class _WayBack(_Engaged):
    """``_Engaged`` whose decide() is clear at the mission velocity (the first call) and answers
    ``back_decision`` for the course back; on the mission's last item unless ``final`` is False."""

    def __init__(self, back_decision, final=True, north_m=650.0):
        super().__init__(301.0, True)
        self.own.north_m = north_m
        self.back_decision = back_decision
        self._leg_item = (5, 5) if final else (3, 5)
        self.stats = SimpleNamespace(return_avoid_cycles=0, slow_approach_cycles=0)

    async def _call_decide(self, own, targets, settings, t_s):
        from service.decision.types import Action
        self.seen.append(settings)
        self.asked.append(round(math.degrees(own.course_rad) % 360.0, 1))
        if len(self.asked) == 1:
            return SimpleNamespace(action=Action.KEEP, memory=None)
        return self.back_decision

    async def _rejoin_clear(self, *a):
        return True

    async def _slow_approach(self, *a, **k):
        return None                          # (near the waypoint: no slowed course clears either)


def _way_back(back_decision, **kw):
    import asyncio
    import dataclasses
    svc = _WayBack(back_decision, **kw)
    own = dataclasses.make_dataclass("O", ["north_m", "east_m", "course_rad", "speed_mps"])(
        svc.own.north_m, svc.own.east_m, svc.own.course_rad, svc.own.speed_mps)
    ref, back = svc._reference_own(own)
    decision, used = asyncio.run(svc._decide_with_return(ref, back, ["the targets"], _SETTINGS, 12.5, own))
    return svc, ref, back, decision, used


def _answer(action="AVOID", feasible=True, tcpas=(120.0,), risk=True, course_deg=280.0, speed_mps=5.0):
    from service.decision.types import Action
    return SimpleNamespace(action=getattr(Action, action), feasible=feasible, memory=None, speed_mps=speed_mps,
                           course_rad=math.radians(course_deg), assessments=tuple(_assessment(t, risk) for t in tcpas))


def _remembered(answer):
    answer.memory = SimpleNamespace(active=True)
    return answer


W = _SETTINGS.in_extremis_tcpa_s


@pytest.mark.parametrize("answer, flown", [
    (_answer(), True),                                     # a feasible avoidance, every threat > 60 s off
    (_answer(tcpas=(W + 0.01, 300.0)), True),
    (_answer(tcpas=(W,)), False),                          # one at the in-extremis window's edge: no
    (_answer(tcpas=(300.0, 12.0)), False),
    (_answer(tcpas=(-5.0, 120.0)), True),                  # past her CPA: no bar
    (_answer(tcpas=(0.0, 120.0)), True),
    (_answer(tcpas=(12.0,), risk=False), True),            # no risk: no bar
    (_answer(feasible=False), False),                      # infeasible, or not an avoidance: no
    (_answer("EMERGENCY"), False), (_answer("STAND_ON"), False),
    (_remembered(_answer("KEEP")), False),                 # KEEP, a vessel not yet past and clear: no
    # the course back is 301 deg, to port of the mission's 000 (at 5 m/s): an avoidance to port of the
    # mission course, or on it, is flown; one to starboard of it at the mission speed leads farther
    # off than the parallel leg (random-0-0034) - slowed, it lets the vessel between draw ahead (0536)
    (_answer(course_deg=330.0), True), (_answer(course_deg=359.9), True), (_answer(course_deg=0.0), True),
    (_answer(course_deg=0.1), False), (_answer(course_deg=30.0), False), (_answer(course_deg=170.0), False),
    (_answer(course_deg=30.0, speed_mps=6.0), False),
    (_answer(course_deg=30.0, speed_mps=4.99), True), (_answer(course_deg=7.0, speed_mps=3.25), True),
])
def test_the_way_back_not_clear_is_avoided_from_only_with_time_to_turn(answer, flown):
    svc, ref, back, decision, used = _way_back(answer)
    assert svc._to_waypoint and svc.asked == [0.0, 301.0]
    assert (decision is answer) is flown and (used is back) is flown
    assert used is (back if flown else ref)
    assert svc.stats.return_avoid_cycles == int(flown)
    assert svc._on_track is False                          # avoiding: not handed back


def test_not_before_the_last_waypoint_nor_on_an_intercept():
    svc, ref, back, decision, used = _way_back(_answer(), final=False)    # another waypoint follows
    assert used is ref and svc.stats.return_avoid_cycles == 0
    svc, ref, back, decision, used = _way_back(_answer(), north_m=100.0)  # 700 m short: an intercept
    assert not svc._to_waypoint and used is ref and svc.stats.return_avoid_cycles == 0


def test_the_way_back_side_rule_in_any_frame_and_its_edges():
    """``_avoid_on_the_way_back`` off a north-up frame (mutation round, session 15): the mission course
    090, the course back 030 (to port of it); an answer to port of the mission course is flown, one to
    starboard at the mission speed is not; a threat 0.5 s from her CPA bars it."""
    svc = SimpleNamespace(reference=(math.radians(90.0), 5.0), _to_waypoint=True, _final_leg=lambda: True)
    back = SimpleNamespace(course_rad=math.radians(30.0))
    fly = lambda answer: ReturnToLeg._avoid_on_the_way_back(svc, answer, back, _SETTINGS)   # noqa: E731
    assert fly(_answer(course_deg=60.0)) and fly(_answer(course_deg=10.0)) and fly(_answer(course_deg=90.0))
    assert not fly(_answer(course_deg=120.0)) and not fly(_answer(course_deg=200.0))
    assert fly(_answer(course_deg=120.0, speed_mps=3.0))
    assert not fly(_answer(course_deg=60.0, tcpas=(0.5,))) and fly(_answer(course_deg=60.0, tcpas=(-0.5,)))
    svc.reference = None                                              # no mission velocity: no side rule
    assert fly(_answer(course_deg=120.0))


def test_every_cycle_avoiding_from_the_way_back_is_counted():
    import asyncio
    import dataclasses
    svc = _WayBack(_answer())
    own = dataclasses.make_dataclass("O", ["north_m", "east_m", "course_rad", "speed_mps"])(
        svc.own.north_m, svc.own.east_m, svc.own.course_rad, svc.own.speed_mps)
    for n in (1, 2, 3):
        svc.asked = []
        ref, back = svc._reference_own(own)
        asyncio.run(svc._decide_with_return(ref, back, ["the targets"], _SETTINGS, 12.5, own))
        assert svc.stats.return_avoid_cycles == n


def test_the_waypoints_line_itself_counts_as_past_it():
    """On the line through the waypoint square to the leg (to go 0) the parallel leg slowed is taken
    only at the slowest speed; 0.5 m short of it, within 300 m, at half speed too."""
    for north_m, east_m, parallel in ((800.0, 400.0, [(0, 1.25)]), (799.5, 250.0, [(0, 1.25), (0, 2.5)])):
        back = round(math.degrees(math.atan2(-east_m, 800.0 - north_m)) % 360.0)
        svc = _Final({(back, 2.5): "avoid", (back, 1.25): "avoid", (0, 1.25): "avoid"})
        svc.own.north_m, svc.own.east_m = north_m, east_m
        _final_cycle(svc)
        assert [k for k in svc.asked if k[0] == 0 and k[1] < 5.0] == parallel, (north_m, svc.asked)
    svc = _Engaged(0.0)
    svc.leg = None
    assert not svc._near_waypoint(SimpleNamespace(north_m=0.0, east_m=0.0, speed_mps=5.0))


@pytest.mark.parametrize("speed_mps, short_m, to_waypoint", [
    (5.0, 25.0, True),      # meets the leg 25 m (5 s at 5 m/s) short of the waypoint: straight for it
    (5.0, 55.0, False),     # 55 m (11 s): the intercept
    (1.0, 25.0, False),     # 25 m at 1 m/s is 25 s: the intercept (at the boat's 3 m/s, 8 s: this case tells)
    (2.0, 19.0, True),      # 19 m at 2 m/s, 9.5 s
])
@pytest.mark.parametrize("leg_item", [(3, 5), (5, 5)])       # an inner leg, and the mission's last
def test_an_intercept_meeting_the_leg_within_the_settle_time_of_its_waypoint_is_the_course_for_it(
        speed_mps, short_m, to_waypoint, leg_item):
    """Session 19 (random-0-0462): ``_reference_own`` gives ``return_plan`` the settle distance
    ``RETURN_SETTLE_S`` at the mission speed (``reference``): an intercept that would meet the leg
    less than that short of its waypoint becomes the course straight for the waypoint."""
    import dataclasses

    from service.app_return import RETURN_SETTLE_S

    assert RETURN_SETTLE_S == 10.0
    svc = _Engaged(0.0)
    svc.reference, svc._leg_item = (0.0, speed_mps), leg_item
    meet = (250.0 - CAPTURE_M) / math.tan(math.radians(30.0))
    own = dataclasses.make_dataclass("O", ["north_m", "east_m", "course_rad", "speed_mps"])(
        800.0 - meet - short_m, 250.0, 0.0, 3.0)         # (the boat's own speed is not the measure)
    _, back = svc._reference_own(own)
    assert svc._to_waypoint is to_waypoint
    want = math.atan2(-250.0, meet + short_m) % (2 * math.pi) if to_waypoint else math.radians(330.0)
    assert back.course_rad == pytest.approx(want)
