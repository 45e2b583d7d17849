"""Rule 17(c) (and Rule 14(a)) for the way back to the mission (pure; docs/decision.md, "Session 11",
"Session 13").

Rule 17(c): "A power-driven vessel which takes action in a crossing situation ... to avoid collision
with another power-driven vessel shall, if the circumstances of the case admit, not alter course to
port for a vessel on her own port side."  ``decide()`` keeps that while a vessel crossing from port is
a risk (``Problem.turn_min``); the way back to the mission leg after an alteration to starboard is
chosen by the service once every encounter is past and clear, and that return - an intercept (15 deg)
to port, or the course straight for the waypoint, which AUTO then flies itself - can be a port
turn across the bow of a vessel crossing from port that is outside the risk gate but not yet at her
CPA (campaign trafficgen 48: handed back on 317 deg, 43 deg to port of the parallel leg, with such a
vessel 204 m off and 9 s before her CPA; passed 199.45 m off).  ``port_return_waits`` says when the
return is to wait: the own ship sails the parallel leg on (the mission course: no alteration) until
she is past her CPA or no longer comes within close quarters.
"""

from __future__ import annotations

import math
from typing import Sequence

from . import colregs as _col
from .frames import wrap_pi
from .types import DecisionSettings, OwnShip, Target

__all__ = ["CLOSE_QUARTERS_R", "CLOSE_QUARTERS_MARGIN_FRAC", "PORT_RETURN_MIN_RAD", "CROSSING_MIN_RAD",
           "TURN_S", "port_return_waits", "port_vessel_before_cpa"]

#: close quarters, in safety radii: the campaign evaluator's line for Rules 15 and 17(c) (4 R)
CLOSE_QUARTERS_R = 4.0
#: ... and this fraction more: the wait starts a little before that line (a report's noise)
CLOSE_QUARTERS_MARGIN_FRAC = 0.1

#: a return course more than this to port of the mission course is a port alteration (the campaign
#: evaluator's ``alter_detect_deg``: its Rule 17(c) test counts a course deviation below -5 deg)
PORT_RETURN_MIN_RAD = math.radians(5.0)
#: courses crossing or meeting the own course: more than 45 deg from it (the paper's Fig 5 sectors:
#: within 45 deg overtaking / overtaken; 45-165 deg crossing; 165-195 deg head-on).  Head-on counts
#: (session 13): a port turn back towards a vessel meeting us on our port bow before her CPA is the
#: alteration Rule 14(a) forbids ("each shall alter her course to starboard so that each shall pass on
#: the port side of the other"); campaign random-0-0183 and -0392 turned back to port across such a
#: vessel's bow (176.6 and 177.3 deg from the mission course, passed 111.6 and 91.0 m off)
CROSSING_MIN_RAD = math.radians(45.0)
#: the time the boat takes to turn (10-20 s: decide.HOLD_TOLERANCE): a vessel within this past her CPA at
#: the mission course is still before it on the boat's actual track while it turns
TURN_S = 15.0


def _cpa(own: OwnShip, t: Target) -> tuple[float, float]:
    """(DCPA m, TCPA s) of ``t`` from ``own``, both at constant velocity (TCPA < 0: past it, the DCPA
    then the present range; 0 when there is no relative motion)."""
    rn, re = t.north_m - own.north_m, t.east_m - own.east_m
    wn = t.speed_mps * math.cos(t.course_rad) - own.speed_mps * math.cos(own.course_rad)
    we = t.speed_mps * math.sin(t.course_rad) - own.speed_mps * math.sin(own.course_rad)
    w2 = wn * wn + we * we
    tc = -(rn * wn + re * we) / w2 if w2 > 1e-12 else 0.0
    tp = max(tc, 0.0)
    return math.hypot(rn + wn * tp, re + we * tp), tc


