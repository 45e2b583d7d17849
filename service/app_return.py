"""The return to the mission (a mixin of :class:`service.app.ColavService`): the leg taken at takeover,
the own ship decide() is asked about while engaged (the mission velocity; off the leg also the
course back to it), the probe of that return course and of where it meets the leg, and advancing
the mission past a waypoint the avoidance carried the boat by (``service.returnleg`` has the pure
geometry; docs/decision.md, "return to the leg")."""

from __future__ import annotations

import dataclasses
import functools
import logging
import math

from service.app_arrival import StopAtWaypoint
from service.decision.decide import decide, decide_unless_remembered
from service.decision.types import Action, Decision, DecisionSettings, OwnShip, Target
from service.decision.frames import wrap_pi
from service.decision.rule15 import bow_crossing_holds, crosses_ahead
from service.decision.rule17c import port_return_waits, port_vessel_before_cpa
from service.guidance import SetMode, State, StatusText
from service.guidance_events import ACTIVE_STATES
from service.returnleg import Leg, cross_track_m, rejoin, return_plan, to_go_m, waypoint_bearing_rad

log = logging.getLogger("usv_colav.app")

MAV_CMD_DO_SET_MISSION_CURRENT = 224     # MAVLink common; ArduPilot: AP_Mission::set_current_cmd
#: the boat's course within this of the course straight for the waypoint: steady on it, AUTO can take over
STEADY_RAD = math.radians(10.0)
#: the intercept back to the leg must meet it at least this long (at the mission speed) before the leg's
#: waypoint, else the return is the course straight for the waypoint (``returnleg.return_plan``).  The
#: mission speed is the one at takeover (``reference``): taken over while AUTO was still gathering way
#: (table3 starts at rest), the distance is shorter than 10 s at the cruise speed
RETURN_SETTLE_S = 10.0
#: the fractions of the mission speed tried for the last waypoint when the way to it is not yet clear
SLOW_APPROACH_FRACTIONS = (0.5, 0.25)
#: ... only within this many seconds at the mission speed of it
SLOW_APPROACH_WITHIN_S = 60.0
#: NAV_CONTROLLER_OUTPUT (1 Hz) older than this is not the autopilot's present intention
NAV_FRESH_S = 2.5
#: ... and, at a takeover, not the leg it is on (its waypoint ends the leg; a message more may be
#: missed there: without the leg's end the return is to the course, not to the line)
NAV_LEG_FRESH_S = 3.0
#: MISSION_CURRENT (1 Hz) older than this at a takeover: the mission item the leg ends at is unknown
MISSION_ITEM_FRESH_S = 5.0
#: at a takeover, the course over ground more than this from the bearing to the leg's waypoint
#: (NAV_CONTROLLER_OUTPUT ``target_bearing``, whole degrees): the boat is not running down the line to
#: it (still swinging onto the leg, or converging onto it), so the leg is that line, not the course
LEG_BEARING_TOL_RAD = math.radians(3.0)
#: AUTO's desired course (NAV_CONTROLLER_OUTPUT) more than this from the course over ground: it is
#: turning (less is its line-of-sight convergence onto the leg; the course made good is the measure)
INTENT_TURNING_RAD = STEADY_RAD
#: a target nearer than this many safety radii: decide at the course the boat is on, turning or not
INTENDED_MIN_RANGE_R = 3.0


def _own_with(o: OwnShip, north_m: float, east_m: float, course_rad: float, speed_mps: float) -> OwnShip:
    """``dataclasses.replace(o, north_m=..., east_m=..., course_rad=..., speed_mps=...)``: the same object,
    without replace's per-call walk of the fields (an OwnShip's other fields copied; a subclass: replace)."""
    if type(o) is not OwnShip:
        return dataclasses.replace(o, north_m=north_m, east_m=east_m, course_rad=course_rad, speed_mps=speed_mps)
    return OwnShip(north_m, east_m, course_rad, speed_mps, o.length_m, o.beam_m, o.heading_rad)


