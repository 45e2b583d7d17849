"""Rule 15 for the way back to the mission (pure; docs/decision.md, "Session 16").

Rule 15: "When two power-driven vessels are crossing so as to involve risk of collision, the vessel
which has the other on her own starboard side shall keep out of the way and shall, if the
circumstances of the case admit, avoid crossing ahead of the other vessel."  ``decide()`` keeps
that for its manoeuvres (``colregs.crossing_ahead_forbidden``: no alteration makes a vessel crossing
from starboard a risk passing ahead of her).  The way back is the service's: once every
encounter is past and clear it steers the mission course (the parallel leg), or the intercept back
to the leg, and hands back - and that course can cross the bow of a vessel crossing from starboard
that the avoidance was passing astern of, outside the 100 m risk gate but within close quarters
(campaign random-0-0303: back on the 051 deg leg 36 s after altering to 087 deg for another
vessel, it crossed 235 m ahead of her, 124 m CPA, passing 110 m off; -0039, -0608, -0774, -0998 the
same, 130-207 m CPA).  ``bow_crossing_holds`` says when to hold the avoidance course instead: until
she is past or the way back no longer crosses her bow within close quarters.
"""

from __future__ import annotations

import math
from typing import Sequence

from . import colregs as _col
from .decide import HOLD_TOLERANCE               # (decide does not import this module: no cycle)
from .frames import wrap_pi
from .problem import Problem
from .rule17c import CLOSE_QUARTERS_MARGIN_FRAC, _cpa
from .types import DecisionSettings, OwnShip, Target

__all__ = ["crosses_ahead", "bow_crossing_holds"]


def crosses_ahead(own: OwnShip, t: Target, settings: DecisionSettings) -> bool:
    """True when ``own`` at its velocity crosses ahead of ``t`` at close quarters: she is under way
    (Rule 3(i)), on the own starboard side (relative bearing within ``abaft_beam_rad`` of ahead), on a
    course crossing the own one towards its port side (``colregs.crossing_to_port``: not meeting it),
    not being overtaken by the own ship (``colregs.own_ship_overtaking``, Rule 13: a vessel converging
    from ahead at a small angle is one the own ship comes up with), before her CPA within the TCPA
    gate, with the DCPA below close quarters (``colregs.CROSSING_AHEAD_R`` safety radii and
    ``CLOSE_QUARTERS_MARGIN_FRAC`` more: a report's noise) and her on the own starboard side at the
    CPA - the own ship passes ahead of her."""
    if t.speed_mps < _col.NOT_UNDER_WAY_SPEED_MPS:
        return False
    rn, re = t.north_m - own.north_m, t.east_m - own.east_m
    rb = wrap_pi(math.atan2(re, rn) - own.course_rad)
    if not 0.0 <= rb <= settings.abaft_beam_rad:
        return False                                   # not on the own starboard side
    if not _col.crossing_to_port(own.course_rad, t.course_rad):
        return False                                   # not crossing the own course towards its port side
    if _col.own_ship_overtaking(settings, (math.atan2(-re, -rn) - t.course_rad) % (2.0 * math.pi)):
        return False                                   # the own ship overtaking her (Rule 13): not crossing
    dcpa, tcpa = _cpa(own, t)
    if not (0.0 < tcpa <= settings.tcpa_threshold_s
            and dcpa < _col.CROSSING_AHEAD_R * settings.safety_radius_m * (1.0 + CLOSE_QUARTERS_MARGIN_FRAC)):
        return False
    wn = t.speed_mps * math.cos(t.course_rad) - own.speed_mps * math.cos(own.course_rad)
    we = t.speed_mps * math.sin(t.course_rad) - own.speed_mps * math.sin(own.course_rad)
    pn, pe = rn + wn * tcpa, re + we * tcpa            # her position from the own ship at the CPA
    return -pn * math.sin(own.course_rad) + pe * math.cos(own.course_rad) > 0.0   # on the own starboard side


def _safe(own: OwnShip, targets: Sequence[Target], settings: DecisionSettings) -> bool:
    """``own``'s velocity, as a zero manoeuvre from it, violates none of ``decide()``'s constraints
    beyond the band a committed manoeuvre is held in (``decide.HOLD_TOLERANCE``: a clearance within
    1 % of the safety region; a required side "broken" only by a pass at 98 % of the risk gate or
    more): no target's safety ellipse entered within the horizon, no required side broken
    (``Problem.fitness``).  The held course is the avoidance's, which passes astern of the
    vessel it keeps clear of - often within the risk gate (random-0-0309: 77 m astern, where the way
    back crossed 139 m ahead) - but clear of her ellipse.  It is a committed manoeuvre held on, and
    judged as one (session 20: random-0-0860's avoidance course grazed her ellipse by 0.4 %, the hold
    was refused, and the way back crossed 147 m ahead of her)."""
    return Problem(own, targets, settings).zero_violation() <= HOLD_TOLERANCE


def bow_crossing_holds(mission: OwnShip, held: OwnShip, targets: Sequence[Target],
                       settings: DecisionSettings) -> bool:
    """True when the mission course ``mission`` (the own ship on it, at its speed) crosses ahead of a
    vessel crossing from starboard at close quarters (``crosses_ahead``) and ``held`` (the own ship on
    the avoidance course and speed it is sailing) crosses ahead of no vessel and breaks none of
    ``decide()``'s constraints (``_safe``): then the avoidance goes on, until she is past (her CPA at the mission course
    behind) or the mission course passes her farther off or astern.  (An intercept back to the leg
    that crosses ahead of no vessel may be flown instead: the caller's choice.)"""
    if not targets or not any(crosses_ahead(mission, t, settings) for t in targets):
        return False
    return not any(crosses_ahead(held, t, settings) for t in targets) and _safe(held, targets, settings)
