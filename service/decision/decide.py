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
      best points; with ``adaptive_budget`` (default) 4 nests x 1 iteration, the paper's
      ``population`` x ``iterations`` otherwise (the sweep and the scan carry the accuracy, the
      optimizer adds exploration; its per-iteration overhead is what the latency budget allows);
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
import functools
import math
import operator
import time
from typing import Sequence

import numpy as np

from . import _kernels
from . import colregs as _col
from . import memory as _mem
from .fitness import Fitness, TargetArrays
from .frames import compass_of_xy, compass_to_paper, velocity_xy, wrap_2pi, wrap_pi
from .geometry import (cone_angles_ellipse, ellipse_scale_matrix, ellipse_semi_axes,
                       exact_min_clearance, gamma_angle, in_cone, phi_angle, relative_cpa)
from .optimize import METHODS, minimize
from .memory import EncounterMemory, Manoeuvre
from .types import (Action, Decision, DecisionSettings, OptimizerReport, OwnShip, Target,
                    TargetAssessment)

__all__ = ["decide", "build_problem", "Problem", "validate_settings", "coarse_grid", "fine_grid", "warmup"]

COLOCATED_M = 1e-3
_DEG = math.pi / 180.0
# nested refinement stages: (half-width course, half-width speed, step course, step speed)
_LATTICE = (0.5 * _DEG, 0.05)   # the cost-ordered scan's lattice (course step, speed step)
_LATTICE_COARSE = (1.0 * _DEG, 0.1)   # ... first pass when nothing feasible was found yet
_REFINE = ((0.5 * _DEG, 0.05, 0.1 * _DEG, 0.01),
           (0.1 * _DEG, 0.01, 0.02 * _DEG, 0.002),
           (0.02 * _DEG, 0.002, 0.004 * _DEG, 0.0004))
_REFINE_ARR = np.array(_REFINE)
_REFINE_ARR.flags.writeable = False


# --------------------------------------------------------------------------- validation


