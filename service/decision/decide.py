"""``decide(own_ship, targets, settings) -> Decision``: the decision core's entry point (pure).

Pipeline (docs/decision.md has the full story):

1. **Validate** inputs; a NaN, a negative size or speed, or a bad setting raises ``ValueError``
   naming the field (e.g. ``targets[3].speed_mps``).
2. **Assess** every target (vectorised): range, bearing, DCPA/TCPA (geometry.relative_cpa), exact
   cone membership over the horizon, the risk gate (``dcpa < dcpa_threshold_m`` and
   ``0 <= tcpa <= tcpa_threshold_s``, or inside the exact cone), COLREGS encounter/role/side
   (``colregs.classify``).
3. **No action** needed: no risk target -> ``Action.KEEP``; only stand-on targets (Rule 17(a)(i))
   -> ``Action.STAND_ON``; both keep course and speed.
4. **Solve** ``min k1|dv| + k2|dc|`` under the constraints of every target at once
   (``fitness.Fitness``), over ``dv in [min_speed - v, max_speed - v]``,
   ``dc in [-max_course_change, +max_course_change]``:

   a. a coarse sweep of the decision space (``sweep_course_step_rad`` x ``sweep_speed_step_mps``,
      default 5 deg x 0.25 m/s, one vectorised evaluation);
   b. the optimizer (``settings.method``, ICS by default) seeded through ``x0`` with the sweep's
      best points, at 4 nests x 1 iteration (the sweep and the scan carry the accuracy, the
      optimizer adds exploration); with ``solver = "ics"`` instead, the paper's ICS at
      ``population`` x ``iterations`` alone is the decision (steps a, c, d are skipped);
   c. a cost-ordered scan of the 0.5 deg x 0.05 m/s lattice for the first feasible point cheaper
      than the incumbent (compiled, early exit), plus the box edges (stop / full speed);
   d. a local refinement: nested grids (0.1 deg x 0.01 m/s, 0.02 deg x 0.002 m/s,
      0.004 deg x 0.0004 m/s) around the best point.
   The result is the best of (a)-(d), so it is never worse than the coarse sweep.
5. **Emergency**: if no feasible manoeuvre is found, the least-bad one is returned with
   ``Action.EMERGENCY``: it maximises the minimum over all targets of the exact horizon clearance
   in safety-ellipse units (``dmin``: exact DCPA / safety radius for a circle), plus
   ``1e-3 x`` the mean of ``min(dmin, 1)`` (so a hopeless target does not hide the others), then the
   lowest cost.  COLREGS side/turn restrictions are dropped in an emergency (safety first).

Degenerate inputs: zero own speed (course alterations do nothing until speed is added: defined
by the same maths); a co-located target (range < 1 mm) is placed 1 mm dead ahead, so it is inside
its ellipse and only an opening velocity is feasible; no targets -> ``KEEP``; many targets are one
vectorised evaluation (targets that cannot reach the own ship's safety ellipse within the horizon
at any admissible speed are pruned from the constraint set).

Default weights (``DecisionSettings``): ``k1 = 1`` per m/s, ``k2 = 2`` per rad.  A course alteration
``dc`` changes the own velocity by ``v dc`` m/s, a speed alteration by ``dv``; per m/s of velocity
change a course alteration costs ``k2 / v`` (0.4 at 5 m/s) against ``k1 = 1`` for speed, so course
is preferred at ordinary speeds, as the paper asks (§4.3) and Rule 8(b) suggests; only below
2 m/s do speed changes become the cheaper lever.

Compute time is measured with ``time.perf_counter`` (measurement only, never logic).
"""

from __future__ import annotations

import dataclasses
import math
import operator
import time
from typing import Sequence

import numpy as np

from . import colregs as _col
from . import resolve as _res
from . import _setup_kernel as _sk
from .frames import wrap_2pi, wrap_pi
from .geometry import relative_cpa
from .memory import EncounterMemory, Manoeuvre
from .optimize import METHODS
from .problem import _NO_HINT, ROWS, Problem, _assess_numpy, _finite, _target_matrix  # noqa: F401
from .seamanship import (_EPS_DC_RAD, _EPS_DV_MPS, COURSE_ALONE_MIN_SPEED_MPS, _committed_box,  # noqa: F401
                         ENLARGE_MIN_COURSE_RAD, ENLARGE_MIN_SPEED_MPS, _course_alone, _enlarge_boxes, _resolving, _rules_broken, _turn_of,
                         _starboard_on_a_tie, _with_margin, log_resolution, never_clears)