def _target_at(x: Target, north_m: float, east_m: float) -> Target:
    """``dataclasses.replace(x, north_m=..., east_m=...)`` likewise (a Target's other fields copied)."""
    if type(x) is not Target:
        return dataclasses.replace(x, north_m=north_m, east_m=east_m)
    return Target(x.target_id, north_m, east_m, x.course_rad, x.speed_mps, x.length_m, x.beam_m, x.encounter_hint,
                  x.report_s)


def _clear(d: Decision) -> bool:
    """KEEP with no encounter remembered as not yet past and clear."""
    mem = getattr(d, "memory", None)
    return d.action is Action.KEEP and (mem is None or not mem.active)


def _near_cpa(d: Decision, settings: DecisionSettings) -> bool:
    """An emergency, or a threat of ``d`` within the in-extremis time of her CPA (Rule 17(a)(ii)'s window)."""
    return d.action is Action.EMERGENCY or any(
        a.risk and 0.0 <= a.tcpa_s <= settings.in_extremis_tcpa_s for a in d.assessments)


def with_margin(settings: DecisionSettings) -> DecisionSettings:
    """``settings`` with the risk gate's TCPA and the cone's horizon widened by ``clear_margin_frac``:
    what the way back to the leg (the return course, the mission course where it meets the leg) must
    be clear at before the helm goes back - hysteresis in time at the hand-back.  A vessel the boat
    closes slowly, just beyond the time gates when it turns back, is inside them again a few cycles
    after it is on the leg (random-0-0187: a vessel overtaken at 0.8 m/s whose CPA, 380 s ahead, sat
    on the 300 s gate - handed back three times and taken again 11-16 s later, once to port).  The
    DCPA gate is not widened: that made every hand-back wait for a 10 % wider pass and cost four
    missions on the campaign (docs/decision.md, Session 14)."""
    f = 1.0 + settings.clear_margin_frac
    return dataclasses.replace(settings, tcpa_threshold_s=settings.tcpa_threshold_s * f,
                               horizon_s=settings.horizon_s * f)