def _finite(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return v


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
    nonneg = ("dcpa_threshold_m", "in_extremis_dcpa_m", "in_extremis_tcpa_s", "k1", "k2", "min_speed_mps",
              "rule8_min_course_change_rad", "rule8_min_speed_change_frac", "head_on_bearing_tol_rad",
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
    if not isinstance(s.adaptive_budget, bool):
        raise ValueError(f"settings.adaptive_budget must be a bool, got {s.adaptive_budget!r}")


def _validate_own(o: OwnShip) -> None:
    if not isinstance(o, OwnShip):
        raise ValueError(f"own_ship must be an OwnShip, got {type(o).__name__}")
    for f in ("north_m", "east_m", "course_rad", "speed_mps", "length_m", "beam_m"):
        v = _finite(f"own_ship.{f}", getattr(o, f))
        if f in ("speed_mps", "length_m", "beam_m") and v < 0.0:
            raise ValueError(f"own_ship.{f} must be >= 0, got {v!r}")
    if o.heading_rad is not None:
        _finite("own_ship.heading_rad", o.heading_rad)


_TFIELDS = ("north_m", "east_m", "course_rad", "speed_mps", "length_m", "beam_m")
_TGET = operator.attrgetter(*_TFIELDS)


def _target_matrix(targets: Sequence[Target]) -> np.ndarray:
    for i, t in enumerate(targets):
        if type(t) is not Target and not isinstance(t, Target):
            raise ValueError(f"targets[{i}] must be a Target, got {type(t).__name__}")
    rows = list(map(_TGET, targets))
    if not rows:
        return np.zeros((0, len(_TFIELDS)))
    try:
        A = np.array(rows, dtype=float)
    except (TypeError, ValueError):
        for i, r in enumerate(rows):
            for f, v in zip(_TFIELDS, r):
                _finite(f"targets[{i}].{f}", v)
        raise
    bad = ~np.isfinite(A)
    bad[:, 3:] |= A[:, 3:] < 0.0
    if bad.any():
        i, j = map(int, np.argwhere(bad)[0])
        v = A[i, j]
        what = "finite" if not math.isfinite(v) else ">= 0"
        raise ValueError(f"targets[{i}].{_TFIELDS[j]} must be {what}, got {v!r}")
    return A


# --------------------------------------------------------------------------- grids


@functools.lru_cache(maxsize=256)
def _axis(lo: float, hi: float, step: float) -> np.ndarray:
    """Points ``0 + k step`` inside ``[lo, hi]`` plus both ends (0 included when inside), sorted and
    unique (cached, read-only)."""
    k0, k1 = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    pts = np.arange(k0, k1 + 1, dtype=float) * step
    # == np.unique(np.concatenate([[lo, hi], np.clip(pts, lo, hi)])): pts is increasing, so after
    # clipping only the values equal to an end can repeat
    inner = pts[(pts > lo) & (pts < hi)]
    out = np.concatenate(([lo], inner, [hi])) if hi > lo else np.array([lo])
    out.flags.writeable = False
    return out


def _mesh(dv: np.ndarray, dc: np.ndarray) -> np.ndarray:
    V, C = np.meshgrid(dv, dc, indexing="ij")
    return np.column_stack([V.ravel(), C.ravel()])


def coarse_grid(bounds: np.ndarray, course_step_rad: float, speed_step_mps: float) -> np.ndarray:
    """The coarse sweep over the box ``bounds`` ((2, 2): speed row, course row) as (N, 2)."""
    return _mesh(_axis(bounds[0, 0], bounds[0, 1], speed_step_mps),
                 _axis(bounds[1, 0], bounds[1, 1], course_step_rad))


def fine_grid(bounds: np.ndarray, course_step_rad: float = 0.5 * _DEG, speed_step_mps: float = 0.05) -> np.ndarray:
    """Brute-force grid (default 0.5 deg x 0.05 m/s) over the same box (bench reference)."""
    return coarse_grid(bounds, course_step_rad, speed_step_mps)


@functools.lru_cache(maxsize=16)
def _offsets(hc: float, hv: float, sc: float, sv: float) -> np.ndarray:
    kv, kc = round(hv / sv), round(hc / sc)
    off = _mesh(np.arange(-kv, kv + 1) * sv, np.arange(-kc, kc + 1) * sc)
    off.flags.writeable = False
    return off


def _local(center: np.ndarray, bounds: np.ndarray, hc: float, hv: float, sc: float, sv: float) -> np.ndarray:
    """Local grid around ``center`` (clipped to the box; clipped duplicates are harmless)."""
    Z = center + _offsets(hc, hv, sc, sv)
    return np.clip(Z, bounds[:, 0], bounds[:, 1], out=Z)


# --------------------------------------------------------------------------- problem

_HINT_CODES = {e: i for i, e in enumerate(_col.ENCOUNTERS)}
_NO_HINT = np.zeros(0, dtype=np.int8)   # (writeable: a read-only array is another numba type)


#: rows of the per-target matrix (rows 0-12 are the fitness kernel's layout, see ``_kernels``)
ROWS = {k: i for i, k in enumerate(
    ("Lx", "Ly", "vx", "vy", "m00", "m01", "m10", "m11", "q0x", "q0y", "q0n2", "inside", "side", "range",
     "bearing", "rel_bearing", "aspect", "dcpa", "tcpa", "in_cone", "risk", "clear", "wx", "wy", "a", "b"))}


def _assess_numpy(A: np.ndarray, own: OwnShip, s: DecisionSettings) -> np.ndarray:
    """Per-target geometry at the current velocities (numpy reference of ``_kernels.assess``):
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

    def __init__(self, own: OwnShip, targets: Sequence[Target], settings: DecisionSettings,
                 memory: EncounterMemory | None = None, now_s: float = 0.0):
        s = settings
        self.settings = s
        self.own = own
        self.targets = tuple(targets)
        A = _target_matrix(self.targets)
        n = A.shape[0]
        self.n = n
        tn, te, tc, ts, tl, tb = (A[:, j] for j in range(6))
        c0, v0 = float(own.course_rad), float(own.speed_mps)
        self.c0, self.v0 = c0, v0
        if _kernels.HAVE_NUMBA and n:
            M = np.empty((len(ROWS), n))
            _kernels.assess(A, np.array([own.north_m, own.east_m, c0, v0], dtype=float),
                            np.array([s.safety_radius_m, s.dcpa_threshold_m, s.tcpa_threshold_s, s.horizon_s,
                                      s.max_speed_mps, COLOCATED_M]), M)
        else:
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
        hint = None
        if any(t.encounter_hint is not None for t in self.targets):
            hint = np.array([_HINT_CODES.get(t.encounter_hint, -1) if t.encounter_hint is not None else -1
                             for t in self.targets], dtype=np.int8)
        if _kernels.HAVE_NUMBA and n:
            C = np.empty((4, n), dtype=np.int8)
            _kernels.classify(M, A, _NO_HINT if hint is None else hint,
                              np.array([float(s.profile == "paper"), s.abaft_beam_rad, s.head_on_bearing_tol_rad,
                                        s.head_on_course_tol_rad, s.in_extremis_dcpa_m, s.in_extremis_tcpa_s,
                                        c0, v0]), C)
            self.enc, self.role, self.side, self.turn = C
        else:
            self.enc, self.role, self.side, self.turn = _col.classify(
                s, c0, v0, tc, ts, self.rel_bearing, aspect, self.risk, self.dcpa, self.tcpa, hint)
        # encounter memory (service.decision.memory): latched classes, in-extremis latch, past and clear
        self.now_s = float(now_s)
        self.memory_in = memory
        extremis = (self.dcpa < s.in_extremis_dcpa_m) & (self.tcpa >= 0.0) & (self.tcpa <= s.in_extremis_tcpa_s)
        self.risk = self.risk.copy()
        # the target's offset to starboard of the own course at the CPA (for "passing on the agreed side")
        tc_pos = np.maximum(self.tcpa, 0.0)
        px, py = Lx - wx * tc_pos, Ly - wy * tc_pos
        cpa_stbd = px * math.cos(c0) - py * math.sin(c0)
        rel_speed = np.hypot(wx, wy)

        def clear_of(side):
            return _mem.past_and_clear(self.in_cone, self.dcpa, self.tcpa, self.range, rel_speed, cpa_stbd, side, s)

        self.active, self.memory_targets = _mem.recall(
            memory, [t.target_id for t in self.targets], self.now_s, self.enc, self.role, self.side, self.turn, self.risk,
            clear_of, extremis, s.profile == "colregs")
        self.actor = self.risk & ((self.role == _col.R_GIVE) | (self.role == _col.R_EXT))
        self.standon = self.risk & (self.role == _col.R_STAND)
        # paper-model angles (Eqs 2, 10, 13-17) at the current velocities (linearised model only)
        if s.constraint_model == "linearised" and n:
            alpha_t = compass_to_paper(tc)
            ux, uy = velocity_xy(c0, v0)
            _, mu1, mu2, _ = cone_angles_ellipse(Lx, Ly, alpha_t, a, b)
            gamma = gamma_angle(Lx, Ly, wx, wy)
            phi = phi_angle(ux, uy, wx, wy)
            lin_cone = in_cone(gamma, mu1, mu2) | inside
        else:
            mu1 = mu2 = gamma = phi = np.zeros(n)
            lin_cone = np.zeros(n, dtype=bool)
        # bounds of the decision space: speed row, course row
        # (the present speed is always admissible: an own ship a little above max_speed_mps - e.g. Rover
        # overshooting WP_SPEED after a turn - must not be forced into a "speed alteration" by the box)
        self.bounds = np.array([[min(s.min_speed_mps - v0, 0.0), max(s.max_speed_mps - v0, 0.0)],
                                [-s.max_course_change_rad, s.max_course_change_rad]])
        # targets that cannot reach the safety ellipse within the horizon at any speed are pruned
        clear = M[r["clear"]] > 0.0
        side_used = np.where(self.actor, self.side, 0).astype(np.int8)
        M[r["side"]] = side_used
        self.arrays = TargetArrays(Lx=Lx, Ly=Ly, vx=vtx, vy=vty, m00=M[r["m00"]], m01=M[r["m01"]], m10=M[r["m10"]],
                                   m11=M[r["m11"]], q0x=M[r["q0x"]], q0y=M[r["q0y"]], inside=inside, side=side_used,
                                   clear=clear,
                                   lin=self.actor & lin_cone, gamma=gamma, mu1=mu1, mu2=mu2, phi=phi,
                                   rel_speed=np.hypot(wx, wy))
        # Rule 17(c) (extended): while a vessel crossing from the port side is a risk, no manoeuvre
        # (for it or for any other vessel) alters course to port towards it
        self.turn_min = bool(np.any(self.actor & (self.turn > 0))) or (
            s.profile == "colregs" and bool(np.any(self.risk & (self.enc == _col.E_STAND))))
        self.turn_max = bool(np.any(self.actor & (self.turn < 0)))

    @functools.cached_property
    def fitness(self) -> Fitness:
        """The Eq 23 objective under the constraints; built on first use (a KEEP / STAND_ON decision,
        most cycles, needs none)."""
        return Fitness(self.settings, self.c0, self.v0, self.arrays, self.bounds, self.turn_min, self.turn_max,
                       matrix=self.matrix)

    @property
    def needs_action(self) -> bool:
        return bool(np.any(self.actor))


def build_problem(own_ship: OwnShip, targets: Sequence[Target], settings: DecisionSettings,
                  memory: EncounterMemory | None = None, now_s: float = 0.0) -> Problem:
    """Validate and prepare (assessment + fitness) without solving."""
    validate_settings(settings)
    _validate_own(own_ship)
    if memory is not None and not isinstance(memory, EncounterMemory):
        raise ValueError(f"memory must be an EncounterMemory or None, got {type(memory).__name__}")
    return Problem(own_ship, targets, settings, memory, _finite("now_s", now_s))


@functools.lru_cache(maxsize=8)
def _lattice(course_step_rad: float, speed_step_mps: float, max_course_rad: float, max_dv_mps: float):
    """Points ``(k1 * speed_step, k2 * course_step)`` covering ``|dv| <= max_dv``, ``|dc| <= max_course``
    sorted by the L1 cost (cached; the cost order depends on k1, k2 so they are applied later)."""
    kv = int(math.floor(max_dv_mps / speed_step_mps + 1e-9))
    kc = int(math.floor(max_course_rad / course_step_rad + 1e-9))
    return (np.arange(-kv, kv + 1) * speed_step_mps, np.arange(-kc, kc + 1) * course_step_rad)


@functools.lru_cache(maxsize=8)
def _sorted_lattice(course_step_rad: float, speed_step_mps: float, max_course_rad: float, max_dv_mps: float,
                    k1: float, k2: float):
    dv, dc = _lattice(course_step_rad, speed_step_mps, max_course_rad, max_dv_mps)
    P = _mesh(dv, dc)
    K = np.tile(np.arange(dc.size), dv.size)          # course column of every point
    c = k1 * np.abs(P[:, 0]) + k2 * np.abs(P[:, 1])
    o = np.argsort(c, kind="stable")
    P, c, K = np.ascontiguousarray(P[o]), np.ascontiguousarray(c[o]), np.ascontiguousarray(K[o])
    for a in (P, c, K, dc):
        a.flags.writeable = False
    return P, c, K, dc


def _budget(s: DecisionSettings) -> tuple[int, int]:
    """Optimizer population/iterations; with ``adaptive_budget`` ICS runs with its smallest
    population (4 nests, seeded with the sweep's best points) for one iteration: the sweep, the
    exact cost-ordered scan and the refinement carry the accuracy, ICS adds exploration.  Larger
    budgets are cheap since the iterations run compiled (8 x 10: ~+0.1 ms at 10 targets), but
    they do not lower the cost: measured on 300 encounters with 10 and 100 targets, 8 x 10 to
    16 x 20 moved the final cost by -3e-4 to +1e-4 on average, better and worse in similar shares
    (the incumbent changes where the lattice scan and the refinement look).  The paper's 30 x 100
    (``adaptive_budget=False``) costs ~5-6 ms per decision at 10 targets."""
    if not s.adaptive_budget:
        return s.population, s.iterations
    pop, it = 4, 1
    return min(s.population, pop), min(s.iterations, it)


@functools.lru_cache(maxsize=64)
def _local_offsets(hc: float, hv: float, sc: float, sv: float) -> tuple[np.ndarray, np.ndarray]:
    kv, kc = round(hv / sv), round(hc / sc)
    ov, oc = np.arange(-kv, kv + 1) * sv, np.arange(-kc, kc + 1) * sc
    ov.flags.writeable = False
    oc.flags.writeable = False
    return ov, oc


def _local_axes(center: np.ndarray, bounds: np.ndarray, hc: float, hv: float, sc: float, sv: float):
    """The axes of ``_local``'s grid (``_local`` is their ``_mesh``: clipping acts per coordinate)."""
    ov, oc = _local_offsets(hc, hv, sc, sv)
    dv = np.clip(center[0] + ov, bounds[0, 0], bounds[0, 1])
    dc = np.clip(center[1] + oc, bounds[1, 0], bounds[1, 1])
    return dv, dc


def _mesh_screen(fit: Fitness, dv: np.ndarray, dc: np.ndarray):
    """``fit.screen(_mesh(dv, dc))`` and the sweep seeds (first minimum; first feasible minimum with
    a port turn / no turn / a starboard turn, -1 if none) -- compiled without building the mesh when
    the kernel is available, else the numpy reference (same values, same indices)."""
    if fit.use_kernel:
        f = np.empty(dv.size * dc.size)
        seeds = np.empty(4, dtype=np.int64)
        # writable arrays, as _refine passes them: one compiled signature instead of two (~10 s cold)
        dv, dc = np.require(dv, requirements="W"), np.require(dc, requirements="W")
        _kernels.mesh_screen(dv, dc, fit._prm, fit._tm, f, seeds)
        return f, seeds.tolist()
    G = _mesh(dv, dc)
    f = fit.screen(G)
    seeds = [int(np.argmin(f))]
    feas = f < fit.P0
    for m in (G[:, 1] < -1e-12, np.abs(G[:, 1]) <= 1e-12, G[:, 1] > 1e-12):
        mm = m & feas
        seeds.append(int(np.flatnonzero(mm)[np.argmin(f[mm])]) if mm.any() else -1)
    return f, seeds


def _mesh_point(dv: np.ndarray, dc: np.ndarray, i: int) -> np.ndarray:
    """Row ``i`` of ``_mesh(dv, dc)``."""
    return np.array([dv[i // dc.size], dc[i % dc.size]])


def _solve(p: Problem):
    s, fit, B = p.settings, p.fitness, p.bounds
    gv = _axis(float(B[0, 0]), float(B[0, 1]), float(s.sweep_speed_step_mps))
    gc = _axis(float(B[1, 0]), float(B[1, 1]), float(s.sweep_course_step_rad))
    fG, sd = _mesh_screen(fit, gv, gc)
    i_best = sd[0]
    sweep_x, sweep_f = _mesh_point(gv, gc, i_best), float(fG[i_best])
    # seeds: the overall best and the best on each side (port turn, no turn, starboard turn)
    seeds = [i_best] + [j for j in sd[1:] if j >= 0 and j != i_best]
    n_con = int(fit.tc_index.size) if fit.exact else int(fit.tl.Lx.size)
    pop, iters = _budget(s)
    X0 = np.array([_mesh_point(gv, gc, j) for j in seeds])
    res = minimize(fit, B, method=s.method, population=pop, iterations=iters, rng=s.seed, x0=X0[:pop])
    cands = [(float(fG[j]), X0[k].copy()) for k, j in enumerate(seeds)]
    cands.append((float(res.fun), np.asarray(res.x, dtype=float)))
    best_f, best_x = min(cands, key=lambda c: c[0])
    # global refinement: the first feasible point, in cost order, of the 0.5 deg x 0.05 m/s lattice
    # among the points cheaper than the incumbent (exact: nothing cheaper on that lattice is feasible)
    # the lattice covers |dv| <= max_speed - min_speed (any own speed inside the speed range; else
    # rounded up to whole m/s) so it is built once per settings, not per call
    span = max(float(s.max_speed_mps - s.min_speed_mps), float(math.ceil(max(abs(B[0, 0]), abs(B[0, 1])))))
    cmax = best_f if best_f < fit.P0 else math.inf
    lat = float(s.max_course_change_rad), span, float(s.k1), float(s.k2)

    bands = fit.use_kernel and s.k1 > 0.0 and s.k2 > 0.0

    def scan(lattice, c_hi):
        """First feasible lattice point with cost < c_hi; updates the incumbent."""
        nonlocal best_f, best_x
        if bands:
            # compiled cost-band scan: the same point as the sorted-table scan below, no table
            sc, sv = lattice
            dv_axis, dc_axis = _lattice(sc, sv, lat[0], lat[1])
            c = fit.c0 + dc_axis
            out = np.empty(3)
            found, n = _kernels.scan_bands(float(sv), float(sc), (dv_axis.size - 1) // 2, (dc_axis.size - 1) // 2,
                                           np.sin(c), np.cos(c), float(c_hi), fit._box, fit._prm, fit._tm, out)
            # a found point is feasible, so its penalised value is its cost, out[2] (Eq 23)
            if found and out[2] < best_f:
                best_f, best_x = float(out[2]), out[:2].copy()
            return bool(found), int(n)
        P, pc, K, dc_axis = _sorted_lattice(*lattice, *lat)
        i, n = fit.scan(P, pc, c_hi, K, dc_axis)
        if i >= 0:
            f = float(fit(P[i:i + 1])[0])
            if f < best_f:
                best_f, best_x = f, P[i].copy()
        return i >= 0, n

    if cmax < math.inf:
        # exact on the 0.5 deg x 0.05 m/s lattice: nothing cheaper than the result is feasible on it
        _, n_scan = scan(_LATTICE, cmax)
    else:
        # nothing feasible yet: the scan must visit the whole lattice to prove infeasibility; use the
        # 1 deg x 0.1 m/s lattice (4x fewer points; a feasible region thinner than that is no manoeuvre
        # to rely on), and if it finds a feasible point, the fine lattice below its cost (exact again)
        found, n_scan = scan(_LATTICE_COARSE, cmax)
        if found:
            _, n2 = scan(_LATTICE, best_f)
            n_scan += n2
    # the box edges (e.g. stop: dv = -v) are generally off the lattice: try them on the lattice's
    # courses (as a 2-row mesh: first minimum, the same point as argmin over the stacked rows)
    dcl = _lattice(*_LATTICE, lat[0], lat[1])[1]
    dcl = dcl[s.k2 * np.abs(dcl) < best_f - s.k1 * min(abs(B[0, 0]), abs(B[0, 1]))]
    n_edges = 0
    if dcl.size:
        ev = np.array([B[0, 0], B[0, 1]])
        ev = ev[s.k1 * np.abs(ev) + s.k2 * np.abs(dcl).min() < best_f]
        if ev.size:
            fE, sdE = _mesh_screen(fit, ev, dcl)
            n_edges = int(fE.size)
            k = sdE[0]
            if fE[k] < best_f:
                best_f, best_x = float(fE[k]), _mesh_point(ev, dcl, k)
    nref = n_scan + n_edges
    # local refinement around the best (nested grids); none if infeasible (see _emergency)
    if fit.use_kernel and best_f < fit.P0:
        out = np.empty(3)
        nref += int(_kernels.refine(np.asarray(best_x, dtype=float), float(best_f), fit._box, _REFINE_ARR,
                                    fit._prm, fit._tm, out))
        best_x, best_f = out[:2].copy(), float(out[2])
    for hc, hv, sc, sv in (_REFINE if best_f < fit.P0 and not fit.use_kernel else ()):
        zv, zc = _local_axes(best_x, B, hc, hv, sc, sv)
        fz, sz = _mesh_screen(fit, zv, zc)
        nref += int(fz.size)
        k = sz[0]
        if fz[k] < best_f:
            best_f, best_x = float(fz[k]), _mesh_point(zv, zc, k)
    info = dict(sweep_x=sweep_x, sweep_cost=sweep_f, sweep_feasible=bool(sweep_f < fit.P0),
                sweep_points=int(fG.size), refine_points=nref, population=pop, iterations=iters,
                n_constrained=n_con)
    return best_x, best_f, res, (gv, gc), info


_EMERGENCY_STAGES = ((5.0 * _DEG, 0.25, 0.5 * _DEG, 0.05),) + _REFINE


@functools.lru_cache(maxsize=4)
def _emergency_offsets() -> tuple[np.ndarray, np.ndarray]:
    """The refinement stages' offsets stacked (rows as ``_offsets``) and the rows per stage."""
    offs = [_offsets(*st) for st in _EMERGENCY_STAGES]
    O = np.ascontiguousarray(np.concatenate(offs))
    sizes = np.array([o.shape[0] for o in offs], dtype=np.int64)
    O.flags.writeable = True   # numba: keep one array type (shared: never modify it in place)
    return O, sizes


def _emergency(p: Problem, G, extra_pts: list[np.ndarray]) -> np.ndarray:
    """The least-bad manoeuvre (see the module docstring, step 5): the safest point of the sweep
    mesh and ``extra_pts``, refined on local grids.  Compiled when the kernel is available (same
    points and ties as the numpy ``pick`` below; tested), else numpy."""
    fit = p.fitness
    X = np.concatenate([_mesh(*G)] + [np.atleast_2d(x) for x in extra_pts])
    if fit.use_kernel and fit.tc_index.size:
        offs, sizes = _emergency_offsets()
        out = np.empty(2)
        if _kernels.emergency(np.ascontiguousarray(X, dtype=float), offs, sizes, fit._box, fit._prm, fit._tm,
                              int(fit.all.Lx.size), out):
            return out
    return _emergency_numpy(p, X)


def _emergency_numpy(p: Problem, X: np.ndarray) -> np.ndarray:
    fit, B = p.fitness, p.bounds

    def pick(X):
        """The first row of ``np.lexsort((cost, -round(score, 9)))``: the safest (to 1e-9), then the
        cheapest, then the first (without sorting)."""
        sc = np.round(fit.safety_score(X), 9)
        idx = np.flatnonzero(sc == sc.max())
        if idx.size == 0:   # NaN scores (not expected): the sort's answer
            k = int(np.lexsort((fit.cost(X), -sc))[0])
        else:
            k = int(idx[np.argmin(fit.cost(X[idx]))]) if idx.size > 1 else int(idx[0])
        return X[k], sc[k]

    x, _ = pick(X)
    for hc, hv, sc, sv in _EMERGENCY_STAGES:
        x, _ = pick(np.vstack([_local(x, B, hc, hv, sc, sv), x[None, :]]))
    return x


def _assessments(p: Problem, x: np.ndarray | None, binding: np.ndarray) -> tuple[TargetAssessment, ...]:
    if p.n == 0:
        return ()
    t = p.arrays
    if x is None:
        da, ta = p.dcpa, p.tcpa
    else:
        ux, uy = p.fitness.own_velocity(np.atleast_2d(x))
        da, ta = relative_cpa(t.Lx, t.Ly, ux[0] - t.vx, uy[0] - t.vy)
    E, R, S = _col.ENCOUNTERS, _col.ROLES, _col.SIDES
    cols = zip(p.targets, p.enc.tolist(), p.role.tolist(), p.side.tolist(), p.range.tolist(), p.bearing.tolist(),
               p.rel_bearing.tolist(), p.dcpa.tolist(), p.tcpa.tolist(), p.risk.tolist(), p.in_cone.tolist(),
               binding.tolist(), np.asarray(da).tolist(), np.asarray(ta).tolist())
    return tuple(TargetAssessment(tg.target_id, E[e], R[r], S[sd], rg, br, rb, dc, tc, rk, ic, bd, dca, tca)
                 for tg, e, r, sd, rg, br, rb, dc, tc, rk, ic, bd, dca, tca in cols)


def _binding(p: Problem, x: np.ndarray, feasible: bool) -> np.ndarray:
    """Targets whose constraint stops a 5 % smaller manoeuvre (feasible) / still violated (emergency)."""
    fit = p.fitness
    b = np.zeros(p.n, dtype=bool)
    if p.n == 0:
        return b
    probe = np.atleast_2d(x * (0.95 if feasible else 1.0))
    if feasible and not np.any(x):
        return b
    if fit.exact:
        idx = fit.tc_index
        if idx.size:
            b[idx] = fit.per_target(probe[0]) > 0.0
    else:
        idx = np.flatnonzero(p.arrays.lin)
        if idx.size:
            b[idx] = fit.linear_violations(probe, fit.tl)[0] > 0.0
    return b


def _describe(action: Action, dc: float, dv: float, p: Problem) -> str:
    n_act = int(np.sum(p.actor))
    if action is Action.KEEP:
        return "keep: no risk of collision"
    if action is Action.STAND_ON:
        return f"stand on (Rule 17(a)(i)): {int(np.sum(p.standon))} give-way target(s)"
    side = "starboard" if dc > 0 else "port"
    turn = f"alter {abs(math.degrees(dc)):.1f} deg to {side}" if abs(dc) > 1e-4 else "hold course"
    spd = f"speed {dv:+.2f} m/s" if abs(dv) > 1e-4 else "hold speed"
    head = "avoid" if action is Action.AVOID else "EMERGENCY (no feasible manoeuvre, least-bad)"
    return f"{head}: {turn}, {spd} for {n_act} threat(s)"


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


def _result(p: Problem, action: Action, x: np.ndarray, feasible: bool, res, info: dict, t_start: float,
            commitment: str) -> Decision:
    fit = p.fitness
    dv, dc = float(x[0]), float(x[1])
    v0, c0 = p.v0, p.c0
    binding = _binding(p, x, feasible)
    info["violation"] = float(fit.violation(x[None, :])[0])
    if not feasible:
        info["safety_score"] = float(fit.safety_score(x[None, :])[0])
        info["rules_broken"] = _rules_broken(p, dc)
    info["n_threats"] = int(np.sum(p.actor))
    info["n_stand_on"] = int(np.sum(p.standon))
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
    if not feasible and info["rules_broken"]:
        reason += " breaking " + ", ".join(info["rules_broken"])
    opt = None if res is None else OptimizerReport(method=res.method, nit=int(res.nit), nfev=int(res.nfev),
                                                   fun=float(res.fun), seeded=True)
    return Decision(
        action=action, course_rad=course, speed_mps=speed, delta_course_rad=dc, delta_speed_mps=dv,
        cost=float(fit.cost(x[None, :])[0]), feasible=feasible, assessments=_assessments(p, x, binding),
        optimizer=opt, compute_time_s=time.perf_counter() - t_start, reason=reason, extra=info,
        memory=EncounterMemory(p.now_s, p.memory_targets, man))


def _rules_broken(p: Problem, dc: float) -> list[str]:
    """The rules an EMERGENCY manoeuvre breaks (its side/turn restrictions are dropped)."""
    out = []
    if dc < -_EPS_DC_RAD:
        if np.any(p.actor & (p.enc == _col.E_HEAD)):
            out.append("Rule 14 (port turn head-on)")
        if np.any(p.actor & (p.enc == _col.E_GIVE)):
            out.append("Rule 15 (port turn, crossing)")
        if np.any(p.risk & (p.enc == _col.E_STAND)):
            out.append("Rule 17(c) (port turn, vessel on the port side)")
    if dc > _EPS_DC_RAD and p.turn_max:
        out.append("turn restriction (starboard)")
    return out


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
      longer does, the smallest manoeuvre that enlarges it on the same side (``_committed_box``); only
      if none exists is the problem solved afresh (``extra["commitment"] = "changed"``).  This is a
      lexicographic change cost in front of Eq 23: first no change of side or kind, then Eq 23.
    * **course alone** (Rule 8(b)) -- a new manoeuvre is a course alteration alone when one of at most
      ``course_alone_max_rad`` clears (``_course_alone``), else the Eq 23 optimum.
    * **no empty takeover** -- when doing nothing already clears every constraint (a target inside the
      risk gate but outside the safety region), the action is ``KEEP`` (watching), not a zero "avoid".
    """
    t_start = time.perf_counter()
    settings = _DEFAULT_SETTINGS if settings is None else settings
    if now_s is None:
        now_s = memory.t_s if memory is not None else 0.0
    p = build_problem(own_ship, targets, settings, memory, now_s)
    v0, c0 = p.v0, p.c0
    if not p.needs_action:
        action = Action.STAND_ON if np.any(p.standon) else Action.KEEP
        return Decision(action=action, course_rad=wrap_2pi(c0), speed_mps=v0, delta_course_rad=0.0,
                        delta_speed_mps=0.0, cost=0.0, feasible=True,
                        assessments=_assessments(p, None, np.zeros(p.n, dtype=bool)), optimizer=None,
                        compute_time_s=time.perf_counter() - t_start, reason=_describe(action, 0.0, 0.0, p),
                        extra={"n_threats": 0, "n_stand_on": int(np.sum(p.standon))},
                        memory=EncounterMemory(p.now_s, p.memory_targets, None))
    committed = memory.manoeuvre if memory is not None else None
    if committed is not None:
        B = p.bounds
        xc = np.array([min(max(committed.speed_mps - v0, B[0, 0]), B[0, 1]),
                       min(max(wrap_pi(committed.course_rad - c0), B[1, 0]), B[1, 1])])
        p.bounds = _committed_box(B, xc)      # before the fitness is built: it takes the box
        if float(p.fitness.violation(xc[None, :])[0]) <= 0.0 and (abs(xc[0]) > _EPS_DV_MPS or abs(xc[1]) > _EPS_DC_RAD):
            return _result(p, Action.AVOID, xc, True, None, {}, t_start, "held")
        x, feasible, res, G, info = _solve_feasible(p)
        if feasible:
            return _result(p, Action.AVOID, x, True, res, info, t_start, "enlarged")
        p = build_problem(own_ship, targets, settings, memory, now_s)   # the full box, afresh
        commitment = "changed"
    else:
        commitment = "new"
    x, feasible, res, G, info = _solve_feasible(p)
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
        return _result(p, Action.AVOID, x, True, res, info, t_start, commitment)
    x = _emergency(p, G, [x, np.asarray(res.x, dtype=float), info["sweep_x"]])
    return _result(p, Action.EMERGENCY, x, False, res, info, t_start, commitment)


def warmup(settings: DecisionSettings | None = None) -> float:
    """Compile/load the numba kernels (~18 s cold, ~0.5 s from the on-disk cache) by running a
    normal and an emergency decision with ``settings`` (default: ``DecisionSettings()``) and, when
    those differ, with the defaults too; call once at service start-up with the settings the
    service will use (e.g. ``method="cs"`` compiles its own loop).  Returns the seconds taken."""
    t0 = time.perf_counter()
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    ring = [Target(f"w{k}", 120.0 * math.cos(k * math.pi / 6), 120.0 * math.sin(k * math.pi / 6),
                   k * math.pi / 6 + math.pi, 6.0) for k in range(12)]
    for s in {id(x): x for x in (settings, _DEFAULT_SETTINGS) if x is not None}.values():
        decide(own, [Target("warmup", 1000.0, 0.0, math.pi, 5.0)], s)
        decide(own, ring, s)
    return time.perf_counter() - t0
