"""Return to the track after an avoidance (pure): one deliberate alteration back onto the mission leg.

When every encounter is past and clear the service does not hand the helm back wherever the boat
happens to be (the autopilot would then steer at the leg from there: Rover's L1 / the plant's
line-of-sight law turn up to ~80 deg towards a line 100 m away).  It steers back itself, on one
intercept course ``return_intercept_deg`` (default 30 deg) towards the leg, and hands back when the
cross-track error is within ``return_capture_m``.  The intercept course is the velocity ``decide()``
is asked about while returning, so the return is only flown when it is clear of every target (and
an encounter is only "past and clear" when the return course clears it, not merely the mission
course from the displaced position).

The leg is the line the boat was sailing when the service took the helm: the own position and the
mission course at takeover (the autopilot was tracking its leg; a takeover during a waypoint turn
approximates the leg by that course).  Extra path of an intercept at angle ``a`` per metre of
cross-track error: ``tan(a / 2)`` (0.27 m at 30 deg, 0.82 m at the ~80 deg of a line-of-sight return).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Leg", "cross_track_m", "return_course"]


@dataclass(frozen=True, slots=True)
class Leg:
    north_m: float            # a point of the leg (the own position at takeover)
    east_m: float
    course_rad: float         # its compass direction (the mission course at takeover)


def cross_track_m(leg: Leg, north_m: float, east_m: float) -> float:
    """Signed distance from the leg's line, + = to starboard of it."""
    dn, de = north_m - leg.north_m, east_m - leg.east_m
    return -dn * math.sin(leg.course_rad) + de * math.cos(leg.course_rad)


def return_course(leg: Leg, north_m: float, east_m: float, intercept_rad: float, capture_m: float
                  ) -> tuple[float, float, bool]:
    """``(course_rad, xte_m, on_track)``: the leg's course when within ``capture_m`` of it, else the
    intercept course ``intercept_rad`` towards it."""
    xte = cross_track_m(leg, north_m, east_m)
    if abs(xte) <= capture_m:
        return leg.course_rad % (2.0 * math.pi), xte, True
    return (leg.course_rad - math.copysign(intercept_rad, xte)) % (2.0 * math.pi), xte, False
