"""Stopping at the mission's last waypoint while a speed reduction is held (session 23).

A stand-on vessel acting in extremis for a vessel crossing from port mostly slackens speed on the
mission course and lets her draw ahead (Rule 8(e), 17(a)(ii)); the reduction is held until she is
past and clear.  Near the end of the mission that carried the boat on past its last waypoint at the
reduced speed, and once handed back AUTO turned round for it (campaign random-0-0662: 219 m past,
path 1.32; trafficgen 49: 197 m, 1.27).  So when the boat reaches the last waypoint on the leg
holding a speed reduction alone, it stops there - "or, if necessary, take all way off by stopping"
(Rule 8(e)) - provided that lying stopped keeps every vessel out of its safety region on the sides the
rules ask (``decision.problem.clear_at_rest``).  The stop is latched: it holds wherever the boat came
to rest, and once the encounter is past and clear the boat lies stopped through the hand-back's clear
count (a review of the first version: streaming the mission velocity for those 5 s ran it 33 m past),
so AUTO finds the waypoint reached.  ArduPilot's own end of mission is a stop (HOLD).

The decision logged is the one decided at the mission velocity (its input, replayable), with
``extra["hold"] = "waypoint_stop"`` and the speed 0 commanded.
"""

from __future__ import annotations

import dataclasses
import math

from service.decision.frames import wrap_pi
from service.decision.problem import clear_at_rest
from service.decision.types import Action, Decision, DecisionSettings, OwnShip
from service.guidance import State
from service.returnleg import cross_track_m, to_go_m

#: a decision "alters course" only beyond this (a speed reduction alone may carry a hundredth of a degree)
SPEED_ALONE_RAD = math.radians(1.0)
#: the stop is commanded this long (at the speed the boat makes) plus its stopping distance at
#: ``STOP_DECEL_MPS2`` (ArduPilot Rover's ATC_ACCEL_MAX default, 1 m/s/s) before the waypoint, at least
#: ``STOP_LEAD_MIN_M`` before it (from 3.25 m/s a 2 s lead alone came to rest 4.5 m past it)
STOP_LEAD_S = 2.0
STOP_DECEL_MPS2 = 1.0
STOP_LEAD_MIN_M = 1.0
#: on the leg: within this many ``guidance.return_capture_m`` of its line
ON_LEG_CAPTURES = 2.0


def stop_lead_m(speed_mps: float) -> float:
    """How far short of the waypoint the stop is commanded at ``speed_mps`` (see ``STOP_LEAD_S``)."""
    return max(STOP_LEAD_S * speed_mps + speed_mps * speed_mps / (2.0 * STOP_DECEL_MPS2), STOP_LEAD_MIN_M)


class StopAtWaypoint:
    """The stop at the last waypoint (state lives on the service: ``leg``, ``_final_leg``, ``cfg``,
    ``stats``, ``guidance``; ``_wp_stopped`` the latch)."""

    _wp_stopped = False          # stopped at the last waypoint: held until the hand-back (or a release)

    def _stop_at_last_waypoint(self, own: OwnShip, decision: Decision, targets: list, settings: DecisionSettings,
                               actual: OwnShip | None) -> tuple[Decision, OwnShip] | None:
        """``decision`` (at the mission velocity ``own``) flown as a stop where the boat is, or None.
        A stop when it is a speed reduction alone (AVOID, course within ``SPEED_ALONE_RAD`` of the
        mission's), the leg ends at the mission's last item, the boat is on the leg (within
        ``ON_LEG_CAPTURES`` captures of its line), within ``stop_lead_m`` of its waypoint at the speed it
        makes (``actual``) or past it - or already stopped there (within ``stop_lead_m`` at the mission
        speed: a latch left from before a branch of the way back that returned first is no stop
        elsewhere) - and lying stopped is clear.  Once stopped, a decision to keep (KEEP) or to stand on
        (STAND_ON: the vessel let draw ahead back outside the in-extremis gates before she is clear) is
        flown at speed 0 too, so the boat lies there and the hand-back finds her there (second review:
        a STAND_ON let the stopped boat go on at the mission speed).  Returned with ``own``: the
        velocity decided at (the record's input)."""
        if self._wp_stopped and self.guidance.state is State.TRANSIT:
            self._wp_stopped = False                   # (handed back: a fresh start)
        latched, self._wp_stopped = self._wp_stopped, False
        if not isinstance(decision, Decision):
            return None                                # (a stand-in decide_fn's stand-in decision)
        keep = latched and decision.action in (Action.KEEP, Action.STAND_ON)
        if not keep and (decision.action is not Action.AVOID or not decision.speed_mps < own.speed_mps
                         or abs(wrap_pi(decision.course_rad - own.course_rad)) > SPEED_ALONE_RAD):
            return None
        leg = self.leg
        if leg is None or not self._final_leg():
            return None
        to_go = to_go_m(leg, own.north_m, own.east_m)
        if to_go is None or abs(cross_track_m(leg, own.north_m, own.east_m)) > \
                ON_LEG_CAPTURES * self.cfg.guidance.return_capture_m:
            return None
        if latched and to_go > stop_lead_m(own.speed_mps):
            return None                                # (not where a stop at this waypoint comes to rest)
        if keep:
            what = "keep" if decision.action is Action.KEEP else "stand on"
            return self._stopped(decision, own, f"{what}: stopped at the last waypoint")
        speed = actual.speed_mps if actual is not None else decision.speed_mps
        if not (latched or to_go <= stop_lead_m(speed)) or not clear_at_rest(own, targets, settings):
            return None
        self.stats.waypoint_stops += 1
        return self._stopped(decision, own, "avoid: stopped at the last waypoint (Rule 8(e)); "
                                            + decision.reason.removeprefix("avoid: "))

    def _stopped(self, decision: Decision, own: OwnShip, reason: str) -> tuple[Decision, OwnShip]:
        """``decision`` flown at speed 0 (``hold: waypoint_stop``), the latch set; with ``own``, the
        velocity decided at."""
        self._wp_stopped = True
        return dataclasses.replace(decision, speed_mps=0.0, delta_speed_mps=-own.speed_mps, reason=reason,
                                   extra={**decision.extra, "hold": "waypoint_stop"}), own


__all__ = ["StopAtWaypoint", "stop_lead_m", "SPEED_ALONE_RAD", "STOP_LEAD_S", "STOP_DECEL_MPS2", "STOP_LEAD_MIN_M",
           "ON_LEG_CAPTURES"]
