"""Fitness of a manoeuvre ``x = (delta_speed_mps, delta_course_rad)`` (paper §4.3, Eqs 23-24).

Decision variables: ``x[:, 0] = delta_speed_mps`` (``+`` = faster), ``x[:, 1] = delta_course_rad``
(compass, ``+`` = to starboard).  The paper's ``d_alpha`` is ``-delta_course`` (``frames``).

Cost (Eq 23): ``f = k1 |delta_speed| + k2 |delta_course|``.

Constraints, for all constrained targets at once (one numpy expression over population x targets):

* ``exact`` model (default): the new relative velocity ``w`` must leave each target's exact
  collision cone within the horizon: ``min_{t in [0, H]} |M (-L + w t)| >= 1`` (see
  ``geometry.exact_min_clearance``; circle or ellipse), and, for targets with a required side,
  the pass must be on that side: with ``cross = w x L`` (``> 0``: target on the own ship's port
  side of the relative track) ``Side.PORT`` needs ``cross >= 0``, ``Side.STARBOARD`` ``cross <= 0``.
  The side is only enforced while the new motion still involves risk: closing (``TCPA > 0``), the
  CPA within the horizon and the centre DCPA below ``dcpa_threshold_m``; passing on the other side
  outside the risk gate is allowed.  If the own ship is already *inside* a target's ellipse the
  constraint becomes "opening range": ``q0 . qw > 0`` in the ellipse-scaled frame (the whole half
  plane toward the target is forbidden); no side is enforced then (safety first).
* ``linearised`` model (paper Eq 24): for each give-way/in-extremis target whose current relative
  velocity is in its cone, ``Delta gamma`` of Eq 11 must satisfy Eq 12/17 on the branch chosen by
  the required side (``Side.PORT``: clockwise branch ``<= -mu2 - gamma``; ``Side.STARBOARD``:
  ``>= mu1 - gamma``; ``Side.ANY``: the paper's branch by the sign of gamma).  Other targets are
  not constrained (the paper's model); the exact DCPA after the manoeuvre is still reported.
* Turn restrictions (Rules 14, 15, 17(c), paper Fig 5): ``turn = +1`` forbids ``delta_course < 0``,
  ``-1`` forbids ``delta_course > 0``.
* Rule 8 (``settings.rule8_*``): a non-zero course alteration (``|dc| > 1e-3 rad``) is at least
  ``rule8_min_course_change_rad``; a non-zero speed alteration (``|dv| > 1e-3 m/s``) is at least
  ``rule8_min_speed_change_frac * own speed``.

Penalty method: ``penalised = cost`` if feasible, else ``P0 + cost + sum(violations)`` with
``P0 = 1 + k1 * max|dv| + k2 * max|dc|`` over the bounds, so every feasible point costs less than
every infeasible one and the violation sum still points the optimizer toward feasibility.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from . import _kernels
from .geometry import exact_min_clearance, escape_margin_eq12, linearised_delta_gamma
from .types import DecisionSettings

__all__ = ["TargetArrays", "Fitness", "RULE8_EPS_COURSE_RAD", "RULE8_EPS_SPEED_MPS"]

RULE8_EPS_COURSE_RAD = 1e-3
RULE8_EPS_SPEED_MPS = 1e-3


@dataclass
class TargetArrays:
    """Per-target arrays, shape (T,), paper plane (x = east, y = north)."""

    Lx: np.ndarray      # target position - own position
    Ly: np.ndarray
    vx: np.ndarray      # target velocity
    vy: np.ndarray
    m00: np.ndarray     # ellipse scaling map M (geometry.ellipse_scale_matrix)
    m01: np.ndarray
    m10: np.ndarray
    m11: np.ndarray
    q0x: np.ndarray     # M (-L): own position relative to the target, scaled
    q0y: np.ndarray
    inside: np.ndarray  # own ship inside the safety ellipse now
    side: np.ndarray    # -1 port / +1 starboard / 0 any (required side for this target)
    clear: np.ndarray   # exact clearance constraint applies
    lin: np.ndarray     # linearised Eq 24 constraint applies
    gamma: np.ndarray   # current gamma, mu1, mu2, phi, |v_UO| (for Eq 24)
    mu1: np.ndarray
    mu2: np.ndarray
    phi: np.ndarray
    rel_speed: np.ndarray

    # derived, on first use (the compiled fitness, most decisions, reads none of them)
    @functools.cached_property
    def q0n2(self) -> np.ndarray:
        return self.q0x * self.q0x + self.q0y * self.q0y

    @functools.cached_property
    def any_inside(self) -> bool:
        return bool(np.count_nonzero(self.inside))

    @functools.cached_property
    def side_idx(self) -> np.ndarray:
        return (self.side != 0).nonzero()[0]

    def subset(self, idx) -> "TargetArrays":
        return TargetArrays(**{k: getattr(self, k)[idx] for k in self.__dataclass_fields__})


class Fitness:
    """Vectorised fitness ``(n, 2) -> (n,)`` (paper Eq 23 with the constraints above)."""

    @property
    def tc(self) -> TargetArrays | None:
        """The exact model's constrained targets (nearest/side-constrained first), or None."""
        if self._tc is None and self.exact:
            self._tc = self.all.subset(self.tc_index)
        return self._tc

    def __init__(self, settings: DecisionSettings, own_course_rad: float, own_speed_mps: float,
                 targets: TargetArrays, bounds: np.ndarray, turn_min: bool, turn_max: bool,
                 matrix: np.ndarray | None = None, tc_index: np.ndarray | None = None):
        self.c0 = float(own_course_rad)
        self.v0 = float(own_speed_mps)
        self.k1 = float(settings.k1)
        self.k2 = float(settings.k2)
        self.H = float(settings.horizon_s)
        self.dthr = float(settings.dcpa_threshold_m)
        self.exact = settings.constraint_model == "exact"
        self.turn_min = bool(turn_min)   # some target forbids port alterations
        self.turn_max = bool(turn_max)   # some target forbids starboard alterations
        self.bounds = np.asarray(bounds, dtype=float)
        b = self.bounds.tolist()
        self.P0 = 1.0 + self.k1 * max(abs(b[0][0]), abs(b[0][1])) + self.k2 * max(abs(b[1][0]), abs(b[1][1]))
        self.all = targets
        if self.exact and tc_index is not None:     # the caller's (Problem's compiled set-up: the same order)
            self.tc_index = tc_index
        elif self.exact:
            # constrained targets, side-constrained and nearest first (early exit in ``scan``)
            idx = targets.clear.nonzero()[0]
            q = np.hypot(targets.q0x[idx], targets.q0y[idx]) - 1e6 * (targets.side[idx] != 0)
            self.tc_index = idx[np.argsort(q, kind="stable")]   # tc row k is target tc_index[k]
        self._tc = None
        self.tl = targets.subset(np.flatnonzero(targets.lin)) if not self.exact else None
        self.r8c = float(settings.rule8_min_course_change_rad)
        self.r8v = float(settings.rule8_min_speed_change_frac) * self.v0
        self.use_kernel = bool(self.exact and _kernels.HAVE_NUMBA)
        if self.use_kernel:
            self._pack(matrix)

    @property
    def compiled_penalised(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(prm, tm)`` of the compiled kernel behind ``__call__``, for ``optimize.minimize`` to run
        its CS/ICS iterations compiled (same results); None on the numpy path (``use_kernel`` off)
        or when a subclass overrides ``__call__`` (the kernel would not be what it computes)."""
        if not self.use_kernel or type(self).__call__ is not Fitness.__call__:
            return None
        return self._prm, self._tm

    # ---------------------------------------------------------------- pieces
    def cost(self, X: np.ndarray) -> np.ndarray:
        """Paper Eq 23: ``k1 |dv| + k2 |dc|``."""
        return self.k1 * np.abs(X[:, 0]) + self.k2 * np.abs(X[:, 1])

    def cost_of(self, dv: float, dc: float) -> float:
        """``cost`` of the one manoeuvre ``(dv, dc)`` (the same IEEE operations, without numpy's
        per-call overhead: ``_result`` prices every decision with it)."""
        return self.k1 * abs(dv) + self.k2 * abs(dc)

    def own_velocity(self, X: np.ndarray):
        sp = self.v0 + X[:, 0]
        c = self.c0 + X[:, 1]
        return sp * np.sin(c), sp * np.cos(c)

    def clearance(self, X: np.ndarray, t: TargetArrays):
        """Exact scaled clearance ``dmin`` (n, T) over the horizon and the relative velocity."""
        ux, uy = self.own_velocity(X)
        wx = ux[:, None] - t.vx[None, :]
        wy = uy[:, None] - t.vy[None, :]
        qwx = t.m00 * wx + t.m01 * wy
        qwy = t.m10 * wx + t.m11 * wy
        dmin, _ = exact_min_clearance(t.q0x, t.q0y, qwx, qwy, self.H)
        return dmin, wx, wy, qwx, qwy

    def target_violations(self, X: np.ndarray, t: TargetArrays) -> np.ndarray:
        """Per-target violation (n, T) of the exact model (0 = satisfied).

        Hot path (few temporaries, no Python loop per nest or target): with ``q(t) = q0 + qw t``,
        ``|q(t*)|^2 = |q0|^2 + 2 t* (q0.qw) + t*^2 |qw|^2``, ``t* = clip(-(q0.qw)/|qw|^2, 0, H)``;
        the clearance violation is ``max(0, 1 - |q(t*)|^2)``.
        """
        sp = self.v0 + X[:, 0]
        c = self.c0 + X[:, 1]
        ux = (sp * np.sin(c))[:, None]
        uy = (sp * np.cos(c))[:, None]
        wx = ux - t.vx
        wy = uy - t.vy
        qwx = t.m00 * wx
        qwx += t.m01 * wy
        qwy = t.m10 * wx
        qwy += t.m11 * wy
        dot = t.q0x * qwx
        dot += t.q0y * qwy
        ww = qwx * qwx
        ww += qwy * qwy
        ww += 1e-300
        tt = dot / ww
        np.negative(tt, out=tt)
        np.maximum(tt, 0.0, out=tt)
        np.minimum(tt, self.H, out=tt)
        # 1 - |q(t*)|^2 = 1 - q0n2 - t* (2 dot + t* ww)
        d = ww * tt
        d += 2.0 * dot
        d *= tt
        d += t.q0n2
        viol = 1.0 - d
        np.maximum(viol, 0.0, out=viol)
        if t.any_inside:
            q0n = np.sqrt(t.q0n2)
            closing = -dot / (q0n * np.sqrt(ww) + 1e-12)
            v_in = np.where(dot > 0.0, 0.0, 1e-3 + (1.0 - q0n) + np.maximum(closing, 0.0))
            viol = np.where(t.inside, v_in, viol)
        if t.side_idx.size:
            k = t.side_idx
            sx, sy = wx[:, k], wy[:, k]
            Lx, Ly, sg = t.Lx[k], t.Ly[k], t.side[k]
            w2 = sx * sx + sy * sy + 1e-300
            dotL = sx * Lx + sy * Ly                       # L . w > 0: closing
            cross = sx * Ly - sy * Lx                      # > 0: target on the own port side
            perp = np.abs(cross) / np.sqrt(w2)
            wrong = (sg * cross > 0.0) & (dotL > 0.0) & (dotL <= self.H * w2) & (perp < self.dthr)
            if t.any_inside:
                wrong &= ~t.inside[k]
            viol[:, k] += np.where(wrong, 1e-3 + (self.dthr - perp) / self.dthr, 0.0)
        return viol

    def screen(self, X: np.ndarray) -> np.ndarray:
        """Penalised values with early exit: exact for feasible points, infeasible points only
        guaranteed ``>= P0`` (used to locate the cheapest feasible points of large grids)."""
        if self.use_kernel:
            X = np.ascontiguousarray(X, dtype=float)
            f = np.empty(X.shape[0])
            _kernels.penalised_early(X, self._prm, self._tm, f)
            return f
        return self(X)

    def per_target(self, x: np.ndarray) -> np.ndarray:
        """Per-target violation (T_constrained,) of one manoeuvre, targets in ``self.tc`` order."""
        if self.use_kernel:
            out = np.empty(self.tc_index.size)
            _kernels.per_target(float(x[0]), float(x[1]), self._prm, self._tm, out)
            return out
        return self.target_violations(np.atleast_2d(np.asarray(x, dtype=float)), self.tc)[0]

    def linear_violations(self, X: np.ndarray, t: TargetArrays) -> np.ndarray:
        """Per-target violation (n, T) of the linearised model, paper Eqs 11-12/24."""
        dg = linearised_delta_gamma(self.v0, t.phi[None, :], t.rel_speed[None, :],
                                    X[:, 0:1], -X[:, 1:2])
        margin = escape_margin_eq12(t.gamma[None, :], dg, t.mu1[None, :], t.mu2[None, :],
                                    t.side[None, :])
        return np.where(np.isnan(margin), 1.0, np.maximum(0.0, -margin))

    def global_violations(self, X: np.ndarray) -> np.ndarray:
        """Turn restrictions and Rule 8 (n,)."""
        dv, dc = X[:, 0], X[:, 1]
        v = np.zeros(X.shape[0])
        if not (self.turn_min or self.turn_max or self.r8c > 0.0 or self.r8v > 0.0):
            return v
        if self.turn_min:
            v += np.maximum(0.0, -dc)
        if self.turn_max:
            v += np.maximum(0.0, dc)
        if self.r8c > 0.0:
            a = np.abs(dc)
            v += np.where((a > RULE8_EPS_COURSE_RAD) & (a < self.r8c), 1e-3 + self.r8c - a, 0.0)
        if self.r8v > 0.0:
            a = np.abs(dv)
            v += np.where((a > RULE8_EPS_SPEED_MPS) & (a < self.r8v), 1e-3 + (self.r8v - a) / max(self.v0, 1e-9), 0.0)
        return v

    def _kernel(self, X: np.ndarray):
        """Compiled exact-model evaluation (``_kernels``): penalised value and violation (n,)."""
        X = np.ascontiguousarray(X, dtype=float)
        n = X.shape[0]
        f = np.empty(n)
        v = np.empty(n)
        _kernels.exact_penalised(X, self._prm, self._tm, f, v)
        return f, v

    def _pack(self, matrix: np.ndarray | None = None) -> None:
        """Pack scalars and the (13, T) target matrix for the kernels (``matrix``: the caller's
        per-target matrix whose rows 0-12 already have this layout)."""
        self._prm = np.array([self.v0, self.c0, self.H, self.dthr, self.k1, self.k2, float(self.turn_min),
                              float(self.turn_max), self.r8c, self.r8v, RULE8_EPS_COURSE_RAD,
                              RULE8_EPS_SPEED_MPS, self.P0])
        if matrix is None:
            t = self.all
            matrix = np.vstack([t.Lx, t.Ly, t.vx, t.vy, t.m00, t.m01, t.m10, t.m11, t.q0x, t.q0y,
                                t.q0n2, t.inside.astype(float), t.side.astype(float)])
        self._tm = np.ascontiguousarray(matrix[:13, self.tc_index], dtype=float)
        self._box = self.bounds.flatten()          # (speed low, high, course low, high)

    def scan(self, P: np.ndarray, costs: np.ndarray, cmax: float, K: np.ndarray,
             dc_axis: np.ndarray) -> tuple[int, int]:
        """First feasible point of ``P`` (rows sorted by ascending ``costs``) inside the bounds with
        cost < ``cmax``: ``(index or -1, points checked)``.  ``K[i]``: the index of row i's course in
        ``dc_axis`` (the kernel's sin/cos table).  Compiled with early exit per point (exact model);
        otherwise numpy batches in cost order."""
        B = self.bounds
        if self.use_kernel:
            c = self.c0 + dc_axis
            i, k = _kernels.scan_first_feasible(P, K, np.sin(c), np.cos(c), costs, float(cmax), self._box,
                                                self._prm, self._tm)
            return int(i), int(k)
        stop = int(np.searchsorted(costs, cmax, side="left"))
        idx = np.arange(stop)
        inb = (P[:stop, 0] >= B[0, 0]) & (P[:stop, 0] <= B[0, 1]) & (P[:stop, 1] >= B[1, 0]) & (P[:stop, 1] <= B[1, 1])
        idx = idx[inb]
        checked = 0
        for a in range(0, idx.size, 4096):
            sub = idx[a:a + 4096]
            v = self.violation(P[sub])
            ok = np.flatnonzero(v <= 0.0)
            if ok.size:
                return int(sub[ok[0]]), checked + int(ok[0]) + 1
            checked += sub.size
        return -1, checked

    def violation(self, X: np.ndarray) -> np.ndarray:
        """Total violation (n,), 0 = feasible."""
        if self.use_kernel:
            return self._kernel(X)[1]
        return self.violation_numpy(X)

    def violation_numpy(self, X: np.ndarray) -> np.ndarray:
        """Total violation (n,) by the numpy reference formulas."""
        v = self.global_violations(X)
        if self.exact:
            if self.tc.Lx.size:
                v = v + self.target_violations(X, self.tc).sum(axis=1)
        elif self.tl.Lx.size:
            v = v + self.linear_violations(X, self.tl).sum(axis=1)
        return v

    def __call__(self, X: np.ndarray) -> np.ndarray:
        if self.use_kernel:
            return self._kernel(X)[0]
        c = self.k1 * np.abs(X[:, 0]) + self.k2 * np.abs(X[:, 1])
        v = self.violation(X)
        return c + np.where(v > 0.0, self.P0 + v, 0.0)

    def safety_score(self, X: np.ndarray) -> np.ndarray:
        """Emergency score (n,): ``min_T dmin + 1e-3 * mean_T min(dmin, 1)`` over all targets,
        exact model (``dmin`` = horizon clearance / safety radius for circles).  Larger is safer.
        (Pruned targets cannot come within the ellipse, ``dmin > 1``: the kernel counts them as 1.)"""
        if self.use_kernel and self.tc_index.size:
            X = np.ascontiguousarray(X, dtype=float)
            out = np.empty(X.shape[0])
            _kernels.safety(X, self._prm, self._tm, int(self.all.Lx.size), out)
            return out
        return self.safety_score_numpy(X)

    def safety_score_numpy(self, X: np.ndarray) -> np.ndarray:
        """numpy reference of ``safety_score`` (all targets)."""
        t = self.all
        if t.Lx.size == 0:
            return np.full(X.shape[0], np.inf)
        dmin = self.clearance(X, t)[0]
        return dmin.min(axis=1) + 1e-3 * np.minimum(dmin, 1.0).mean(axis=1)
