"""Return to the track after an avoidance (pure): one deliberate alteration back onto the mission leg.

When every encounter is past and clear the service does not hand the helm back wherever the boat
happens to be (the autopilot would then steer at the leg from there: Rover's L1 / the plant's
line-of-sight law turn up to ~80 deg towards a line 100 m away).  It steers back itself, on one
intercept course ``return_intercept_deg`` (default 15 deg; 30 until session 19) towards the leg,
and hands back when the cross-track error is within ``return_capture_m``.  The intercept course is
the velocity ``decide()`` is asked about while returning, so the return is only flown when it is
clear of every target (and an encounter is only "past and clear" when the return course clears it,
not merely the mission course from the displaced position).

Before flying it the service also looks ahead to where the intercept meets the leg (``rejoin``):
the mission course from there, with every target moved on at its present velocity, must be clear
as well - else the return would lead straight back into the encounter it has just left.

The leg is the line the boat was sailing when the service took the helm: the own position and the
mission course at takeover (the autopilot was tracking its leg; a takeover during a waypoint turn
approximates the leg by that course), ending at the waypoint the autopilot was steering for
(NAV_CONTROLLER_OUTPUT ``wp_dist`` / ``target_bearing`` at takeover, when the autopilot sends it):
the return never runs past the waypoint - it steers for it instead, and hands back abreast of it.
Extra path of an intercept at angle ``a`` per metre of cross-track error: ``tan(a / 2)`` (0.13 m at
15 deg, 0.27 m at 30 deg, 0.82 m at the ~80 deg of a line-of-sight return).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

__all__ = ["Leg", "ReturnPlan", "along_track_m", "cross_track_m", "to_go_m", "waypoint_bearing_rad", "return_plan",
           "return_course", "rejoin"]


@dataclass(frozen=True, slots=True)
class Leg:
    north_m: float            # a point of the leg (the own position at takeover)
    east_m: float
    course_rad: float         # its compass direction (the mission course at takeover)
    end_north_m: float | None = None   # the leg's waypoint, when known (NAV_CONTROLLER_OUTPUT at takeover)
    end_east_m: float | None = None


def along_track_m(leg: Leg, north_m: float, east_m: float) -> float:
    """Distance along the leg from its point, + = in the leg's direction."""
    return (north_m - leg.north_m) * math.cos(leg.course_rad) + (east_m - leg.east_m) * math.sin(leg.course_rad)


def cross_track_m(leg: Leg, north_m: float, east_m: float) -> float:
    """Signed distance from the leg's line, + = to starboard of it."""
    dn, de = north_m - leg.north_m, east_m - leg.east_m
    return -dn * math.sin(leg.course_rad) + de * math.cos(leg.course_rad)


def to_go_m(leg: Leg, north_m: float, east_m: float) -> float | None:
    """Along-track distance still to go to the leg's waypoint (<= 0: abreast of it or past its finish
    line); None when the waypoint is not known."""
    if leg.end_north_m is None or leg.end_east_m is None:
        return None
    return along_track_m(leg, leg.end_north_m, leg.end_east_m) - along_track_m(leg, north_m, east_m)


def waypoint_bearing_rad(leg: Leg, north_m: float, east_m: float) -> float:
    """Compass bearing [0, 2 pi) from the point to the leg's waypoint (which must be known)."""
    return math.atan2(leg.end_east_m - east_m, leg.end_north_m - north_m) % (2.0 * math.pi)


class ReturnPlan(NamedTuple):
    course_rad: float         # the course to fly back (the leg's own when on it)
    xte_m: float              # cross-track error, + = to starboard of the leg
    on_track: bool            # within ``capture_m`` of the leg, or abreast of its waypoint
    to_waypoint: bool         # ``course_rad`` is straight for the leg's waypoint