from .solve import (_LATTICE, _LATTICE_COARSE, _REFINE, _REFINE_ARR, _axis, _budget, _emergency,  # noqa: F401
                    _emergency_numpy, _emergency_offsets, _lattice, _local, _local_axes, _mesh, _mesh_point,
                    _mesh_screen, _offsets, _solve, _sorted_lattice, coarse_grid, fine_grid)
from .types import (Action, Decision, DecisionSettings, OptimizerReport, OwnShip, Target,
                    TargetAssessment)

__all__ = ["decide", "decide_unless_remembered", "build_problem", "Problem", "validate_settings", "coarse_grid",
           "fine_grid", "warmup", "kernels_cold"]

_DEG = math.pi / 180.0


# --------------------------------------------------------------------------- validation




#: settings objects already validated, by identity (frozen dataclasses: their values cannot change);
#: the object is kept as the value so that its id cannot be reused while it is in the table
_VALIDATED: dict[int, DecisionSettings] = {}
_DEFAULT_SETTINGS = DecisionSettings()


def validate_settings(s: DecisionSettings) -> None:
    """Raise ``ValueError`` naming the first bad field of ``s`` (a settings object that passed
    once is remembered by identity: ``DecisionSettings`` is frozen)."""
    if _VALIDATED.get(id(s)) is s:
        return
    _validate_settings(s)
    if len(_VALIDATED) >= 64:
        _VALIDATED.clear()
    _VALIDATED[id(s)] = s


def _validate_settings(s: DecisionSettings) -> None:
    if not isinstance(s, DecisionSettings):
        raise ValueError(f"settings must be a DecisionSettings, got {type(s).__name__}")
    if s.profile not in ("colregs", "paper"):
        raise ValueError(f"settings.profile must be 'colregs' or 'paper', got {s.profile!r}")
    if s.constraint_model not in ("exact", "linearised"):
        raise ValueError(f"settings.constraint_model must be 'exact' or 'linearised', got {s.constraint_model!r}")
    pos = ("safety_radius_m", "tcpa_threshold_s", "horizon_s", "sweep_course_step_rad", "sweep_speed_step_mps")
    nonneg = ("dcpa_threshold_m", "in_extremis_dcpa_m", "in_extremis_tcpa_s", "in_extremis_range_m", "k1", "k2",
              "min_speed_mps", "rule8_min_course_change_rad", "rule8_min_speed_change_frac", "head_on_bearing_tol_rad",
              "head_on_course_tol_rad", "clear_margin_frac", "course_alone_max_rad")
    for f in pos:
        if _finite(f"settings.{f}", getattr(s, f)) <= 0.0:
            raise ValueError(f"settings.{f} must be > 0, got {getattr(s, f)!r}")
    for f in nonneg:
        if _finite(f"settings.{f}", getattr(s, f)) < 0.0:
            raise ValueError(f"settings.{f} must be >= 0, got {getattr(s, f)!r}")
    mc = _finite("settings.max_course_change_rad", s.max_course_change_rad)
    if not 0.0 < mc <= math.pi:
        raise ValueError(f"settings.max_course_change_rad must be in (0, pi], got {mc!r}")
    if _finite("settings.max_speed_mps", s.max_speed_mps) <= s.min_speed_mps:
        raise ValueError(f"settings.max_speed_mps must be > settings.min_speed_mps, got {s.max_speed_mps!r}")
    ab = _finite("settings.abaft_beam_rad", s.abaft_beam_rad)
    if not math.pi / 2.0 <= ab < math.pi:
        raise ValueError(f"settings.abaft_beam_rad must be in [pi/2, pi), got {ab!r}")
    if s.method not in METHODS:
        raise ValueError(f"settings.method must be one of {METHODS}, got {s.method!r}")
    for f, lo in (("population", 4), ("iterations", 0)):
        v = getattr(s, f)
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"settings.{f} must be an int >= {lo}, got {v!r}")
    if s.seed is not None and (isinstance(s.seed, bool) or not isinstance(s.seed, (int, np.integer)) or s.seed < 0):
        raise ValueError(f"settings.seed must be None or an int >= 0, got {s.seed!r}")
    if s.solver not in ("hybrid", "ics"):
        raise ValueError(f"settings.solver must be 'hybrid' or 'ics', got {s.solver!r}")


