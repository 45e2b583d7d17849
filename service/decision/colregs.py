"""COLREGS encounter classification per target (pure, vectorised over targets).

Two profiles (``DecisionSettings.profile``):

``"colregs"`` (default) -- Rules 13-17, using the relative bearing of the target from the own ship
AND the relative bearing of the own ship from the target (aspect) AND the course difference.
Checked in this order:

1. **Overtaking** (Rule 13(b)): the own ship comes up with the target from more than 22.5 deg
   abaft the target's beam, i.e. the own ship's bearing relative to the target's course is in
   ``(112.5 deg, 247.5 deg)`` (``settings.abaft_beam_rad``).  Own ship = give-way (Rule 13(a):
   keep out of the way), either side (``Side.ANY``; the least-cost side wins, which in practice
   keeps the course difference small), no turn restriction.
2. **Being overtaken** (Rule 13 from the other side): the target bears more than 22.5 deg abaft the
   own ship's beam.  Own ship = stand-on (Rule 17(a)(i)).
3. **Head-on** (Rule 14): the target is within ``head_on_bearing_tol_rad`` (10 deg) of dead ahead
   and its course is within ``head_on_course_tol_rad`` (15 deg) of the reciprocal.  Rule 14's
   "masthead lights in a line or nearly in a line" is conventionally about +-6 deg; it is widened to
   cover AIS COG noise of several degrees, as Rule 14(c) asks ("in any doubt ... assume that it
   does exist").  Own ship = give-way, alters to starboard (``turn = +1``, no port alteration) and
   passes port to port (``Side.PORT``: the target stays on the own ship's port side).
4. **Crossing** (Rule 15): target on the starboard side (relative bearing in ``[0, 112.5 deg]``)
   -> give-way, must not cross ahead: ``Side.PORT`` (the own ship passes astern of the target, the
   target passes on the own ship's port side) and no alteration to port (``turn = +1``; slowing down
   is allowed).  Target on the port side -> stand-on (Rule 17(a)(i)): keep course and speed.

A stand-on vessel (crossing or being overtaken) becomes ``Role.IN_EXTREMIS`` (Rule 17(a)(ii),
17(b)) when its current DCPA < ``in_extremis_dcpa_m``, ``TCPA >= 0`` and either ``TCPA <=
in_extremis_tcpa_s`` or - a vessel crossing from port - her range is within ``in_extremis_range_m``
(Rule 17(b)'s "so close", in space as well as in time: a vessel converging at 1.5 m/s is 90 m off
60 s before her CPA, random-0-0385; 150 m is the campaign evaluator's in-extremis range, 3 R.  Not
for a vessel overtaking the own ship: she passes close by nature, and acting for one closing at
walking pace 110 m astern sped the boat past its waypoint, random-0-0834): the give-way vessel is
then evidently not taking appropriate action (a pure function has no track history, so "evidently
not acting" is judged by the geometry having closed to the in-extremis gate).  It then acts; in a
crossing it does not alter course to port for a vessel on its own port side (Rule 17(c): ``turn =
+1``).  Being overtaken, it turns away from the side the overtaking vessel
passes on (set in ``decide.Problem`` from the CPA side, after the encounter memory: not a rule of
the text, seamanship - not across her track).

``"paper"`` -- Fan et al. 2021 Fig 5 exactly, on the course difference alone.  The paper measures
angles anticlockwise, so its course difference "starting from the USV course" is
``beta - alpha = (own compass course - target compass course)``; e.g. own north, target heading
west (crossing from starboard): difference 90 deg, in the paper's starboard-crossing sector.

* ``[0, 45] U [315, 360)``: overtaking if the own ship is faster -> "turns left" (``turn = -1``,
  target kept on the own ship's starboard side); otherwise being overtaken (the paper does not
  treat it; it avoids every risk target, so: give-way, any side).
* ``[165, 195]``: head-on -> turn right (``turn = +1``, ``Side.PORT``).
* ``(45, 165)``: crossing on the starboard side -> turn right (``turn = +1``, ``Side.PORT``).
* ``(195, 315)``: crossing on the port side -> **turn left** (``turn = -1``, ``Side.STARBOARD``).
  This contradicts COLREGS Rule 17 (the own ship is the stand-on vessel) and is kept only as the
  paper's profile.  The paper has no stand-on role: every risk target is given way to.

Targets outside the risk gate are ``Encounter.NO_RISK`` / ``Role.NONE`` in both profiles.
"""

