"""Rule 15 for every vessel crossing from starboard, risk or not (pure; docs/decision.md, "Session 11").

Rule 15: "the vessel which has the other on her own starboard side shall keep out of the way and
shall, if the circumstances of the case admit, avoid crossing ahead of the other vessel."  The
fitness enforces the passing side only for the vessels that are a risk (inside the DCPA gate) and
only while the new motion is still a risk for them; a manoeuvre made for *another* vessel (or a
vessel that alters the wrong way after the own ship's alteration) can still take the own ship
across the bow of a vessel crossing from starboard that then comes to close quarters, outside the
gate (campaign random-0-0039 / -0092: passed 193 / 178 m off; -0009: 107 m off after her wrong
turn).  Counting such vessels as risks to be cleared and held made the own ship alter early for
vessels that were never a risk and hold it for minutes (docs/decision.md, session 9); here they
are a *constraint on the manoeuvre only*: a manoeuvre that would cross such a vessel's bow at close
quarters (``CLOSE_QUARTERS_R`` safety radii) is not chosen when another clears, and a committed one
that has come to do so is not held.

The crossing is judged as the campaign's evaluator judges it (``campaign.motion.bow_crossing_range_m``):
in her frame, the own ship crossing her course line ahead of her; with both velocities constant, at
``t* = -lat / (u . n)`` (``lat``: the own ship's offset to her starboard, ``n`` her starboard unit
vector), ahead when her along-track offset then is positive.  "Close quarters" is the least
distance over the next ``tcpa_threshold_s`` below ``CLOSE_QUARTERS_R x R``.
"""

from __future__ import annotations

import math

import numpy as np

from . import colregs as _col

__all__ = ["CLOSE_QUARTERS_R", "NEW_MARGIN_FRAC", "SLACKEN_STEP_MPS", "encounters_all", "crossing_from_starboard", "crosses_bow", "rule15_ok",
           "rule15_alternative"]

#: close quarters, in safety radii: the campaign evaluator's line for Rule 15's "crossing ahead" (4 R)
CLOSE_QUARTERS_R = 4.0
#: a *new* manoeuvre must keep this fraction more than close quarters from such a vessel (hysteresis:
#: a held one is released only below close quarters itself, so a report's noise does not flip it)
NEW_MARGIN_FRAC = 0.1


def encounters_all(p) -> np.ndarray:
    """Per target of the problem ``p``: her ``colregs`` encounter class at the own reference velocity
    whatever the risk gate says (``colregs.classify`` with every target taken as a risk; ``E_NO`` for
    all under the ``paper`` profile)."""
    s = p.settings
    if p.n == 0 or s.profile != "colregs":
        return np.full(p.n, _col.E_NO, dtype=np.int8)
    A = np.array([[t.course_rad, t.speed_mps] for t in p.targets], dtype=float)
    from .problem import ROWS
    aspect = p.matrix[ROWS["aspect"]]
    enc, _, _, _ = _col.classify(s, p.c0, p.v0, A[:, 0], A[:, 1], p.rel_bearing, aspect,
                                 np.ones(p.n, dtype=bool), p.dcpa, p.tcpa)
    return enc


def crossing_from_starboard(p) -> np.ndarray:
    """Per target of ``p``: a vessel under way crossing from the own starboard side (Rule 15: the own
    ship is the give-way vessel), risk or not (``encounters_all``)."""
    return encounters_all(p) == _col.E_GIVE


