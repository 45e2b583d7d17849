"""The decision problem: what ``decide`` derives from its inputs before solving (pure; ``decide``
re-exports it).  Per-target geometry at the current velocities (compiled ``_setup_kernel.assess``, or the
numpy reference ``_assess_numpy``), COLREGS classification, the encounter memory applied
(``memory.recall``), and - built on first use, since a KEEP / STAND_ON cycle needs none of them -
the solver's inputs: the target arrays, the decision-space bounds, the turn restrictions and the
fitness.
"""

from __future__ import annotations

import functools
import math
import operator
from typing import Sequence

import numpy as np

from . import _setup_kernel as _sk
from . import colregs as _col
from . import memory as _mem
from .fitness import Fitness, TargetArrays
from .frames import compass_of_xy, compass_to_paper, velocity_xy, wrap_2pi
from .geometry import (cone_angles_ellipse, ellipse_scale_matrix, ellipse_semi_axes, exact_min_clearance,
                       gamma_angle, in_cone, phi_angle, relative_cpa)
from .memory import EncounterMemory
from .types import DecisionSettings, OwnShip, Target

__all__ = ["Problem", "ROWS", "COLOCATED_M", "clear_at_rest"]

COLOCATED_M = 1e-3
_ZERO_X = np.zeros((1, 2))      # the zero manoeuvre (no change of speed or course), as a batch of one