from __future__ import annotations

import math

import numpy as np

from .frames import wrap_2pi, wrap_pi
from .types import DecisionSettings, Encounter, Role, Side

__all__ = ["ENCOUNTERS", "ROLES", "SIDES", "CROSSING_AHEAD_R", "CROSSING_TO_PORT_RAD", "classify",
           "crossing_ahead_forbidden", "crossing_to_port", "own_ship_overtaking"]

#: integer codes used in the vectorised arrays -> enums
ENCOUNTERS = (Encounter.NO_RISK, Encounter.HEAD_ON, Encounter.CROSSING_GIVE_WAY,
              Encounter.CROSSING_STAND_ON, Encounter.OVERTAKING, Encounter.BEING_OVERTAKEN,
              Encounter.NOT_UNDER_WAY)
ROLES = (Role.NONE, Role.GIVE_WAY, Role.STAND_ON, Role.IN_EXTREMIS)
# side sign: -1 = Side.PORT (target kept on own port side), +1 = Side.STARBOARD, 0 = Side.ANY
SIDES = {0: Side.ANY, -1: Side.PORT, 1: Side.STARBOARD}

E_NO, E_HEAD, E_GIVE, E_STAND, E_OVT, E_OVTN, E_NUW = range(7)

#: below this speed over ground a target is *not under way* (COLREGS Rule 3(i): at anchor, made fast
#: to the shore, aground - or simply stopped): the crossing, head-on and overtaking rules (13-15) and
#: the stand-on duty (17) are rules between vessels under way, so she has no give-way or stand-on
#: role towards us; we keep out of her way on either side (Rule 2(a), good seamanship), as from any
#: obstacle.  0.25 m/s = 0.5 kn: an anchored vessel swinging on her chain, an AIS SOG of 0.1-0.4 kn.
NOT_UNDER_WAY_SPEED_MPS = 0.25
R_NONE, R_GIVE, R_STAND, R_EXT = range(4)

_DEG = math.pi / 180.0


def _assign(out: np.ndarray, conds, values) -> None:
    """``np.select`` semantics (first true condition wins) without its overhead: assign in reverse."""
    for c, v in zip(reversed(conds), reversed(values)):
        out[c] = v


def own_ship_overtaking(settings: DecisionSettings, aspect_rad):
    """Rule 13(b): the own ship comes up with her from "more than 22.5 degrees abaft her beam" - her
    aspect (the bearing of the own ship from her, from her course, in ``[0, 2 pi)``) strictly within
    ``(abaft_beam, 2 pi - abaft_beam)``.  A bool for a float, a mask for an array (``classify``,
    ``crossing_ahead_forbidden``, ``rule15.crosses_ahead``; the compiled set-up has its own copy)."""
    beam = settings.abaft_beam_rad
    return (aspect_rad > beam) & (aspect_rad < 2.0 * math.pi - beam)