def _leg(lat0, lon0, ulat, ulon, t0, t1):
    """One leg of relative motion in her frame (the own ship at ``(lat0, lon0)`` at ``t0``, moving at
    ``(ulat, ulon)`` until ``t1``; arrays): (crossing her course line ahead of her on the leg, the least
    distance on it)."""
    dur = np.maximum(t1 - t0, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_x = np.where(np.abs(ulat) > 1e-9, -lat0 / ulat, np.inf)
    on = (t_x > 0.0) & (t_x <= dur)
    ahead = on & (lon0 + ulon * np.where(on, t_x, 0.0) > 0.0)
    w2 = ulat * ulat + ulon * ulon
    with np.errstate(divide="ignore", invalid="ignore"):
        t_c = np.where(w2 > 1e-12, -(lat0 * ulat + lon0 * ulon) / w2, 0.0)
    t_c = np.clip(t_c, 0.0, dur)
    return ahead, np.hypot(lat0 + ulat * t_c, lon0 + ulon * t_c)


def crosses_bow(p, X: np.ndarray, mask: np.ndarray, margin_frac: float = 0.0) -> np.ndarray:
    """Per manoeuvre row ``(dv, dc)`` of ``X`` (against ``p.v0``, ``p.c0``): does holding it take the own
    ship across the bow of a target of ``mask`` (Rule 15) with the least distance over the next
    ``tcpa_threshold_s`` below ``CLOSE_QUARTERS_R x R x (1 + margin_frac)``?  Targets at constant
    velocity; the manoeuvre held throughout (what decide() commits to: it is held until the
    encounters are past and clear)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    out = np.zeros(X.shape[0], dtype=bool)
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return out
    s = p.settings
    limit = CLOSE_QUARTERS_R * s.safety_radius_m * (1.0 + margin_frac)
    horizon = s.tcpa_threshold_s
    own = p.own
    course = p.c0 + X[:, 1]
    speed = np.maximum(0.0, p.v0 + X[:, 0])
    un, ue = speed * np.cos(course), speed * np.sin(course)            # (M,) own velocity, north / east
    for k in idx.tolist():
        t = p.targets[k]
        cn, ce = math.cos(t.course_rad), math.sin(t.course_rad)        # her course, unit (north, east)
        rn, re = own.north_m - t.north_m, own.east_m - t.east_m          # the own ship from her
        lat0 = -rn * ce + re * cn                                        # + = on her starboard side
        lon0 = rn * cn + re * ce                                         # + = ahead of her
        ulat = -un * ce + ue * cn                                        # her own velocity has no lateral part
        ulon = un * cn + ue * ce - t.speed_mps
        ahead, dmin = _leg(lat0, lon0, ulat, ulon, 0.0, horizon)
        out |= ahead & (dmin < limit)
    return out


def rule15_ok(p, x: np.ndarray, margin_frac: float = NEW_MARGIN_FRAC) -> bool:
    """Holding ``x`` until the encounters are clear, then the reference velocity, crosses the bow of no
    vessel crossing from starboard at close quarters (``margin_frac``: a new manoeuvre's hysteresis)."""
    mask = crossing_from_starboard(p)
    return not (np.count_nonzero(mask) and bool(crosses_bow(p, x, mask, margin_frac)[0]))


#: the speed steps an alternative slackens by (m/s)
SLACKEN_STEP_MPS = 0.25


def rule15_alternative(p, x: np.ndarray, info: dict) -> np.ndarray:
    """``x``, or - when ``x`` is a speed reduction alone and holding it would cross the bow of a vessel crossing from starboard at close
    quarters (Rule 15: "avoid crossing ahead", "if the circumstances of the case admit") - the same
    course alteration at the least further speed reduction (``SLACKEN_STEP_MPS`` steps down to the
    box's minimum speed) that clears every constraint and lets her pass ahead (Rule 8(e): "slacken her
    speed").  Only that: a larger alteration as the alternative (the resolution grid's least time
    lost) was an 83-90 deg turn whose way back crossed the same bow anyway (random-0-0040 / -0044), and
    a course alteration slackened as well left random-0-0023 never handed back: a course alteration is
    left alone (the way back after it, not the alteration, is what crosses).  If none does, ``x``
    stands (the circumstances do not admit)."""
    if abs(float(x[1])) > 1e-4 or float(x[0]) >= 0.0:
        return x            # a course alteration: left alone (see the docstring)
    mask = crossing_from_starboard(p)
    if not np.count_nonzero(mask) or not crosses_bow(p, x, mask, NEW_MARGIN_FRAC)[0]:
        return x
    info["rule15_crossing_ahead_x"] = (float(x[0]), float(x[1]))
    lo = float(p.bounds[0, 0])
    n = int(math.floor((float(x[0]) - lo) / SLACKEN_STEP_MPS + 1e-9))
    if n < 1:
        info["rule15"] = "no alternative"
        return x
    dv = float(x[0]) - SLACKEN_STEP_MPS * np.arange(1, n + 1)
    C = np.column_stack([dv, np.full(n, float(x[1]))])
    ok = (p.fitness.violation(C) <= 0.0) & ~crosses_bow(p, C, mask, NEW_MARGIN_FRAC)
    if not np.count_nonzero(ok):
        info["rule15"] = "no alternative"
        return x
    info["rule15"] = "slackened"
    return C[int(np.flatnonzero(ok)[0])].copy()