_OWN_GET = operator.attrgetter("north_m", "east_m", "course_rad", "speed_mps", "length_m", "beam_m", "heading_rad")


def _validate_own(o: OwnShip) -> None:
    if not isinstance(o, OwnShip):
        raise ValueError(f"own_ship must be an OwnShip, got {type(o).__name__}")
    n, e, c, v, ln, bm, h = _OWN_GET(o)
    if (type(n) is float and type(e) is float and type(c) is float and type(v) is float and type(ln) is float
            and type(bm) is float and math.isfinite(n + e + c + v + ln + bm) and v >= 0.0 and ln >= 0.0
            and bm >= 0.0 and (h is None or (type(h) is float and math.isfinite(h)))):
        return          # the usual case, checked at once (the loop below names the first bad field)
    for f in ("north_m", "east_m", "course_rad", "speed_mps", "length_m", "beam_m"):
        v = _finite(f"own_ship.{f}", getattr(o, f))
        if f in ("speed_mps", "length_m", "beam_m") and v < 0.0:
            raise ValueError(f"own_ship.{f} must be >= 0, got {v!r}")
    if o.heading_rad is not None:
        _finite("own_ship.heading_rad", o.heading_rad)


def build_problem(own_ship: OwnShip, targets: Sequence[Target], settings: DecisionSettings,
                  memory: EncounterMemory | None = None, now_s: float = 0.0) -> Problem:
    """Validate and prepare (assessment + fitness) without solving."""
    validate_settings(settings)
    _validate_own(own_ship)
    if memory is not None and not isinstance(memory, EncounterMemory):
        raise ValueError(f"memory must be an EncounterMemory or None, got {type(memory).__name__}")
    return Problem(own_ship, targets, settings, memory, _finite("now_s", now_s))


def _assessments(p: Problem, x: np.ndarray | None, binding: np.ndarray | None) -> tuple[TargetAssessment, ...]:
    """``binding`` None: none binding (a KEEP / STAND_ON cycle, with ``x`` None: after = now)."""
    if p.n == 0:
        return ()
    dcpa, tcpa = p.dcpa.tolist(), p.tcpa.tolist()
    if x is None:
        da, ta = dcpa, tcpa
    else:
        t = p.arrays            # (not built for a KEEP / STAND_ON cycle: nothing else there needs it)
        ux, uy = p.fitness.own_velocity(np.atleast_2d(x))
        if _sk.cpa_after is not None:        # compiled: the same values, one call
            d_after, t_after = np.empty(p.n), np.empty(p.n)
            _sk.cpa_after(t.Lx, t.Ly, t.vx, t.vy, float(ux[0]), float(uy[0]), d_after, t_after)
            da, ta = d_after.tolist(), t_after.tolist()
        else:
            da, ta = relative_cpa(t.Lx, t.Ly, ux[0] - t.vx, uy[0] - t.vy)
            da, ta = np.asarray(da).tolist(), np.asarray(ta).tolist()
    E, R, S = _col.ENCOUNTERS, _col.ROLES, _col.SIDES
    cols = zip(p.targets, p.enc.tolist(), p.role.tolist(), p.side.tolist(), p.range.tolist(), p.bearing.tolist(),
               p.rel_bearing.tolist(), dcpa, tcpa, p.risk.tolist(), p.in_cone.tolist(),
               [False] * p.n if binding is None else binding.tolist(), da, ta)
    return tuple(TargetAssessment(tg.target_id, E[e], R[r], S[sd], rg, br, rb, dc, tc, rk, ic, bd, dca, tca)
                 for tg, e, r, sd, rg, br, rb, dc, tc, rk, ic, bd, dca, tca in cols)


def _binding(p: Problem, x: np.ndarray, feasible: bool) -> np.ndarray:
    """Targets whose constraint stops a 5 % smaller manoeuvre (feasible) / still violated (emergency)."""
    fit = p.fitness
    b = np.zeros(p.n, dtype=bool)
    if p.n == 0:
        return b
    probe = np.atleast_2d(x * (0.95 if feasible else 1.0))
    if feasible and not np.count_nonzero(x):
        return b
    if fit.exact:
        idx = fit.tc_index
        if idx.size:
            b[idx] = fit.per_target(probe[0]) > 0.0
    else:
        idx = p.arrays.lin.nonzero()[0]
        if idx.size:
            b[idx] = fit.linear_violations(probe, fit.tl)[0] > 0.0
    return b