def _finite(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return v


_TFIELDS = ("north_m", "east_m", "course_rad", "speed_mps", "length_m", "beam_m")
_TGET = operator.attrgetter(*_TFIELDS)


def _target_matrix(targets: Sequence[Target]) -> np.ndarray:
    return _check_matrix(_target_rows(targets))


def _target_rows(targets: Sequence[Target]) -> np.ndarray:
    """The (T, 6) matrix of the targets' ``_TFIELDS``, type-checked (``_check_matrix`` checks values)."""
    for i, t in enumerate(targets):
        if type(t) is not Target and not isinstance(t, Target):
            raise ValueError(f"targets[{i}] must be a Target, got {type(t).__name__}")
    rows = list(map(_TGET, targets))
    if not rows:
        return np.zeros((0, len(_TFIELDS)))
    try:
        return np.array(rows, dtype=float)
    except (TypeError, ValueError):
        for i, r in enumerate(rows):
            for f, v in zip(_TFIELDS, r):
                _finite(f"targets[{i}].{f}", v)
        raise


def _check_matrix(A: np.ndarray) -> np.ndarray:
    """``A`` if every value is finite and every speed and size >= 0, else ``ValueError`` naming the first."""
    if A.shape[0] == 0:
        return A
    bad = ~np.isfinite(A)
    bad[:, 3:] |= A[:, 3:] < 0.0
    if bad.any():
        i, j = map(int, np.argwhere(bad)[0])
        v = A[i, j]
        what = "finite" if not math.isfinite(v) else ">= 0"
        raise ValueError(f"targets[{i}].{_TFIELDS[j]} must be {what}, got {v!r}")
    return A


# --------------------------------------------------------------------------- problem

_HINT_CODES = {e: i for i, e in enumerate(_col.ENCOUNTERS)}
#: per role code (``colregs.ROLES``): acts (give-way, in extremis), stands on, in extremis
_ACTOR_ROLE = np.array([r in (_col.R_GIVE, _col.R_EXT) for r in range(len(_col.ROLES))])
_STAND_ROLE = np.array([r == _col.R_STAND for r in range(len(_col.ROLES))])
_EXT_ROLE = np.array([r == _col.R_EXT for r in range(len(_col.ROLES))])
_NO_HINT = np.zeros(0, dtype=np.int8)   # (writeable: a read-only array is another numba type)


def _hint_codes(targets: Sequence[Target]) -> np.ndarray | None:
    """The targets' ``encounter_hint`` as encounter codes (-1: none), or None when no target has one."""
    if all(t.encounter_hint is None for t in targets):
        return None
    return np.array([_HINT_CODES.get(t.encounter_hint, -1) if t.encounter_hint is not None else -1
                     for t in targets], dtype=np.int8)


#: rows of the per-target matrix (rows 0-12 are the fitness kernel's layout, see ``_kernels``)
ROWS = {k: i for i, k in enumerate(
    ("Lx", "Ly", "vx", "vy", "m00", "m01", "m10", "m11", "q0x", "q0y", "q0n2", "inside", "side", "range",
     "bearing", "rel_bearing", "aspect", "dcpa", "tcpa", "in_cone", "risk", "clear", "wx", "wy", "a", "b"))}


def _assess_numpy(A: np.ndarray, own: OwnShip, s: DecisionSettings) -> np.ndarray:
    """Per-target geometry at the current velocities (numpy reference of ``_setup_kernel.assess``):
    relative position/velocity, DCPA/TCPA (``relative_cpa``), bearings, ellipse map (Eqs 13-14),
    exact cone over the horizon, risk gate, reachability prune."""
    n = A.shape[0]
    M = np.zeros((len(ROWS), n))
    if n == 0:
        return M
    r = ROWS
    tn, te, tc, ts, tl, tb = (A[:, j] for j in range(6))
    c0, v0 = float(own.course_rad), float(own.speed_mps)
    Lx, Ly = te - own.east_m, tn - own.north_m
    rng = np.hypot(Lx, Ly)
    co = rng < COLOCATED_M
    if co.any():   # co-located: put the target 1 mm dead ahead (documented)
        Lx = np.where(co, COLOCATED_M * math.sin(c0), Lx)
        Ly = np.where(co, COLOCATED_M * math.cos(c0), Ly)
    vtx, vty = velocity_xy(tc, ts)
    ux, uy = velocity_xy(c0, v0)
    wx, wy = ux - vtx, uy - vty
    dcpa, tcpa = relative_cpa(Lx, Ly, wx, wy)
    bearing = compass_of_xy(Lx, Ly)
    a, b = ellipse_semi_axes(tl, tb, s.safety_radius_m)
    m00, m01, m10, m11 = ellipse_scale_matrix(compass_to_paper(tc), a, b)
    q0x, q0y = -(m00 * Lx + m01 * Ly), -(m10 * Lx + m11 * Ly)
    q0n = np.hypot(q0x, q0y)
    inside = q0n <= 1.0
    qwx, qwy = m00 * wx + m01 * wy, m10 * wx + m11 * wy
    dmin0, _ = exact_min_clearance(q0x, q0y, qwx, qwy, s.horizon_s)
    in_cone = np.where(inside, q0x * qwx + q0y * qwy <= 0.0, dmin0 < 1.0)
    risk = in_cone | ((dcpa < s.dcpa_threshold_m) & (tcpa >= 0.0) & (tcpa <= s.tcpa_threshold_s))
    reach = (s.max_speed_mps + ts) * s.horizon_s / np.minimum(a, b)
    vals = dict(Lx=Lx, Ly=Ly, vx=vtx, vy=vty, m00=m00, m01=m01, m10=m10, m11=m11, q0x=q0x, q0y=q0y,
                q0n2=q0x * q0x + q0y * q0y, inside=inside, side=0.0, range=rng, bearing=bearing,
                rel_bearing=wrap_2pi(bearing - c0), aspect=wrap_2pi(bearing + math.pi - tc), dcpa=dcpa, tcpa=tcpa,
                in_cone=in_cone, risk=risk, clear=q0n - reach <= 1.0, wx=wx, wy=wy, a=a, b=b)
    for k, v in vals.items():
        M[r[k]] = v
    return M


class Problem:
    """Everything ``decide`` derives from the inputs before solving (also used by bench/)."""

    #: Rule 15 for the vessels that are not a risk (``colregs.crossing_ahead_forbidden``); ``decide``
    #: clears it, before the solver's inputs are built, when no manoeuvre complies with it
    crossing_ahead_rule = True
    #: how many targets that rule constrains (set with the solver's inputs, ``arrays``)
    n_crossing_ahead = 0
    #: the exact model's constrained targets in ``Fitness``'s order when ``arrays`` has computed it (compiled)
    _tc_order = None

    def __init__(self, own: OwnShip, targets: Sequence[Target], settings: DecisionSettings,
                 memory: EncounterMemory | None = None, now_s: float = 0.0):
        s = settings
        self.settings = s
        self.own = own
        self.targets = tuple(targets)
        A = _target_rows(self.targets)
        self._A = A
        n = A.shape[0]
        self.n = n
        c0, v0 = float(own.course_rad), float(own.speed_mps)
        self.c0, self.v0 = c0, v0
        if _sk.setup is not None and n:
            self._init_compiled(A, own, s, c0, v0, memory, now_s)
            return
        # the numpy path: no numba (the compiled set-up above does all of this when there is), or no target
        A = _check_matrix(A)
        tn, te, tc, ts, tl, tb = (A[:, j] for j in range(6))
        M = _assess_numpy(A, own, s)
        self.matrix = M
        r = ROWS
        Lx, Ly, vtx, vty = M[r["Lx"]], M[r["Ly"]], M[r["vx"]], M[r["vy"]]
        wx, wy = M[r["wx"]], M[r["wy"]]
        a, b = M[r["a"]], M[r["b"]]
        inside = M[r["inside"]] > 0.0
        self.range, self.bearing, self.rel_bearing = M[r["range"]], M[r["bearing"]], M[r["rel_bearing"]]
        aspect = M[r["aspect"]]
        self.dcpa, self.tcpa = M[r["dcpa"]], M[r["tcpa"]]
        self.in_cone, self.risk = M[r["in_cone"]] > 0.0, M[r["risk"]] > 0.0
        hint = _hint_codes(self.targets)
        self.enc, self.role, self.side, self.turn = _col.classify(
            s, c0, v0, tc, ts, self.rel_bearing, aspect, self.risk, self.dcpa, self.tcpa, hint, self.range)
        extremis = (self.dcpa < s.in_extremis_dcpa_m) & (self.tcpa >= 0.0) & (self.tcpa <= s.in_extremis_tcpa_s)
        self.risk = self.risk.copy()
        # the target's offset to starboard of the own course at the CPA (for "passing on the agreed side")
        tc_pos = np.maximum(self.tcpa, 0.0)
        px, py = Lx - wx * tc_pos, Ly - wy * tc_pos
        cpa_stbd = px * math.cos(c0) - py * math.sin(c0)
        rel_speed = np.hypot(wx, wy)

        def clear_of(side, role):
            return _mem.past_and_clear(self.in_cone, self.dcpa, self.tcpa, self.range, rel_speed, cpa_stbd, side, s,
                                       passing=role == _col.R_GIVE, under_way=ts >= _col.NOT_UNDER_WAY_SPEED_MPS)

        self._finish(s, memory, now_s, extremis, clear_of, cpa_stbd,
                     lambda: (Lx, Ly, wx, wy, tc, a, b, inside, vtx, vty), ts)

    def _init_compiled(self, A: np.ndarray, own: OwnShip, s: DecisionSettings, c0: float, v0: float,
                       memory: EncounterMemory | None, now_s: float) -> None:
        """``__init__``'s numeric part in one compiled call (``_setup_kernel``: the same values)."""
        n = A.shape[0]
        prm = _sk.settings_params(s, COLOCATED_M)
        prm[0], prm[1], prm[2], prm[3] = own.north_m, own.east_m, c0, v0
        hint = _hint_codes(self.targets)
        if hint is None:
            hint = _NO_HINT
        M = np.empty((len(ROWS), n))
        C = np.empty((4, n), dtype=np.int8)
        X = np.empty((3, n))
        B = np.empty((3, n), dtype=bool)
        if _sk.setup_flags(A, prm, hint, M, C, X, B) >= 0:
            _check_matrix(A)                      # raises, naming the first bad value
        self.matrix = M
        r = ROWS
        self.range, self.bearing, self.rel_bearing = M[r["range"]], M[r["bearing"]], M[r["rel_bearing"]]
        self.dcpa, self.tcpa = M[r["dcpa"]], M[r["tcpa"]]
        # (the masks M[in_cone] > 0.0, M[risk] > 0.0 and X[extremis] > 0.0, made in the same call)
        self.in_cone, self.risk, extremis = B
        self.enc, self.role, self.side, self.turn = C

        def geom():                     # (for the solver's inputs: not needed by a KEEP / STAND_ON cycle)
            return (M[r["Lx"]], M[r["Ly"]], M[r["wx"]], M[r["wy"]], A[:, 2], M[r["a"]], M[r["b"]],
                    M[r["inside"]] > 0.0, M[r["vx"]], M[r["vy"]])

        def clear_of(side, role):       # memory.past_and_clear, compiled (the same answer)
            out = np.empty(n, dtype=bool)
            wide = s.dcpa_threshold_m * (1.0 + s.clear_margin_frac)
            _sk.clear(M, X, side, role, np.array([wide, s.tcpa_threshold_s, _col.R_GIVE, _mem.FAR_CLEAR_GATES * wide]),
                      A[:, 3] >= _col.NOT_UNDER_WAY_SPEED_MPS, out)
            return out

        self._finish(s, memory, now_s, extremis, clear_of, X[1], geom, A[:, 3])

    def _finish(self, s: DecisionSettings, memory: EncounterMemory | None, now_s: float, extremis: np.ndarray,
                clear_of, cpa_stbd: np.ndarray, geom, speed_mps: np.ndarray) -> None:
        """The encounter memory applied, the actors, Rule 17 for an overtaking vessel (both paths).
        ``clear_of(side, role)``: ``memory.past_and_clear`` per target for those sides and roles;
        ``geom()``: the solver inputs' per-target arrays (called only when the solver needs them);
        ``speed_mps``: the targets' speeds (a remembered vessel that has stopped, or got under way
        again, is released: ``memory.recall``)."""
        # encounter memory (service.decision.memory): latched classes, in-extremis latch, past and clear
        self._cpa_stbd = cpa_stbd
        self.now_s = float(now_s)
        self.memory_in = memory
        near = None     # the in-extremis range gate for a remembered crossing (colregs.classify's for a new one)
        if memory is not None and memory.targets and s.in_extremis_range_m > 0.0:
            near = (self.dcpa < s.in_extremis_dcpa_m) & (self.tcpa >= 0.0) & (self.range <= s.in_extremis_range_m)
        self.active, self.memory_targets = _mem.recall(
            memory, [t.target_id for t in self.targets], self.now_s, self.enc, self.role, self.side, self.turn, self.risk,
            clear_of, extremis, s.profile == "colregs",
            speed_mps=speed_mps, report_of=self._report_of, near=near)
        # (role codes through tables: one numpy operation for "give-way or in extremis", not three)
        role = self.role
        if _sk.actors is not None and self.n:     # compiled: the same masks and counts, one call
            out = np.empty((2, self.n), dtype=bool)
            self.n_actor, self.n_standon, n_ovt = _sk.actors(self.risk, role, self.enc, _ACTOR_ROLE, _STAND_ROLE,
                                                             _EXT_ROLE, _col.E_OVTN, out)
            self.actor, self.standon = out
        else:
            self.actor = self.risk & _ACTOR_ROLE[role]
            self.standon = self.risk & _STAND_ROLE[role]
            self.n_actor, self.n_standon = int(np.count_nonzero(self.actor)), int(np.count_nonzero(self.standon))
            n_ovt = None
        # Rule 17(a)(ii)/(b) for a vessel overtaking the own ship (Rule 17(c) is for crossings): acting
        # in extremis, the own ship turns away from the side she passes on, not across her track
        # (random-0-0013: 36 deg to port for a vessel passing 15 m to port, infeasible 4 s later, then
        # starboard - a weave).  (In extremis acts: the actor mask needs testing only when some is.)
        if self.n_actor and n_ovt != 0:
            ovt = self.actor & _EXT_ROLE[role] & (self.enc == _col.E_OVTN)
            if np.count_nonzero(ovt):
                self.turn = np.where(ovt & (cpa_stbd < 0.0), 1, np.where(ovt & (cpa_stbd > 0.0), -1, self.turn)
                                     ).astype(np.int8)
        self._geom = geom
        # the rest (solver inputs) is built on first use: a KEEP / STAND_ON cycle needs none of it

    def passes_outside_gate(self, staying: bool = False) -> bool:
        """``memory.passes_outside_gate`` at this velocity (the mission's, for the service) for the encounters
        remembered and not yet past and clear: ``decide`` sails it as a parallel leg (Session 22);
        ``staying``: already on it (the narrowed gate)."""
        if not self.n:
            return False
        M, r = self.matrix, ROWS
        return _mem.passes_outside_gate(self.active, self.in_cone, self.dcpa, self.tcpa, self.range,
                                        np.hypot(M[r["wx"]], M[r["wy"]]), self._cpa_stbd, self.side, self.settings,
                                        passing=self.role == _col.R_GIVE, staying=staying)

    def _report_of(self, j: int) -> float | None:
        """Target ``j``'s report time (``Target.report_s``: a stop is confirmed by a later report)."""
        return self.targets[j].report_s

    @functools.cached_property
    def bounds(self) -> np.ndarray:
        """Bounds of the decision space: speed row, course row (the present speed is always admissible:
        an own ship a little above max_speed_mps - e.g. Rover overshooting WP_SPEED after a turn - must
        not be forced into a "speed alteration" by the box).  ``decide`` may replace it before the
        fitness is built."""
        s, v0 = self.settings, self.v0
        return np.array([[min(s.min_speed_mps - v0, 0.0), max(s.max_speed_mps - v0, 0.0)],
                         [-s.max_course_change_rad, s.max_course_change_rad]])

    @property
    def geom(self) -> tuple:
        """The per-target arrays the solver inputs are built from: ``(Lx, Ly, wx, wy, course, a, b,
        inside, vx, vy)``."""
        return self._geom()

    @functools.cached_property
    def arrays(self) -> TargetArrays:
        """Per-target solver inputs (also fills the matrix's side row, before the fitness takes it)."""
        s, n, M, r = self.settings, self.n, self.matrix, ROWS
        Lx, Ly, wx, wy, tc, a, b, inside, vtx, vty = self.geom
        # paper-model angles (Eqs 2, 10, 13-17) at the current velocities (linearised model only)
        if s.constraint_model == "linearised" and n:
            alpha_t = compass_to_paper(tc)
            ux, uy = velocity_xy(self.c0, self.v0)
            _, mu1, mu2, _ = cone_angles_ellipse(Lx, Ly, alpha_t, a, b)
            gamma = gamma_angle(Lx, Ly, wx, wy)
            phi = phi_angle(ux, uy, wx, wy)
            lin_cone = in_cone(gamma, mu1, mu2) | inside
        else:
            mu1 = mu2 = gamma = phi = np.zeros(n)
            lin_cone = np.zeros(n, dtype=bool)
        rule15 = bool(n) and s.profile == "colregs" and self.crossing_ahead_rule
        if _sk.solver_inputs is not None and n:      # compiled: the same masks, and Fitness's order, one call
            side_used, clear = np.empty(n, dtype=np.int8), np.empty(n, dtype=bool)
            order = np.empty(n, dtype=np.intp)
            k, self.n_crossing_ahead, turn_min, turn_max = _sk.solver_inputs(
                M, self._A, self.actor, self.side, self.risk, self.turn, self.enc,
                np.array([float(rule15), s.abaft_beam_rad, self.c0, *_col.CROSSING_TO_PORT_RAD,
                          _col.NOT_UNDER_WAY_SPEED_MPS, float(s.profile == "colregs"), float(_col.E_STAND)]),
                side_used, clear, order)
            self._tc_order = order[:k]
            self.turn_min, self.turn_max = turn_min, turn_max      # (the properties' values, the same call)
        else:
            # targets that cannot reach the safety ellipse within the horizon at any speed are pruned
            clear = M[r["clear"]] > 0.0
            side_used = np.where(self.actor, self.side, 0).astype(np.int8)
            # Rule 15 for the vessels that are not a risk now: no manoeuvre makes one crossing from starboard a
            # risk passing ahead of her (``colregs.crossing_ahead_forbidden``)
            self.n_crossing_ahead = 0
            if rule15:
                cq = _col.crossing_ahead_forbidden(s, self.c0, tc, self.rel_bearing, M[r["aspect"]],
                                                   np.hypot(vtx, vty), self.risk)
                side_used[cq] = -1
                self.n_crossing_ahead = int(np.count_nonzero(cq))
            M[r["side"]] = side_used
        return TargetArrays(Lx=Lx, Ly=Ly, vx=vtx, vy=vty, m00=M[r["m00"]], m01=M[r["m01"]], m10=M[r["m10"]],
                            m11=M[r["m11"]], q0x=M[r["q0x"]], q0y=M[r["q0y"]], inside=inside, side=side_used,
                            clear=clear,
                            lin=self.actor & lin_cone, gamma=gamma, mu1=mu1, mu2=mu2, phi=phi,
                            rel_speed=np.hypot(wx, wy))

    @functools.cached_property
    def velocity(self) -> tuple:
        """The own velocity ``(vx, vy)`` at ``(c0, v0)`` (``frames.velocity_xy``): the reference velocity
        ``resolve.time_to_clear`` propagates against, one to four times a decision."""
        return velocity_xy(self.c0, self.v0)

    @functools.cached_property
    def turn_min(self) -> bool:
        """Rule 17(c) (extended): while a vessel crossing from the port side is a risk, no manoeuvre
        (for it or for any other vessel) alters course to port towards it."""
        return bool(np.count_nonzero(self.actor & (self.turn > 0))) or (
            self.settings.profile == "colregs" and bool(np.count_nonzero(self.risk & (self.enc == _col.E_STAND))))

    @functools.cached_property
    def turn_max(self) -> bool:
        return bool(np.count_nonzero(self.actor & (self.turn < 0)))

    @functools.cached_property
    def fitness(self) -> Fitness:
        """The Eq 23 objective under the constraints; built on first use (a KEEP / STAND_ON decision,
        most cycles, needs none)."""
        t = self.arrays      # first: with the compiled set-up it also sets _tc_order, turn_min and turn_max
        return Fitness(self.settings, self.c0, self.v0, t, self.bounds, self.turn_min, self.turn_max,
                       matrix=self.matrix, tc_index=self._tc_order)

    @property
    def needs_action(self) -> bool:
        return self.n_actor > 0

    def zero_violation(self) -> float:
        """The constraint violation of the zero manoeuvre - the velocity of the assessment kept (0: it
        violates none; ``Fitness.violation``)."""
        return float(self.fitness.violation(_ZERO_X)[0])


def clear_at_rest(own: OwnShip, targets: Sequence[Target], settings: DecisionSettings) -> bool:
    """Would the own ship, lying stopped where she is, keep every vessel out of her safety region
    within the horizon, passing on the sides the rules ask?  The zero manoeuvre of the problem at
    speed 0 violates no constraint (the exact cone of every vessel that can reach her, Rules 14-15's
    sides for those she must keep clear of).  ``settings`` as ``decide`` takes them (validated there);
    for the service's stop at the mission's last waypoint (``service.app_arrival``)."""
    if not targets:
        return True
    stopped = OwnShip(own.north_m, own.east_m, own.course_rad, 0.0, own.length_m, own.beam_m, own.heading_rad)
    return Problem(stopped, targets, settings, None, 0.0).zero_violation() <= 0.0