def return_plan(leg: Leg, north_m: float, east_m: float, intercept_rad: float, capture_m: float,
                final: bool = False, settle_m: float = 0.0) -> ReturnPlan:
    """The leg's course when within ``capture_m`` of it (or, with a known waypoint, once abreast of
    it), else the intercept course ``intercept_rad`` towards it - or straight for the waypoint when
    the intercept would only meet the leg beyond it, or less than ``settle_m`` before it
    (``to_waypoint``; a negative ``settle_m`` counts as 0): meeting the leg just short of the
    waypoint, the boat is still turning onto it as it comes abreast, and the course to the waypoint
    then swings through 90 deg (random-0-0462 at a 15 deg intercept: on the leg 10 m before the
    waypoint, 8.5 m off it, the course for it swung from 089 to 113 in 0.3 s, and AUTO, handed back
    abreast, turned back to it: a second excursion).

    Straight for the waypoint is also what the autopilot flies once it has the helm again: AUTO
    (Rover's AR_WPNav, the plant) restarts the leg from where the boat is, and a waypoint counts as
    reached within its radius or past the finish line through it, square to *that* leg.  So the
    service hands back as soon as that course is clear (``service.app_return``): steering it on in GUIDED
    until abreast, and handing back off the leg and past the line the autopilot will then draw, is
    what made AUTO turn back towards a waypoint it had passed abeam (trafficgen 43, 53).

    ``final``: the waypoint is the mission's last (AUTO goes to it, not on past it): abreast of it or
    past it off the leg, the return is still the course straight for it, until within ``capture_m``
    of the leg (near the waypoint: of the waypoint) - not the leg's course, which from 60 m off leads
    past it (trafficgen 53: decided at the leg's course there, a vessel it had slowed to let draw
    ahead was a risk again)."""
    xte = cross_track_m(leg, north_m, east_m)
    if abs(xte) <= capture_m:
        return ReturnPlan(leg.course_rad % (2.0 * math.pi), xte, True, False)
    to_go = to_go_m(leg, north_m, east_m)
    if to_go is not None:
        if final and to_go <= capture_m:      # off the leg (|xte| > capture_m), so not at the waypoint either
            return ReturnPlan(waypoint_bearing_rad(leg, north_m, east_m), xte, False, True)
        if to_go <= capture_m:
            return ReturnPlan(leg.course_rad % (2.0 * math.pi), xte, True, False)   # abreast of the waypoint
        if to_go < (abs(xte) - capture_m) / max(math.tan(intercept_rad), 1e-9) + max(settle_m, 0.0):
            # the intercept would meet the leg beyond its waypoint (or just short of it): steer for the
            # waypoint itself
            return ReturnPlan(waypoint_bearing_rad(leg, north_m, east_m), xte, False, True)
    return ReturnPlan((leg.course_rad - math.copysign(intercept_rad, xte)) % (2.0 * math.pi), xte, False, False)


def return_course(leg: Leg, north_m: float, east_m: float, intercept_rad: float, capture_m: float
                  ) -> tuple[float, float, bool]:
    """``(course_rad, xte_m, on_track)`` of :func:`return_plan`."""
    return return_plan(leg, north_m, east_m, intercept_rad, capture_m)[:3]


def rejoin(leg: Leg, north_m: float, east_m: float, course_rad: float, speed_mps: float, capture_m: float
           ) -> tuple[float, float, float]:
    """``(t_s, north_m, east_m)``: when and where the course ``course_rad`` at ``speed_mps`` comes
    within ``capture_m`` of the leg (``inf`` and the present position if it never does)."""
    xte = cross_track_m(leg, north_m, east_m)
    rate = speed_mps * math.sin(course_rad - leg.course_rad)        # d(xte)/dt, + = to starboard
    if abs(xte) <= capture_m:
        return 0.0, north_m, east_m
    if rate * xte >= 0.0 or abs(rate) < 1e-9:
        return math.inf, north_m, east_m
    t = (abs(xte) - capture_m) / abs(rate)
    return t, north_m + speed_mps * math.cos(course_rad) * t, east_m + speed_mps * math.sin(course_rad) * t