def port_return_waits(mission: OwnShip, back: OwnShip, targets: Sequence[Target],
                      settings: DecisionSettings, actual: OwnShip | None = None) -> bool:
    """True when the return ``back`` (the own ship on the course back to the leg) is a port alteration
    from the mission course (``mission``: the own ship on it, at its speed) by more than
    ``PORT_RETURN_MIN_RAD`` towards a vessel under way on the own port side (relative bearing 180-360
    deg at the mission course) on a crossing or meeting course (more than ``CROSSING_MIN_RAD`` from
    the mission course) that is still before her CPA, and near it (TCPA > 0 within the in-extremis
    window ``in_extremis_tcpa_s``, see below: farther off the return is
    no turn for her, and waiting for her held the boat on its parallel leg for minutes: random-0-0019,
    path 1.27 -> 1.40), and that the return would bring nearer than the mission course does and within
    close quarters (DCPA below ``CLOSE_QUARTERS_R x R x (1 + CLOSE_QUARTERS_MARGIN_FRAC)``).

    "Before her CPA": at the mission velocity, or - within ``TURN_S`` past it there - at the return
    velocity: by the time the return is considered she may have drawn abaft the beam, at her CPA for
    the mission course while the port turn towards her still closes (trafficgen 48: 222 deg relative,
    handed back on 317 deg 9 s before her CPA, passed 199.45 m off); long past it, a return that
    would meet her again is a new crossing, not a turn before this one's CPA (random-0-0019: waited
    45 s, 100 s after her CPA, path 1.27 -> 1.40).  ``actual`` (the own ship at the velocity it
    has): her CPA on the course being steered more than ``TURN_S`` past is past too, whatever the
    mission course's geometry from the displaced position says (random-0-0019 again: 7 s before a
    "CPA" at the mission course, 70 s after the real one; path 1.265 -> 1.302).  A return that opens her passing distance is no turn *for* her (random-0-0080: the
    intercept to port passed her 207 m off where the parallel leg would have passed 160 m) - nor is a
    wait that brings another vessel nearer than the return would (table3: waiting for one vessel
    brought a second one crossing from port to 223 m instead of 301 m): then no wait at all."""
    if not targets or wrap_pi(back.course_rad - mission.course_rad) >= -PORT_RETURN_MIN_RAD:
        return False
    limit = CLOSE_QUARTERS_R * settings.safety_radius_m * (1.0 + CLOSE_QUARTERS_MARGIN_FRAC)
    window = settings.in_extremis_tcpa_s
    waits = False
    for t in targets:
        if t.speed_mps < _col.NOT_UNDER_WAY_SPEED_MPS:
            continue
        d_mission, t_mission = _cpa(mission, t)
        d_back, t_back = _cpa(back, t)
        if d_mission < limit and d_mission < d_back and 0.0 < t_mission <= settings.tcpa_threshold_s:
            return False                              # the parallel leg is the nearer pass for her: no wait
        rb = wrap_pi(math.atan2(t.east_m - mission.east_m, t.north_m - mission.north_m) - mission.course_rad)
        if rb >= 0.0:
            continue                                  # not on the own port side
        if not CROSSING_MIN_RAD < abs(wrap_pi(t.course_rad - mission.course_rad)):
            continue                                  # overtaking / overtaken: no crossing or meeting
        if not (0.0 < t_mission <= window or (-TURN_S < t_mission <= 0.0 and 0.0 < t_back <= window)):
            continue
        if actual is not None and _cpa(actual, t)[1] <= -TURN_S:
            continue                                  # the encounter's own CPA, on the course steered, is past
        if d_back < limit and d_back < d_mission:
            waits = True
    return waits


def port_vessel_before_cpa(own: OwnShip, targets: Sequence[Target], settings: DecisionSettings,
                           turn: OwnShip | None = None) -> bool:
    """True when a vessel under way on the own port side (relative bearing 180-360 deg from ``own``'s
    course) is before her CPA (0 < TCPA <= ``tcpa_threshold_s``) within close quarters (DCPA below
    ``CLOSE_QUARTERS_R x R x (1 + CLOSE_QUARTERS_MARGIN_FRAC)``) at ``own``'s velocity or at ``turn``'s
    (the own ship on a course it would turn to): a port turn now would be one towards her before she is
    past, whatever her course (a near-parallel vessel alongside, which ``port_return_waits`` leaves to
    the risk gate, included: random-0-0232 - abeam at 149 m, at her CPA for the slowed own ship, 13 s
    before it at the course back and passed 128 m off)."""
    limit = CLOSE_QUARTERS_R * settings.safety_radius_m * (1.0 + CLOSE_QUARTERS_MARGIN_FRAC)
    for t in targets:
        if t.speed_mps < _col.NOT_UNDER_WAY_SPEED_MPS:
            continue
        rb = wrap_pi(math.atan2(t.east_m - own.east_m, t.north_m - own.north_m) - own.course_rad)
        if rb >= 0.0:
            continue
        for v in (own,) if turn is None else (own, turn):
            dcpa, tcpa = _cpa(v, t)
            if 0.0 < tcpa <= settings.tcpa_threshold_s and dcpa < limit:
                return True
    return False