def classify(settings: DecisionSettings, own_course_rad: float, own_speed_mps: float,
             target_course_rad, target_speed_mps, relative_bearing_rad, aspect_rad,
             risk, dcpa_m, tcpa_s, hint=None, range_m=None):
    """Classify every target (arrays of shape (T,)).

    ``relative_bearing_rad``: compass bearing of the target from the own ship minus the own
    course, in ``[0, 2 pi)``; ``aspect_rad``: bearing of the own ship from the target minus the
    target's course, in ``[0, 2 pi)``; ``risk``: the DCPA/TCPA risk gate (bool); ``dcpa_m``/``tcpa_s``
    at the current velocities (for the Rule 17 in-extremis gate); ``range_m`` (optional, the range of
    each target): the in-extremis range gate ``in_extremis_range_m`` for a vessel crossing from port
    (without it, the TCPA window alone).

    A target slower than ``NOT_UNDER_WAY_SPEED_MPS`` is ``E_NUW`` (not under way, Rule 3(i)): give-way
    role on either side, whatever her bearing or heading (``colregs`` profile; the paper's Fig 5 has
    no such class).

    ``hint`` (optional int array of ``ENCOUNTERS`` codes, -1 = none): the caller's memory of an
    overtaking situation, COLREGS Rule 13(d) -- a target remembered as ``E_OVT`` (own ship
    overtaking) or ``E_OVTN`` (own ship being overtaken) keeps that classification, whatever the
    bearing has become, while it is a risk ("until finally past and clear").  ``colregs`` profile only.

    Returns int arrays ``(encounter, role, side_sign, turn_sign)``: codes index ``ENCOUNTERS`` and
    ``ROLES``; ``side_sign`` -1 port / +1 starboard / 0 any (see ``SIDES``); ``turn_sign`` +1 = no
    alteration to port allowed, -1 = no alteration to starboard allowed, 0 = free.
    """
    rb = np.asarray(relative_bearing_rad, dtype=float)
    asp = np.asarray(aspect_rad, dtype=float)
    risk = np.asarray(risk, dtype=bool)
    tc = np.asarray(target_course_rad, dtype=float)
    n = rb.shape[0]
    enc = np.full(n, E_NO, dtype=np.int8)
    role = np.full(n, R_NONE, dtype=np.int8)
    side = np.zeros(n, dtype=np.int8)
    turn = np.zeros(n, dtype=np.int8)
    if n == 0:
        return enc, role, side, turn

    if settings.profile == "paper":
        diff = wrap_2pi(own_course_rad - tc) / _DEG          # paper's anticlockwise difference
        same = (diff <= 45.0) | (diff >= 315.0)
        faster = own_speed_mps > np.asarray(target_speed_mps, dtype=float)
        head = (diff >= 165.0) & (diff <= 195.0)
        stbd = (diff > 45.0) & (diff < 165.0)
        port = (diff > 195.0) & (diff < 315.0)
        conds = [same & faster, same & ~faster, head, stbd, port]
        _assign(enc, conds, [E_OVT, E_OVTN, E_HEAD, E_GIVE, E_STAND])
        _assign(side, conds, [1, 0, -1, -1, 1])
        _assign(turn, conds, [-1, 0, 1, 1, -1])
        role[:] = R_GIVE
    elif settings.profile == "colregs":
        beam = settings.abaft_beam_rad
        overtaking = own_ship_overtaking(settings, asp)
        overtaken = (rb > beam) & (rb < 2.0 * math.pi - beam)
        head = (np.abs(wrap_pi(rb)) <= settings.head_on_bearing_tol_rad) & \
               (np.abs(wrap_pi(tc - own_course_rad - math.pi)) <= settings.head_on_course_tol_rad)
        stbd = rb <= beam
        if hint is not None:   # Rule 13(d): once overtaking, overtaking until finally past and clear
            h = np.asarray(hint)
            overtaking = np.where(h == E_OVT, True, np.where(h == E_OVTN, False, overtaking))
            overtaken = np.where(h == E_OVTN, True, np.where(h == E_OVT, False, overtaken))
        still = np.asarray(target_speed_mps, dtype=float) < NOT_UNDER_WAY_SPEED_MPS   # Rule 3(i)
        conds = [still, overtaking, overtaken, head, stbd]
        enc[:] = E_STAND
        role[:] = R_STAND
        _assign(enc, conds, [E_NUW, E_OVT, E_OVTN, E_HEAD, E_GIVE])
        _assign(role, conds, [R_GIVE, R_GIVE, R_STAND, R_GIVE, R_GIVE])
        _assign(side, conds, [0, 0, 0, -1, -1])
        _assign(turn, conds, [0, 0, 0, 1, 1])
        # Rule 17(a)(ii)/(b): the stand-on vessel acts in extremis
        tcpa = np.asarray(tcpa_s, dtype=float)
        soon = tcpa <= settings.in_extremis_tcpa_s
        if range_m is not None and settings.in_extremis_range_m > 0.0:   # ... or so close in space (17(b)),
            soon = soon | ((np.asarray(range_m, dtype=float) <= settings.in_extremis_range_m)   # crossing
                           & (enc == E_STAND))
        extremis = (role == R_STAND) & (np.asarray(dcpa_m, dtype=float) < settings.in_extremis_dcpa_m) & \
                   (tcpa >= 0.0) & soon
        role[extremis] = R_EXT
        # Rule 17(c): in a crossing, do not alter to port for a vessel on the own port side
        turn[extremis & (enc == E_STAND)] = 1
    else:  # validated earlier; defensive
        raise ValueError(f"settings.profile must be 'colregs' or 'paper', got {settings.profile!r}")

    enc[~risk] = E_NO
    role[~risk] = R_NONE
    side[~risk] = 0
    turn[~risk] = 0
    return enc, role, side, turn