class ReturnToLeg(StopAtWaypoint):
    """Return-to-leg logic of the service (state lives on the service)."""

    _port_waiting = False        # the return to the leg waits for a vessel crossing from port (Rule 17(c))
    _bow_holding = False         # the avoidance course is held: the way back crosses a bow (Rule 15)
    _margin: tuple | None = None  # (settings, with_margin(settings)): built once per settings object

    def _with_margin(self, settings: DecisionSettings) -> DecisionSettings:
        m = self._margin
        if m is None or m[0] is not settings:
            m = self._margin = (settings, with_margin(settings))
        return m[1]

    def _take_leg(self, own: OwnShip, t_s: float) -> None:
        """At takeover: the mission velocity, the leg (ending at the waypoint of the last
        NAV_CONTROLLER_OUTPUT, when fresh) and the mission item it ends at (MISSION_CURRENT)."""
        self.reference = (own.course_rad, own.speed_mps)
        end = (None, None)
        course = own.course_rad
        if self._nav is not None and t_s - self._nav[0] <= NAV_LEG_FRESH_S and self._nav[1] > 0.0:
            _, dist, brg, _ = self._nav
            end = (own.north_m + dist * math.cos(brg), own.east_m + dist * math.sin(brg))
            if abs(wrap_pi(own.course_rad - brg)) > LEG_BEARING_TOL_RAD:
                # mid-swing (table3 starts at rest on 090 for a 060 leg; taken over at 055 in the swing):
                # the leg is the line to the waypoint, which AUTO will steer for once handed back -
                # regaining a line 5 deg off it left the boat 39 m beside AUTO's and a 28 deg turn after
                course = brg % (2.0 * math.pi)
        self.leg = Leg(own.north_m, own.east_m, course, *end)
        mi = self._mission_item
        self._leg_item = mi[1:] if end[0] is not None and mi is not None and t_s - mi[0] <= MISSION_ITEM_FRESH_S \
            else None
        log.info("event=reference course_deg=%.1f speed_mps=%.2f leg_course_deg=%.1f", math.degrees(own.course_rad),
                 own.speed_mps, math.degrees(course))

    async def _decide_with_return(self, own: OwnShip, back: OwnShip | None, targets: list,
                                  settings: DecisionSettings, t_s: float,
                                  actual: OwnShip | None = None) -> tuple[Decision, OwnShip]:
        """The decision at the mission velocity; when that is clear and the boat is off the leg, the
        return course instead if it is clear too and (on an intercept) the mission course is clear
        where it meets the leg - else the mission course (a parallel leg) until it is.  Straight for
        the waypoint, AUTO flies that course itself: the helm goes back once it is clear and the boat
        is steady on it (``STEADY_RAD``; handed back mid-turn, the decisions in TRANSIT are made at the
        swinging course and saw a threat that the course being turned to clears: random-0-0034)."""
        decision = await self._call_decide(own, targets, settings, t_s)
        held = self._bow_crossing_hold(own, targets, settings) if _clear(decision) else None
        if held is not None and (back is None or any(crosses_ahead(back, t, settings) for t in targets)):
            return self._hold(decision, held)
        arrived = await self._stand_on_arrival(own, back, decision, targets, settings, t_s)
        if arrived is not None:
            return arrived
        if back is not None and _clear(decision) and self._port_return_waits(own, back, targets, settings, actual):
            # Rule 17(c): no port turn back to the leg across a vessel crossing from port before her CPA
            # (trafficgen 48): the parallel leg on until she is past (service.decision.rule17c)
            self.stats.port_return_waits += 1
            if held is None:
                return dataclasses.replace(decision, extra={**decision.extra, "hold": "rule17c"}), own
            return self._hold(decision, held)
        ret = None
        # abreast of the last waypoint or past it, the mission course only leads away from the destination:
        # the way back to it is asked about whether that course is clear or not (random-0-0344: 435 m off,
        # a slow ship crossed astern of at half speed, then 175 s on at half speed because the mission
        # course east still closed her - the mission not completed).  Only on the slow approach, which already
        # does not fly the mission course's decision (flying its avoidance, a U-turn for the waypoint 7 s after
        # a 33 deg alteration was a weave: trafficgen 53).  Not with a threat at the mission course
        # near her CPA (a turn for the waypoint takes 10-20 s), nor across a bow (Rule 15), nor a port turn
        # before a port vessel's CPA (Rule 17(c)): the checks the way back has once the mission course is clear
        at_end = (back is not None and self._slowing and not _clear(decision) and self._to_waypoint
                  and self._final_leg() and self._past_waypoint_line(back) and not _near_cpa(decision, settings)
                  and not self._port_return_waits(own, back, targets, settings, actual))
        if back is not None and (_clear(decision) or at_end):
            # the return's decision counts only when clear, or for an avoidance on the way back to the
            # last waypoint (_avoid_on_the_way_back: none elsewhere)
            call = self._call_decide if self._to_waypoint and self._final_leg() else self._call_unless_remembered
            ret = await call(back, targets, self._with_margin(settings), t_s)
            ok = ret is not None and _clear(ret) and (self._to_waypoint
                                                      or await self._rejoin_clear(back, targets, settings, t_s))
            if ok and not (at_end and any(crosses_ahead(back, t, settings) for t in targets)):
                self._on_track = self._on_track or (self._to_waypoint and self._steady)
                return ret, back
            if at_end:
                ret = None      # (an avoidance from the way back only with the mission course clear, as before)
        slowing, self._slowing = self._slowing, False
        if (back is not None and self._to_waypoint and self._final_leg() and self._near_waypoint(back)
                and (decision.action is Action.KEEP or slowing)):
            # once slowed, the mission velocity's own decision no longer describes the boat: a vessel
            # it is letting draw ahead is a risk at the mission speed, not at the slowed one
            slow = await self._slow_approach(own, back, targets, settings, t_s, slowing)
            if slow is not None:
                self._slowing = True
                return slow
        if ret is not None and self._avoid_on_the_way_back(ret, back, settings):
            self.stats.return_avoid_cycles += 1
            return ret, back
        if held is not None:
            return self._hold(decision, held)
        # a speed reduction held on the leg reaching the last waypoint: stop there (service.app_arrival)
        return self._stop_at_last_waypoint(own, decision, targets, settings, actual) or (decision, own)

    def _bow_crossing_hold(self, own: OwnShip, targets: list, settings: DecisionSettings) -> OwnShip | None:
        """Rule 15 on the way back (``service.decision.rule15.bow_crossing_holds``): while the avoidance
        is in force (AVOID, a setpoint streamed) and the mission course ``own`` would cross ahead of a
        vessel crossing from starboard at close quarters that the setpoint's course and speed do not,
        the own ship on that setpoint (the course to hold), else None."""
        holds, sp = False, None
        if targets and self.guidance.state is State.AVOID and (sp := self.guidance.setpoint) is not None:
            held = _own_with(own, own.north_m, own.east_m, sp.course_rad, sp.speed_mps)
            holds = bow_crossing_holds(own, held, targets, settings)
        if holds != self._bow_holding:
            log.info("event=bow_crossing_hold on=%s course_deg=%.1f", holds, math.degrees(sp.course_rad) if holds else
                     math.degrees(own.course_rad))
        self._bow_holding = holds
        return held if holds else None

    def _hold(self, decision: Decision, held: OwnShip) -> tuple[Decision, OwnShip]:
        """``decision`` (clear: a KEEP at the mission velocity) flown at ``held``'s course and speed, off
        the track (no hand back) - the avoidance course held for Rule 15 (``_bow_crossing_hold``)."""
        self.stats.bow_crossing_holds += 1
        self._on_track = False
        return dataclasses.replace(decision, course_rad=held.course_rad, speed_mps=held.speed_mps,
                                   reason="keep: holding the course, the way back crosses a bow (Rule 15)",
                                   extra={**decision.extra, "hold": "rule15"}), held

    def _avoid_on_the_way_back(self, ret: Decision, back: OwnShip, settings: DecisionSettings) -> bool:
        """On the way back to the mission's last waypoint (the return is the course straight for it),
        with the mission course clear and that course not: fly ``ret`` - decide()'s avoidance from
        the course back, the smallest change from it that clears every threat by the rules for that
        course - instead of the parallel leg, which leads on past the waypoint for as long as a
        vessel stays between (random-0-0536: a slow vessel being overtaken near the way back; the
        parallel leg was held until that way was clear, handed back and taken again - five
        engagements and a weave; two now).  Only when it has one (AVOID, feasible) and no threat to
        it is within the in-extremis window (TCPA <= ``in_extremis_tcpa_s``): a plan made from a
        course the boat is not yet on is none for a vessel it meets before the turn is done
        (random-0-0232: "avoid" from a U-turn back, 90 deg to starboard of it, was an 83 deg turn
        towards a vessel 122 m off, 13 s from her CPA at that course).  Nor an alteration to the far
        side of the mission course from the course back at the mission speed: it leads farther from
        the waypoint than the parallel leg (random-0-0034: back 099 deg, mission 132, "avoid" 165 for
        a vessel 720 m off; path 1.18 -> 1.43); slowed, it lets the vessel between draw ahead
        (0536: 108 deg at 3.25 m/s, mission 102 at 5).  Not mended by it:
        random-0-0375, a slow ship overtaken beside the leg whose CPA stays within that window of
        the way back, 270 s and 1.3 km past the waypoint.  Docs: docs/decision.md, "Session 15"."""
        if ret.action is not Action.AVOID or not ret.feasible or not (self._to_waypoint and self._final_leg()):
            return False
        if self.reference is not None:
            mission, speed = self.reference
            far = wrap_pi(ret.course_rad - mission) * wrap_pi(back.course_rad - mission) < 0.0
            if far and ret.speed_mps >= speed:
                return False
        return not any(a.risk and 0.0 < a.tcpa_s <= settings.in_extremis_tcpa_s for a in ret.assessments)

    def _port_return_waits(self, own: OwnShip, back: OwnShip, targets: list, settings: DecisionSettings,
                           actual: OwnShip | None) -> bool:
        """Rule 17(c): the return ``back`` is a port alteration from the mission course ``own`` while a
        vessel crossing from port is before her CPA within close quarters reach
        (``service.decision.rule17c.port_return_waits``; ``actual``: the own ship at the velocity it
        has, for her CPA on the course steered): sail the parallel leg on instead."""
        waits = port_return_waits(own, back, targets, settings, actual)
        if waits and not self._port_waiting:
            log.info("event=return_waits reason=rule17c course_deg=%.1f", math.degrees(back.course_rad))
        self._port_waiting = waits
        return waits

    def _near_waypoint(self, own: OwnShip) -> bool:
        """Within ``SLOW_APPROACH_WITHIN_S`` at the mission speed of the leg's waypoint: farther off, a
        slow approach is following a slower vessel for kilometres (random-0-0004: 350 s at 1/4 speed
        behind the vessel it was overtaking, and the mission not completed) - or abreast of it or past
        it (beyond the line through it square to the leg), however far off the leg: the parallel leg
        at the mission speed only leads away from it (random-0-0375: passed 330 m off it, a slow ship
        between, and sailed on 1.3 km; slowed there, she draws ahead and the way back clears)."""
        leg = self.leg
        if leg is None or leg.end_north_m is None or leg.end_east_m is None:
            return False
        dist = math.hypot(leg.end_north_m - own.north_m, leg.end_east_m - own.east_m)
        return dist <= SLOW_APPROACH_WITHIN_S * own.speed_mps or self._past_waypoint_line(own)

    def _past_waypoint_line(self, own: OwnShip) -> bool:
        """Abreast of the leg's waypoint or past it: on or beyond the line through it square to the
        leg (False when the waypoint is not known)."""
        to_go = to_go_m(self.leg, own.north_m, own.east_m) if self.leg is not None else None
        return to_go is not None and to_go <= 0.0

    def _final_leg(self) -> bool:
        """The leg ends at the mission's last item (MISSION_CURRENT: "on the last item, seq == total"),
        or the item is not known."""
        item = self._leg_item
        return item is None or item[0] >= item[1]

    async def _slow_approach(self, own: OwnShip, back: OwnShip, targets: list, settings: DecisionSettings,
                             t_s: float, slowing: bool = False) -> tuple[Decision, OwnShip] | None:
        """Near the mission's last waypoint with the way to it not yet clear (a vessel the avoidance
        sailed beside is still between the boat and the waypoint, not yet past): slacken speed (Rule
        8(e): "slacken her speed ... to allow more time to assess the situation"), and let it draw ahead
        instead of sailing the parallel leg on past the waypoint, to be turned back to it by AUTO after
        the hand-back (trafficgen 43, 49, 53).  First the course straight for the waypoint at
        ``SLOW_APPROACH_FRACTIONS`` of the mission speed, if one is clear (crossing astern of it); else
        the slowest of them that needs no avoidance, on that course, else on the parallel leg; else,
        once slowed on the approach, stopped (Rule 8(e): "take all way off").  The helm is not handed back
        on either (AUTO would make for the waypoint at full speed): only when the full-speed return is
        clear, or abreast of the waypoint."""
        def at(x: OwnShip, frac: float) -> OwnShip:
            return dataclasses.replace(x, speed_mps=max(settings.min_speed_mps, frac * x.speed_mps))
        for frac in SLOW_APPROACH_FRACTIONS:
            slow = at(back, frac)
            d = await self._call_decide(slow, targets, settings, t_s)
            if _clear(d):
                self.stats.slow_approach_cycles += 1
                return d, slow
        slowest_first = sorted(SLOW_APPROACH_FRACTIONS)
        # past the waypoint's line the parallel leg slowed is for letting a vessel draw ahead: only the
        # slowest speed does that for one not much slower than the boat; at half speed it paced one
        # (random-0-0505: 2.5 m/s beside a 2.44 m/s ship for 130 s, the mission not completed)
        parallel = slowest_first[:1] if self._past_waypoint_line(back) else slowest_first
        waits = [at(back, f) for f in slowest_first] + [at(own, f) for f in parallel]
        if slowing:     # already slowed on the approach: take all way off rather than swing back out to the
            waits.append(at(back, 0.0))     # mission course's avoidance (trafficgen 53: a 79 deg swing)
        for wait in waits:
            d = await self._call_decide(wait, targets, settings, t_s)
            if d.action is Action.KEEP:
                self.stats.slow_approach_cycles += 1
                return d, wait
        return None

    async def _stand_on_arrival(self, own: OwnShip, back: OwnShip | None, decision: Decision, targets: list,
                                settings: DecisionSettings, t_s: float) -> tuple[Decision, OwnShip] | None:
        """Standing on (Rule 17(a)(i)) on the parallel leg with the mission's last waypoint abreast or
        astern (``_past_waypoint_line``): the boat has arrived, and keeping course and speed only
        carries it on past its destination for as long as the give-way vessel fails to act
        (random-0-0232: a vessel that turned the wrong way stayed 100 m off the port beam on a near
        parallel course, and the boat stood on 1 km past its only waypoint, never handed back).  Keep
        the course and slacken speed instead (Rule 17(a)(ii): the stand-on vessel may act once the
        give-way vessel is evidently not acting, and Rule 17(c)'s no port turn; Rule 8(e): "slacken
        her speed"), the slowest of ``SLOW_APPROACH_FRACTIONS`` at which she needs no avoidance, so
        that she draws ahead, while a vessel on the own port side is before her CPA within close
        quarters (``rule17c.port_vessel_before_cpa``: the turn back to the waypoint is a port turn);
        then the course back to the waypoint once it is clear.  Once begun this decides until the
        helm goes back (the mission course beyond the waypoint is no reference any more: at its full
        speed, a vessel let draw ahead is one to overtake).  None when this is not the case, or when a slow
        approach to the waypoint is already under way (a stand-on decision at the mission velocity
        then swung the boat from the course for the waypoint back to the parallel leg and back again:
        random-0-0375, path 1.40 -> 1.46)."""
        arrived, self._arrived_stand_on = self._arrived_stand_on, False
        if back is None or not (self._to_waypoint and self._final_leg() and self._past_waypoint_line(back)):
            return None
        if not arrived and (decision.action is not Action.STAND_ON or self._slowing):
            return None

        def at(frac: float) -> OwnShip:
            return dataclasses.replace(own, speed_mps=max(settings.min_speed_mps, frac * own.speed_mps))
        slowed = sorted(SLOW_APPROACH_FRACTIONS)
        if not port_vessel_before_cpa(at(slowed[0]), targets, settings, back):
            ret = await self._call_decide(back, targets, self._with_margin(settings), t_s)
            if _clear(ret):
                self._arrived_stand_on = True
                self._on_track = self._on_track or self._steady
                return ret, back
        for frac in slowed:
            wait = at(frac)
            d = await self._call_decide(wait, targets, settings, t_s)
            if d.action in (Action.KEEP, Action.STAND_ON):
                self._arrived_stand_on = True
                self.stats.stand_on_arrivals += 1
                if d.action is Action.KEEP:      # clear: waiting for her CPA (the operator hears the hold)
                    d = dataclasses.replace(d, extra={**d.extra, "hold": "rule17c"})
                return d, wait
        return None

    async def _rejoin_clear(self, back: OwnShip, targets: list, settings: DecisionSettings, t_s: float) -> bool:
        """Where the return course meets the leg, is the mission course clear (targets moved on at
        their present velocities)?  (service.returnleg.rejoin)"""
        course, speed = self.reference
        t, n, e = rejoin(self.leg, back.north_m, back.east_m, back.course_rad, back.speed_mps,
                         self.cfg.guidance.return_capture_m)
        if not math.isfinite(t) or t <= 0.0:
            return math.isfinite(t)
        ahead = [_target_at(x, x.north_m + x.speed_mps * math.cos(x.course_rad) * t,
                            x.east_m + x.speed_mps * math.sin(x.course_rad) * t) for x in targets]
        on_leg = _own_with(back, n, e, course, speed)
        d = await self._call_unless_remembered(on_leg, ahead, self._with_margin(settings), t_s)
        return d is not None and _clear(d)

    async def _call_unless_remembered(self, own: OwnShip, targets: list, settings: DecisionSettings,
                                      t_s: float) -> Decision | None:
        """``await self._call_decide(..)``, or None where that decision would not be ``_clear`` for an
        encounter remembered: the decision core's ``decide_unless_remembered`` (no solve then), inline or
        on the worker thread as ``_call_decide`` (``_run_decide``); a stand-in ``decide_fn`` always decides.  For the way
        back's decisions that count only when clear (9 lockstep cases: 3927 of 4854 solves were theirs)."""
        if getattr(self, "decide_fn", None) is not decide or not getattr(self, "_decide_has_memory", False):
            return await self._call_decide(own, targets, settings, t_s)
        fn = functools.partial(decide_unless_remembered, memory=self.memory, now_s=t_s)
        return await self._run_decide(fn, own, targets, settings)

    def _intended_own(self, own: OwnShip, targets: list) -> OwnShip:
        """In TRANSIT, while AUTO turns (its desired course, NAV_CONTROLLER_OUTPUT ``nav_bearing``, more
        than ``INTENT_TURNING_RAD`` from the course over ground; just after a hand-back, the course it
        was handed back on, whatever the difference), the own ship on the course it is turning to:
        the velocity obstacle of the swinging course is one the boat is leaving.  Decided at it, a
        U-turn back to a waypoint saw a stopped vessel on every heading it swung through and took the
        helm three times (random-0-0002); a takeover mid-turn altered the swinging course, not the
        mission's.  Not when a target is within ``INTENDED_MIN_RANGE_R`` safety radii: the boat is
        still on its way along the present course for the seconds the turn takes."""
        intent = self._intent
        if self.guidance.state is not State.TRANSIT or intent is None or self.now_s() - intent[0] > NAV_FRESH_S:
            return own
        if abs(wrap_pi(own.course_rad - intent[1])) <= intent[2]:
            return own
        near = INTENDED_MIN_RANGE_R * self.settings.safety_radius_m
        if any(math.hypot(t.north_m - own.north_m, t.east_m - own.east_m) < near for t in targets):
            return own
        return dataclasses.replace(own, course_rad=intent[1] % (2.0 * math.pi))

    def _note_hand_back(self, own: OwnShip, t_s: float) -> None:
        """At the hand-back, what AUTO will steer until its first NAV_CONTROLLER_OUTPUT (1 Hz) says:
        straight for the leg's waypoint (Rover restarts the leg from where the boat is), else the leg's
        course.  Decided at the boat's course in that second, a hand-back 8 deg off the course for the
        waypoint saw the vessel just avoided as a risk again and took the helm back (random-0-0034)."""
        leg = self.leg
        if leg is None:
            return
        if leg.end_north_m is not None and leg.end_east_m is not None:
            course = waypoint_bearing_rad(leg, own.north_m, own.east_m)
        else:
            course = leg.course_rad % (2.0 * math.pi)
        self._intent = (t_s, course, 0.0)

    def _reference_own(self, own: OwnShip, targets: list = ()) -> tuple[OwnShip, OwnShip | None]:
        """The own ship decide() is asked about, and (when off the leg) the return-course one.

        While engaged, decide() alters the mission velocity, not the already altered one.  The paper
        re-plans every cycle from the actual state (Fig 7); its Eq 23 cost counts the change of course
        and speed.  Counting it from the *present* velocity lets the manoeuvre drift (each cycle's
        small change becomes the next cycle's reference) and makes "clear" mean "clear at the altered
        velocity" - resuming then brings the threat back (chatter).  With
        ``guidance.replan_reference = "mission"`` the position is the actual one and the velocity is
        the one the autopilot was flying when the service took over, so the decision is the smallest
        departure from the mission that clears every threat, and KEEP means the mission is clear.

        Off the leg (service.returnleg) the second value is the own ship on the intercept course back
        to it: once the mission course is clear, that is asked about too, and flown when it is clear.
        """
        self._on_track, self._to_waypoint, self._steady = True, False, False
        if self.guidance.state not in (State.ENGAGING, State.AVOID) or self.reference is None:
            if self.guidance.state not in ACTIVE_STATES:
                self.reference, self.leg = None, None
            return self._intended_own(own, targets), None
        g = self.cfg.guidance
        course, speed = self.reference
        back = None
        if self.leg is not None and g.return_intercept_deg > 0.0:
            rc, _, self._on_track, self._to_waypoint = return_plan(
                self.leg, own.north_m, own.east_m, math.radians(g.return_intercept_deg), g.return_capture_m,
                final=self._final_leg(), settle_m=RETURN_SETTLE_S * speed)
            self._steady = abs(wrap_pi(own.course_rad - rc)) <= STEADY_RAD
            if not self._on_track:
                back = _own_with(own, own.north_m, own.east_m, rc, speed)
        if g.replan_reference != "mission":
            return own, back
        return _own_with(own, own.north_m, own.east_m, course, speed), back

    def _advance_past_waypoint(self, c: SetMode) -> None:
        """Handing back to AUTO abreast of or past the leg's waypoint (an avoidance carried the boat by it
        off the leg): first make the next mission item current (MAV_CMD_DO_SET_MISSION_CURRENT), as
        AUTO would have done itself - Rover's AR_WPNav counts a waypoint reached within WP_RADIUS *or
        past the finish line through it*, square to the leg.  Resumed on the old item, AUTO restarts the
        leg from where the boat is and turns back for a waypoint it has passed abeam (mixed_traffic: a
        100 deg turn back across the traffic just avoided).  Not for the mission's last item (its end:
        AUTO goes to it), nor when the item or the mission length is unknown."""
        leg, item = self.leg, self._leg_item
        if c.name != "AUTO" or leg is None or item is None:
            return
        seq, total = item
        own = self.ownship.state_at(self.now_s())
        if own is None or not (0 < seq < total < 65535) or self._advanced_from == seq:
            return
        capture = self.cfg.guidance.return_capture_m
        to_go = to_go_m(leg, own.north_m, own.east_m)
        if to_go is None or to_go > capture:
            return
        if abs(cross_track_m(leg, own.north_m, own.east_m)) <= capture and to_go > 0.0:
            return
        self.link.send_command_long(MAV_CMD_DO_SET_MISSION_CURRENT, (seq + 1,))
        self._advanced_from = seq
        self.stats.mission_advances += 1
        log.info("event=mission_advance from_seq=%d to_seq=%d to_go_m=%.0f", seq, seq + 1, to_go)
        self._execute([StatusText(f"COLAV: WP {seq} passed abeam, on to WP {seq + 1}")])