def _describe(action: Action, dc: float, dv: float, p: Problem) -> str:
    if action is Action.KEEP:
        return "keep: no risk of collision"
    if action is Action.STAND_ON:
        return f"stand on (Rule 17(a)(i)): {p.n_standon} give-way target(s)"
    n_act = p.n_actor
    side = "starboard" if dc > 0 else "port"
    turn = f"alter {abs(math.degrees(dc)):.1f} deg to {side}" if abs(dc) > 1e-4 else "hold course"
    spd = f"speed {dv:+.2f} m/s" if abs(dv) > 1e-4 else "hold speed"
    head = "avoid" if action is Action.AVOID else "EMERGENCY (no feasible manoeuvre, least-bad)"
    return f"{head}: {turn}, {spd} for {n_act} threat(s)"


def _result(p: Problem, action: Action, x: np.ndarray, feasible: bool, res, info: dict, t_start: float,
            commitment: str, violation: float | None = None) -> Decision:
    """``violation``: ``p.fitness``'s at ``x`` when the caller has it (the held manoeuvre's check)."""
    fit = p.fitness
    dv, dc = float(x[0]), float(x[1])
    v0, c0 = p.v0, p.c0
    binding = _binding(p, x, feasible)
    info["violation"] = float(fit.violation(x[None, :])[0]) if violation is None else violation
    if not feasible:
        info["safety_score"] = float(fit.safety_score(x[None, :])[0])
        info["rules_broken"] = _rules_broken(p, dc)
    info["n_threats"] = p.n_actor
    info["n_stand_on"] = p.n_standon
    info["commitment"] = commitment
    if "sweep_x" in info:
        info["sweep_x"] = tuple(float(v) for v in info["sweep_x"])
    course, speed = wrap_2pi(c0 + dc), max(0.0, v0 + dv)
    old = p.memory_in.manoeuvre if p.memory_in is not None else None
    keep_since = old is not None and commitment in ("held", "enlarged")
    man = Manoeuvre(course, speed, _turn_of(dc), old.since_s if keep_since else p.now_s)
    reason = _describe(action, dc, dv, p)
    if commitment == "changed":
        reason += " (committed manoeuvre no longer clears: changed)"
    elif commitment == "unending":
        reason += " (committed manoeuvre would never end the encounter: changed)"
    if not feasible and info["rules_broken"]:
        reason += " breaking " + ", ".join(info["rules_broken"])
    opt = None if res is None else OptimizerReport(method=res.method, nit=int(res.nit), nfev=int(res.nfev),
                                                   fun=float(res.fun), seeded=True)
    return Decision(
        action=action, course_rad=course, speed_mps=speed, delta_course_rad=dc, delta_speed_mps=dv,
        cost=fit.cost_of(dv, dc), feasible=feasible, assessments=_assessments(p, x, binding),
        optimizer=opt, compute_time_s=time.perf_counter() - t_start, reason=reason, extra=info,
        memory=EncounterMemory(p.now_s, p.memory_targets, man))




def _crosses_a_bow(p: Problem) -> bool:
    """The mission velocity crosses ahead of a vessel crossing from starboard at close quarters (Rule 15,
    ``rule15.crosses_ahead``): no parallel leg then - the alteration passing astern of her is held on, as
    the service holds it on the way back (campaign random-0-0303, -0309, -0608, -0860, -0998 crossed
    ahead of her on a parallel leg that did not ask)."""
    from .rule15 import crosses_ahead     # (rule15 imports this module)
    return any(crosses_ahead(p.own, t, p.settings) for t in p.targets)


