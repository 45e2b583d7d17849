"""Seamanship on top of the paper's Eq 23 (pure): commitment, Rule 8(b) course alone, resolving an
encounter, and naming the rules an EMERGENCY breaks (docs/decision.md, "Seamanship").

Used by ``decide()`` after the solver (``service.decision.solve``); ``p`` is its ``Problem``."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from . import colregs as _col
from . import resolve as _res
from .solve import _axis, _mesh

if TYPE_CHECKING:   # pragma: no cover
    from .decide import Problem

__all__ = ["committed_box", "enlarge_boxes", "course_alone", "resolving", "never_clears", "with_margin",
           "starboard_on_a_tie", "log_resolution", "rules_broken", "turn_of"]

_DEG = math.pi / 180.0
_EPS_DC_RAD = 1e-4
_EPS_DV_MPS = 1e-4
#: below this own speed a course alteration does little: Rule 8(b)'s "course alone" is not preferred
COURSE_ALONE_MIN_SPEED_MPS = 1.5


def _turn_of(dc: float) -> int:
    return 1 if dc > _EPS_DC_RAD else (-1 if dc < -_EPS_DC_RAD else 0)


def _committed_box(bounds: np.ndarray, xc: np.ndarray) -> np.ndarray:
    """The commitment box: the committed manoeuvre ``xc`` may only grow on its own side (a starboard
    alteration stays starboard and at least as large; a speed reduction stays at least as large)."""
    B = bounds.copy()
    dv, dc = float(xc[0]), float(xc[1])
    if dc > _EPS_DC_RAD:
        B[1, 0] = max(B[1, 0], min(dc, B[1, 1]))
    elif dc < -_EPS_DC_RAD:
        B[1, 1] = min(B[1, 1], max(dc, B[1, 0]))
    if dv < -_EPS_DV_MPS:
        B[0, 1] = min(B[0, 1], max(dv, B[0, 0]))
    elif dv > _EPS_DV_MPS:
        B[0, 0] = max(B[0, 0], min(dv, B[0, 1]))
    for i in range(2):   # committed at the edge of the box: a sliver, not an empty interval
        if B[i, 1] - B[i, 0] < 1e-6:
            if B[i, 1] >= bounds[i, 1]:
                B[i, 0] = B[i, 1] - 1e-6
            else:
                B[i, 1] = B[i, 0] + 1e-6
    return B


#: the smallest further alteration / speed reduction a committed manoeuvre is enlarged by
ENLARGE_MIN_COURSE_RAD = math.radians(10.0)
ENLARGE_MIN_SPEED_MPS = 0.5


def _enlarge_boxes(bounds: np.ndarray, xc: np.ndarray, step_course_rad: float, step_speed_mps: float) -> list:
    """Boxes for a *substantial* enlargement of the committed manoeuvre ``xc`` (Rule 8(b): "a
    succession of small alterations ... should be avoided"), tried in order: its course alteration
    grown by at least ``step_course_rad`` on its own side; its speed reduction grown by at least
    ``step_speed_mps``; then the same with the smaller steps ``ENLARGE_MIN_*`` (10 deg, 0.5 m/s).
    Never a growth smaller than those (a boat still turning onto the committed course would otherwise
    be sent a degree more every cycle).  Empty boxes are left out."""
    base = _committed_box(bounds, xc)
    dv, dc = float(xc[0]), float(xc[1])
    out = []
    steps = [(step_course_rad, step_speed_mps)]
    if step_course_rad > ENLARGE_MIN_COURSE_RAD or step_speed_mps > ENLARGE_MIN_SPEED_MPS:
        steps.append((min(step_course_rad, ENLARGE_MIN_COURSE_RAD), min(step_speed_mps, ENLARGE_MIN_SPEED_MPS)))
    for sc, sv in steps:
        if abs(dc) > _EPS_DC_RAD:
            A = base.copy()
            if dc > 0.0:
                A[1, 0] = dc + sc
            else:
                A[1, 1] = dc - sc
            if A[1, 1] - A[1, 0] > 1e-9:
                out.append(A)
        if dv <= _EPS_DV_MPS:
            V = base.copy()
            V[0, 1] = min(V[0, 1], min(dv, 0.0) - sv)
            if V[0, 1] - V[0, 0] > 1e-9:
                out.append(V)
    return out


def _course_alone(p: Problem) -> np.ndarray | None:
    """Rule 8(b): the smallest course alteration alone (0.5 deg steps, starboard first on a tie, the
    Rule 8 minimum itself included) of at most ``course_alone_max_rad`` that clears every constraint;
    None if there is none or the own ship is too slow for a course alteration to act."""
    s, B = p.settings, p.bounds
    lim = min(s.course_alone_max_rad, B[1, 1], -B[1, 0])
    if lim <= 0.0 or p.v0 < COURSE_ALONE_MIN_SPEED_MPS or not B[0, 0] <= 0.0 <= B[0, 1]:
        return None
    steps = np.arange(1, int(math.floor(lim / (0.5 * _DEG) + 1e-9)) + 1) * (0.5 * _DEG)
    r8 = s.rule8_min_course_change_rad
    if 0.0 < r8 <= lim:
        steps = np.unique(np.concatenate([steps[steps > r8], [r8]]))
    dc = np.column_stack([steps, -steps]).ravel()        # +a, -a, +b, -b, ... (starboard first)
    X = np.column_stack([np.zeros(dc.size), dc])
    ok = np.flatnonzero(p.fitness.violation(X) <= 0.0)
    return X[ok[0]].copy() if ok.size else None


#: a new manoeuvre found at the edge of its feasible set is pushed this far inside it (course / speed), so
#: that the next cycle's drift (the own ship still turning, a target's report) does not make it infeasible
#: by a hair and force an enlargement by a whole Rule 8 step a fraction of a second later
COMMIT_MARGIN_COURSE_RAD = math.radians(3.0)
COMMIT_MARGIN_SPEED_MPS = 0.25


def _with_margin(p: Problem, x: np.ndarray) -> np.ndarray:
    """``x`` moved ``COMMIT_MARGIN_*`` further on its own side (course alteration larger, speed reduction
    larger) when that is inside the box and still clears every constraint; else ``x``.  A course
    alteration at the Rule 8 minimum is left alone unless the minimum is also (nearly) a target's edge:
    the same alteration ``COMMIT_MARGIN_COURSE_RAD`` smaller would not clear every target."""
    dv, dc = float(x[0]), float(x[1])
    B, r8 = p.bounds, p.settings.rule8_min_course_change_rad
    y = x.copy()
    if abs(dc) > _EPS_DC_RAD:
        if abs(abs(dc) - r8) <= 1e-6:
            smaller = np.array([dv, dc - math.copysign(COMMIT_MARGIN_COURSE_RAD, dc)])
            pt = p.fitness.per_target(smaller)
            if not (pt.size and float(np.max(pt)) > 0.0):
                return x
        y[1] = min(max(dc + math.copysign(COMMIT_MARGIN_COURSE_RAD, dc), B[1, 0]), B[1, 1])
    elif abs(dc) <= _EPS_DC_RAD and dv < -_EPS_DV_MPS:
        y[0] = min(max(dv - COMMIT_MARGIN_SPEED_MPS, B[0, 0]), B[0, 1])
    else:
        return x
    return y if float(p.fitness.violation(y[None, :])[0]) <= 0.0 else x


def _starboard_on_a_tie(p: Problem, x: np.ndarray) -> np.ndarray:
    """A course alteration alone to port is replaced by the same alteration to starboard when that
    clears every constraint too: the two cost the same under Eq 23 and the seaman's default is
    starboard (the spirit of Rules 14, 15 and 17(c)); a tie broken by the solver's search order is no
    reason to go to port (campaign random-0-0014: port, the port side closing mid-turn, then a change
    of side - a weave)."""
    if abs(float(x[0])) > _EPS_DV_MPS or float(x[1]) >= -_EPS_DC_RAD or -float(x[1]) > float(p.bounds[1, 1]):
        return x
    m = np.array([float(x[0]), -float(x[1])])
    return m if float(p.fitness.violation(m[None, :])[0]) <= 0.0 else x


#: extra path per metre of cross-track error charged for the return to the leg: tan(15 deg), a 30 deg
#: return's (service.returnleg).  Since session 19 the service returns at 15 deg, half that, but this
#: stays a weight: charging the return actually flown made 19 campaign runs trade a speed resolution
#: (path ~1.00) for a course alteration (1.09-1.58), and one mission went uncompleted (docs/decision.md,
#: "Session 19")
RETURN_PATH_PER_M = math.tan(math.radians(15.0))
#: a manoeuvre that loses this much more time than the best resolving one is replaced by it
RESOLVE_FACTOR = 1.25


def time_lost_s(p: Problem, X: np.ndarray, ttc: np.ndarray) -> np.ndarray:
    """Mission time lost by holding each manoeuvre for its time to clear and then returning to the
    leg: the along-track distance not made good plus the return's extra path, over the mission speed."""
    v0 = max(p.v0, 1e-6)
    v = np.maximum(0.0, p.v0 + X[:, 0])
    t = np.where(np.isfinite(ttc), ttc, _res.SPAN_S)
    # going faster than the mission earns nothing: the mission speed is what the autopilot flies
    # (Rover clamps guided speed to WP_SPEED) and a speed-up is no way to give way
    along = np.minimum(v, v0) * np.cos(X[:, 1])
    return t * (1.0 - along / v0) + RETURN_PATH_PER_M * np.abs(v * np.sin(X[:, 1])) * t / v0


#: a time lost within this much of the best resolving manoeuvre's counts as no worse (s): the grid's
#: 10 deg x 0.5 m/s steps make small differences noise, and a course alteration is not to be traded
#: for a speed cut to save seconds (Rule 8(b): "alteration of course alone may be the most effective")
RESOLVE_SLACK_S = 15.0


def _resolution_grid(p: Problem) -> np.ndarray:
    """The feasible manoeuvres of the 10 deg x 0.5 m/s grid over ``p.bounds`` (plus the Rule 8
    minimum alteration; speed reductions only: a speed-up is no way to give way and Rover clamps
    guided speed to WP_SPEED)."""
    s, B = p.settings, p.bounds
    r8 = s.rule8_min_course_change_rad
    key = (np.ascontiguousarray(B, dtype=float).tobytes(), r8)     # (bit patterns: signed zeros apart)
    G = _GRIDS.get(key)
    if G is None:      # the same box every cycle of an encounter (the mission speed's bounds)
        gc = _axis(float(B[1, 0]), float(B[1, 1]), 10.0 * _DEG)
        if r8 > 0.0:
            gc = np.unique(np.concatenate([gc, [c for c in (r8, -r8) if B[1, 0] <= c <= B[1, 1]]]))
        G = _mesh(_axis(float(B[0, 0]), min(0.0, float(B[0, 1])), 0.5), gc)
        if len(_GRIDS) >= _GRIDS_MAX:
            _GRIDS.clear()
        _GRIDS[key] = G
    return G[p.fitness.violation(G) <= 0.0]


#: ``_resolution_grid``'s unfiltered grids by (box, Rule 8 minimum): a pure function of them (never
#: written to: the filter above copies)
_GRIDS: dict[tuple, np.ndarray] = {}
_GRIDS_MAX = 256


def _resolving(p: Problem, x: np.ndarray, info: dict) -> np.ndarray:
    """``x``, or a manoeuvre that ends the remembered encounters at less cost in mission time.

    Among the feasible manoeuvres of a 10 deg x 0.5 m/s grid (``_resolution_grid``) that end every
    encounter within ``SPAN_S`` (``resolve.time_to_clear``), the measure is the mission time lost
    (``time_lost_s``: holding the manoeuvre until clear, then returning to the leg).  ``x`` (the Rule
    8(b) / Eq 23 choice) is kept when it ends the encounters too and loses no more than
    ``RESOLVE_FACTOR`` times the least loss (plus ``RESOLVE_SLACK_S``); otherwise the least-loss grid
    manoeuvre ending them within ``H = max(RESOLVE_S, RESOLVE_FACTOR x`` the quickest time to clear``)``
    replaces it (then Eq 23 on a tie): a vessel alongside is let past with speed rather than escorted
    for minutes on a parallel course.  An encounter with a distant vessel simply takes time to end
    whatever the own ship does; there the quickest manoeuvre is no better than any other, and only the
    time lost counts.  If no grid manoeuvre ends the encounters, ``x`` stands."""
    idx = p.active.nonzero()[0]
    if idx.size == 0:
        return x
    t_x = float(_res.time_to_clear(p, x, idx)[0])
    info["time_to_clear_s"] = t_x
    G = _resolution_grid(p)
    if G.shape[0] == 0:
        return x
    ttc = _res.time_to_clear(p, G, idx)
    ends = np.isfinite(ttc)
    if not np.count_nonzero(ends):
        return x
    lost = time_lost_s(p, G, ttc)
    lost_x = float(time_lost_s(p, x[None, :], np.array([t_x]))[0])
    info["time_lost_s"] = lost_x
    if math.isfinite(t_x) and lost_x <= RESOLVE_FACTOR * float(np.min(lost[ends])) + RESOLVE_SLACK_S:
        return x
    horizon = max(_res.RESOLVE_S, RESOLVE_FACTOR * float(np.min(ttc)))
    cand = np.flatnonzero(ttc <= horizon)
    cost = p.fitness.cost(G)
    k = int(cand[np.lexsort((cost[cand], np.round(lost[cand], 0)))[0]])   # least time lost, then Eq 23
    info["resolved_from_x"] = (float(x[0]), float(x[1]))
    info["time_to_clear_s"] = float(ttc[k])
    info["time_lost_s"] = float(lost[k])
    return G[k].copy()


def log_resolution(p: Problem, x: np.ndarray, x_resolved: np.ndarray, info: dict) -> None:
    """``info``'s time to clear and time lost describe the manoeuvre decided (``x``, after the commitment
    margin), not the one ``_resolving`` chose (``x_resolved``) when the margin moved it."""
    if "time_to_clear_s" not in info or np.array_equal(x, x_resolved):
        return
    idx = p.active.nonzero()[0]
    ttc = _res.time_to_clear(p, x, idx)
    info["time_to_clear_s"] = float(ttc[0])
    info["time_lost_s"] = float(time_lost_s(p, np.atleast_2d(x), ttc)[0])


def never_clears(p: Problem, x: np.ndarray, full=None) -> bool:
    """True when holding the committed ``x`` is no way to end the remembered encounters: it never ends
    them (``resolve.time_to_clear`` beyond its span: a stop in front of a vessel that has stopped
    too), or ``x`` is a speed change alone that does not end them within ``RESOLVE_S`` while some
    feasible course alteration would (following a slower vessel for minutes instead of overtaking
    it).  Replacing a speed change by a course alteration is no change of side: no weave.  ``full``
    (a callable) gives the problem over the whole manoeuvre box for that search (default ``p``)."""
    idx = p.active.nonzero()[0]
    if idx.size == 0:
        return False
    t_x = float(_res.time_to_clear(p, x, idx)[0])
    if not np.isfinite(t_x):
        return True
    if abs(float(x[1])) > _EPS_DC_RAD or t_x <= _res.RESOLVE_S:
        return False
    q = p if full is None else full()
    G = _resolution_grid(q)
    G = G[np.abs(G[:, 1]) > _EPS_DC_RAD]
    return bool(G.shape[0]) and bool(np.count_nonzero(_res.time_to_clear(q, G, idx) <= _res.RESOLVE_S))


def _rules_broken(p: Problem, dc: float) -> list[str]:
    """The rules an EMERGENCY manoeuvre breaks (its side/turn restrictions are dropped)."""
    out = []
    if dc < -_EPS_DC_RAD:
        if (p.actor & (p.enc == _col.E_HEAD)).any():
            out.append("Rule 14 (port turn head-on)")
        if (p.actor & (p.enc == _col.E_GIVE)).any():
            out.append("Rule 15 (port turn, crossing)")
        if (p.risk & (p.enc == _col.E_STAND)).any():
            out.append("Rule 17(c) (port turn, vessel on the port side)")
    if dc > _EPS_DC_RAD and p.turn_max:
        out.append("turn restriction (starboard)")
    return out


committed_box, enlarge_boxes, course_alone, resolving, rules_broken, turn_of, with_margin, starboard_on_a_tie = (
    _committed_box, _enlarge_boxes, _course_alone, _resolving, _rules_broken, _turn_of, _with_margin, _starboard_on_a_tie)