#: close quarters for Rule 15's "crossing ahead", in safety radii: the way back to the mission may not
#: cross ahead of a vessel crossing from starboard nearer than this (``service.decision.rule15``).  The
#: radius decide() plans with carries the campaign's 20 % margin and the own hull (1.2 x 50 m + 4.3 m =
#: 64.3 m, 1.29 R_min), so 3 of them is the campaign evaluator's line, 4 R_min (193 vs 200 m); with 4
#: (257 m, and 10 % more) the way back waited for vessels it passed 250 m ahead of (session 16: the
#: 231 cases that changed, path sum +4.8 against +3.8)
CROSSING_AHEAD_R = 3.0


#: her course, from the own course, crossing it towards its port side: the paper's Fig 5 crossing
#: sector (45-165 deg between the courses) on that side, and on to within 5 deg of parallel - a vessel
#: on the starboard beam or quarter converging at 5-45 deg that the own ship is not overtaking (Rule
#: 13: she is forward of 22.5 deg abaft *her* beam) is crossing too (Rule 15 names no angle; session 17:
#: campaign random-0-0309, -0834: altered to starboard across the bow of such a vessel converging at
#: 12-22 deg, 154 and 85 m ahead of her).  Within 15 deg of reciprocal she is meeting (Rule 14), not
#: crossing, and passing her starboard to starboard outside the risk gate is no crossing of her bow
#: (random-0-0693: barred, 33 deg to starboard became 69)
CROSSING_TO_PORT_RAD = (math.radians(195.0), math.radians(355.0))


def crossing_to_port(own_course_rad: float, target_course_rad):
    """The targets on a course crossing the own one towards its port side (``CROSSING_TO_PORT_RAD``:
    her course 195-355 deg from the own): for one on the starboard side, "passing astern" is
    ``Side.PORT`` (she crosses ahead of the own ship from starboard to port); one heading to starboard
    has no bow the own course meets, and one meeting the own ship is Rule 14's."""
    d = wrap_2pi(np.asarray(target_course_rad, dtype=float) - own_course_rad)
    lo, hi = CROSSING_TO_PORT_RAD
    return (d > lo) & (d < hi)


def crossing_ahead_forbidden(settings: DecisionSettings, own_course_rad: float, target_course_rad,
                             relative_bearing_rad, aspect_rad, target_speed_mps, risk) -> np.ndarray:
    """Rule 15 for a vessel that is *not* a risk now: the mask of targets a manoeuvre must not pass
    ahead of (``Problem.arrays`` gives them ``Side.PORT``: enforced, as for a risk vessel, for a new
    motion that brings her within the risk gate).

    Rule 15: "the vessel which has the other on her own starboard side shall keep out of the way and
    shall, if the circumstances of the case admit, avoid crossing ahead of the other vessel."  A vessel
    on the starboard side (relative bearing ``[0, abaft_beam]``) that the own ship is not overtaking
    (her aspect forward of her beam), under way (Rule 3(i)), on a course crossing the own one towards
    its port side (``crossing_to_port``) and outside the risk gate at the present velocities becomes a
    crossing give-way vessel the moment an alteration for *another* vessel brings her CPA within the
    gate - and that alteration must then pass astern of her, as one for her would (session 16: campaign
    random-0-0092, -0777, -0834, -0939, -0990: altered for one vessel across the bow of another crossing
    from starboard, 85-370 m ahead of her, passing 76-180 m off).  Enforced below close quarters instead
    (3 safety radii) the same crossings were mended, and a speed cut that passed 173 m ahead of one
    became a 90 deg alteration (random-0-0171, path 0.997 -> 1.193): not landed.  ``decide`` drops the
    bar when nothing complies with it ("if the circumstances of the case admit").  ``colregs`` profile
    only (the paper constrains only its risk targets)."""
    rb = np.asarray(relative_bearing_rad, dtype=float)
    if settings.profile != "colregs" or rb.shape[0] == 0:
        return np.zeros(rb.shape[0], dtype=bool)
    asp = np.asarray(aspect_rad, dtype=float)
    beam = settings.abaft_beam_rad
    overtaking = own_ship_overtaking(settings, asp)
    return (rb <= beam) & ~overtaking & (np.asarray(target_speed_mps, dtype=float) >= NOT_UNDER_WAY_SPEED_MPS) \
        & ~np.asarray(risk, dtype=bool) & crossing_to_port(own_course_rad, target_course_rad)