def _parallel_leg(p: Problem, committed, t_start: float) -> Decision:
    """The mission velocity itself, as the avoidance (a parallel leg), while every remembered encounter
    passes outside the risk gate at it (``Problem.passes_outside_gate``), it clears every constraint and
    crosses no bow (``_crosses_a_bow``): the committed course alteration has done its work.  Only for a
    course alteration alone: a committed speed change is held on (back at the mission speed the own ship
    comes up again with a vessel it slowed for: trafficgen 32 was re-engaged 69 deg later).  The
    commitment is kept (``memory.manoeuvre``): should she close again (a manoeuvre of hers), the
    alteration is resumed on the same side.  Holding the
    alteration on until she passes outside the gate *widened* by ``clear_margin_frac`` carried the boat
    that much further off (the head-on: 123 m off the leg for a 50 m radius; docs/decision.md, Session 22)."""
    d = _result(p, Action.AVOID, np.zeros(2), True, None, {}, t_start, "parallel", 0.0)
    n = int(np.count_nonzero(p.active))
    return dataclasses.replace(
        d, reason=f"avoid: parallel leg, the mission course passes {n} threat(s) outside the risk gate (Rule 8(d))",
        memory=dataclasses.replace(d.memory, manoeuvre=committed, parallel=True))


#: a committed manoeuvre is held while its violation stays within this (a clearance within 1 % of the safety
#: region: ``1 - |q|^2 <= 0.02``; a wrong-side pass only at >= 98 % of the risk gate).  The model turns the
#: own ship at once; the boat takes 10-20 s to turn, and an overtaking vessel closing from astern eats a
#: hair of the clearance meanwhile - enough, without the band, to enlarge or change side mid-turn (a weave)
HOLD_TOLERANCE = 0.02


def _snap_rule8(xc: np.ndarray, p: Problem) -> np.ndarray:
    """The committed manoeuvre re-expressed against the reference can land a hair under the Rule 8
    minimum it was chosen at (floating point; the 4-decimal log when replayed): snap it back onto
    the minimum, or the held alteration reads as "too small" and is enlarged at once."""
    s = p.settings
    x = xc.copy()
    r8c, r8v = s.rule8_min_course_change_rad, s.rule8_min_speed_change_frac * p.v0
    if r8c > 0.0 and r8c - 1e-5 <= abs(x[1]) < r8c:
        x[1] = math.copysign(r8c, x[1])
    if r8v > 0.0 and r8v - 1e-3 <= abs(x[0]) < r8v:
        x[0] = math.copysign(r8v, x[0])
    return _clip_box(x, p.bounds)


def _clip_box(x: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """``np.clip(x, bounds[:, 0], bounds[:, 1])`` for the 2-vector (its NaN and signed-zero results:
    ``a if a > b or a is NaN else b``), without numpy's per-call overhead (~5 us)."""
    out = []
    for v, (lo, hi) in zip(x.tolist(), bounds.tolist()):
        v = v if (v > lo or v != v) else lo
        out.append(v if (v < hi or v != v) else hi)
    return np.array(out)


def _solve_feasible(p: Problem):
    """Solve ``p``; returns (x, feasible, res, G, info)."""
    x, fx, res, G, info = _solve(p)
    feasible = float(p.fitness.violation(x[None, :])[0]) <= 0.0
    return x, feasible, res, G, info


def decide(own_ship: OwnShip, targets: Sequence[Target] = (), settings: DecisionSettings | None = None,
           memory: EncounterMemory | None = None, now_s: float | None = None) -> Decision:
    """Decide the new course and speed of the own ship (see module docstring).

    Returns a ``Decision`` with the absolute compass course and speed to command, the signed
    alteration (``+`` = starboard), the Eq 23 cost, feasibility, one ``TargetAssessment`` per
    target (in input order), the optimizer figures, the compute time and the encounter memory to
    pass to the next call (``memory``, with ``now_s`` the autopilot time of this call; see
    ``service.decision.memory``).  Never raises for a valid but hopeless situation
    (``Action.EMERGENCY``); raises ``ValueError`` for invalid input.

    Seamanship on top of the paper's Eq 23 (docs/decision.md, "Seamanship"):

    * **commitment** -- a remembered manoeuvre is held while it still clears every threat; if it no
      longer does, it is enlarged on the same side by a substantial step (the Rule 8 minimum
      alteration or speed change more, else 10 deg / 0.5 m/s more: ``_enlarge_boxes``, no "succession
      of small alterations"); only if none clears is the problem solved afresh
      (``extra["commitment"] = "changed"``).  This is a
      lexicographic change cost in front of Eq 23: first no change of side or kind, then Eq 23.
    * **course alone** (Rule 8(b)) -- a new manoeuvre is a course alteration alone when one of at most
      ``course_alone_max_rad`` clears (``_course_alone``), else the Eq 23 optimum.
    * **no empty takeover** -- when doing nothing already clears every constraint (a target inside the
      risk gate but outside the safety region), the action is ``KEEP`` (watching), not a zero "avoid".
    """
    t_start = time.perf_counter()
    p, settings, now_s = _first_problem(own_ship, targets, settings, memory, now_s)
    return _decided(p, own_ship, targets, settings, memory, now_s, t_start)


def _first_problem(own_ship: OwnShip, targets: Sequence[Target], settings: DecisionSettings | None,
                   memory: EncounterMemory | None, now_s: float | None) -> tuple[Problem, DecisionSettings, float]:
    """``decide``'s defaults (the default settings; the memory's time, else 0) and its first problem."""
    settings = _DEFAULT_SETTINGS if settings is None else settings
    if now_s is None:
        now_s = memory.t_s if memory is not None else 0.0
    return build_problem(own_ship, targets, settings, memory, now_s), settings, now_s


def _decided(p: Problem, own_ship: OwnShip, targets: Sequence[Target], settings: DecisionSettings,
             memory: EncounterMemory | None, now_s: float, t_start: float) -> Decision:
    """``decide``'s decision on its first problem ``p`` (built from the other arguments)."""
    v0, c0 = p.v0, p.c0
    if not p.needs_action:
        action = Action.STAND_ON if p.n_standon else Action.KEEP
        return Decision(action=action, course_rad=wrap_2pi(c0), speed_mps=v0, delta_course_rad=0.0,
                        delta_speed_mps=0.0, cost=0.0, feasible=True,
                        assessments=_assessments(p, None, None), optimizer=None,
                        compute_time_s=time.perf_counter() - t_start, reason=_describe(action, 0.0, 0.0, p),
                        extra={"n_threats": 0, "n_stand_on": p.n_standon},
                        memory=EncounterMemory(p.now_s, p.memory_targets, None))
    committed = memory.manoeuvre if memory is not None else None
    if committed is not None:
        B = p.bounds
        xc = _snap_rule8(np.array([min(max(committed.speed_mps - v0, B[0, 0]), B[0, 1]),
                                   min(max(wrap_pi(committed.course_rad - c0), B[1, 0]), B[1, 1])]), p)
        p.bounds = _committed_box(B, xc)      # before the fitness is built: it takes the box
        if (abs(xc[0]) <= _EPS_DV_MPS and p.passes_outside_gate(memory.parallel)
                and p.zero_violation() <= 0.0 and not _crosses_a_bow(p)):
            return _parallel_leg(p, committed, t_start)
        viol_c = float(p.fitness.violation(xc[None, :])[0])
        holds = viol_c <= HOLD_TOLERANCE and (abs(xc[0]) > _EPS_DV_MPS or abs(xc[1]) > _EPS_DC_RAD)
        stuck = holds and never_clears(p, xc, lambda: build_problem(own_ship, targets, settings, memory, now_s))
        if holds and not stuck:
            return _result(p, Action.AVOID, xc, True, None, {}, t_start, "held", viol_c)
        if not holds:
            step_c = settings.rule8_min_course_change_rad or ENLARGE_MIN_COURSE_RAD
            step_v = max(settings.rule8_min_speed_change_frac * v0, ENLARGE_MIN_SPEED_MPS)
            for Bx in _enlarge_boxes(B, xc, step_c, step_v):
                q = build_problem(own_ship, targets, settings, memory, now_s)
                q.bounds = Bx
                x, feasible, res, G, info = _solve_feasible(q)
                if feasible:
                    return _result(q, Action.AVOID, _with_margin(q, x), True, res, info, t_start, "enlarged")
        held = p
        p = build_problem(own_ship, targets, settings, memory, now_s)   # the full box, afresh
        commitment = "unending" if stuck else "changed"
    else:
        commitment = "new"
    x, feasible, res, G, info = _solve_feasible(p)
    if not feasible and p.n_crossing_ahead:
        # Rule 15 "if the circumstances of the case admit": the vessels that are not a risk but must not
        # have their bows crossed (colregs.crossing_ahead_forbidden) make no manoeuvre infeasible that is
        # feasible without them (a 90 deg EMERGENCY turn to port for them, in a variant of session 16).
        # Solved again without them when the sweep finds a point that clears then (the search that
        # proves infeasibility is the costly part: twice, decide()'s p99 went past 2 ms); the emergency's
        # least-bad manoeuvre is chosen without them either way
        q = build_problem(own_ship, targets, settings, memory, now_s)
        q.crossing_ahead_rule = False
        fG, _ = _mesh_screen(q.fitness, *G)
        if float(np.min(fG)) < q.fitness.P0:
            x, feasible, res, G, info = _solve_feasible(q)
        p = q
        info["crossing_ahead_relaxed"] = True
    if commitment == "unending" and feasible and never_clears(p, x):
        # the replacement never ends the encounter either: re-solving every cycle was a succession of
        # 1 deg changes (Rule 8(b); random-0-0010, 43 -> 42 -> 41 deg): the committed one is held
        return _result(held, Action.AVOID, xc, True, None, {}, t_start, "held", viol_c)
    if feasible:
        if abs(x[0]) <= _EPS_DV_MPS and abs(x[1]) <= _EPS_DC_RAD:
            # nothing to do: every constraint holds at the present velocity (risk gate, not safety region)
            d = _result(p, Action.KEEP, np.zeros(2), True, res, info, t_start, "none")
            return dataclasses.replace(d, reason="keep: inside the risk gate, clear of the safety region",
                                       memory=dataclasses.replace(d.memory, manoeuvre=None))
        if abs(x[0]) > _EPS_DV_MPS:
            xa = _course_alone(p)
            if xa is not None:
                info["eq23_x"] = (float(x[0]), float(x[1]))
                x = xa
        if memory is not None:     # a manoeuvre to commit to: one that ends the encounter, off the edge
            xr = _resolving(p, _starboard_on_a_tie(p, x), info)
            x = _with_margin(p, xr)
            log_resolution(p, x, xr, info)
        return _result(p, Action.AVOID, x, True, res, info, t_start, commitment)
    x = _emergency(p, G, [x, np.asarray(res.x, dtype=float), info["sweep_x"]])
    return _result(p, Action.EMERGENCY, x, False, res, info, t_start, commitment)


def decide_unless_remembered(own_ship: OwnShip, targets: Sequence[Target] = (),
                             settings: DecisionSettings | None = None, memory: EncounterMemory | None = None,
                             now_s: float | None = None) -> Decision | None:
    """``decide(own_ship, targets, settings, memory, now_s)``, or None - without solving - when its
    problem remembers an encounter (``Problem.memory_targets``): every decision of the call carries
    that tuple (the same inputs, the same tuple whichever problem of the call it is), so that decision
    would not be clear (``Decision.memory.active``), whatever it decided.  For a caller that needs a
    decision only when it is clear (the service's way back).  The same decisions and errors as
    ``decide`` (tested against it)."""
    t_start = time.perf_counter()
    p, settings, now_s = _first_problem(own_ship, targets, settings, memory, now_s)
    if p.memory_targets:
        return None
    return _decided(p, own_ship, targets, settings, memory, now_s, t_start)


def kernels_cold() -> bool:
    """Whether ``warmup()`` will compile (numba's on-disk cache lacks a kernel for this machine): a
    look at the cache's index files, ~0.3 s with numba's import; False without numba."""
    from . import _precompile

    return bool(_precompile.cold_groups())


def warmup(settings: DecisionSettings | None = None) -> float:
    """Compile/load the numba kernels (~8 s cold on 2 idle cores, in two processes; ~0.5 s from the
    on-disk cache) by running a
    normal and an emergency decision with ``settings`` (default: ``DecisionSettings()``) and, when
    those differ, with the defaults too; call once at service start-up with the settings the
    service will use (e.g. ``method="cs"`` compiles its own loop).  Returns the seconds taken."""
    t0 = time.perf_counter()
    from . import _precompile      # a cold cache: half of the kernels compiled in a second process

    _precompile.warm_cache()
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    ring = [Target(f"w{k}", 120.0 * math.cos(k * math.pi / 6), 120.0 * math.sin(k * math.pi / 6),
                   k * math.pi / 6 + math.pi, 6.0) for k in range(12)]
    for s in {id(x): x for x in (settings, _DEFAULT_SETTINGS) if x is not None}.values():
        decide(own, [Target("warmup", 1000.0, 0.0, math.pi, 5.0)], s)
        d = decide(own, ring, s, memory=EncounterMemory(), now_s=0.0)
        p = build_problem(own, ring, s, d.memory, 0.2)       # a remembered encounter: resolve's kernel
        _res.time_to_clear(p, np.zeros((1, 2)), np.arange(p.n))
    return time.perf_counter() - t0
