"""The decision problem's set-up in one compiled call (numba): ``Problem.__init__``'s numeric part.

``decide()`` builds a :class:`service.decision.problem.Problem` 1-3 times per cycle.  With numba its
numeric part was two compiled calls (``_kernels.assess``, ``_kernels.classify``), each with its own
dispatch and packed parameter array, around ~15 numpy operations on arrays of a few targets (the
input check, the in-extremis gate, the offset to starboard at the CPA, the relative speed): call
overhead, not arithmetic (docs/campaign.md "Speed").  ``setup`` does all of it in one call.

It runs the same compiled ``assess`` and ``classify`` as before, and computes the rest element by
element with the same IEEE expressions, in the same order, as the numpy code it replaces in
``Problem.__init__`` (no fastmath: no reassociation, no fused multiply-adds; ``math.cos`` of the own
course is the C library's, as Python's ``math.cos``): the same bits (tested against the numpy code on
random inputs, ``tests/decision/test_setup_kernel.py``).

``USV_COLAV_NO_NUMBA=1`` (or no numba) leaves ``setup`` as None: ``Problem`` then runs the numpy path.
"""

from __future__ import annotations

import math

import numpy as np

from . import _kernels

__all__ = ["setup", "clear", "cpa_after", "settings_params", "X_ROWS"]

setup = None
clear = None
cpa_after = None

#: rows of ``setup``'s third output (float): the in-extremis gate (1/0), the target's offset to starboard
#: of the own course at the CPA, the relative speed
X_ROWS = ("extremis", "cpa_stbd", "rel_speed")

#: the settings part of ``setup``'s parameters, by settings object (frozen: the values cannot change;
#: the object is kept so that its id is not reused while it is in the table)
_PRM: dict[int, tuple] = {}


def settings_params(s, colocated_m: float) -> np.ndarray:
    """``setup``'s parameter vector with the own-ship slots (0-3) to fill: safety radius, DCPA gate,
    TCPA gate, horizon, max speed, co-located distance (4-9), profile (1 = paper), abaft-beam angle,
    head-on bearing and course tolerances, in-extremis DCPA and TCPA (10-15).  A fresh copy each
    call (the caller writes the own-ship slots)."""
    hit = _PRM.get(id(s))
    if hit is None or hit[0] is not s:
        if len(_PRM) >= 64:
            _PRM.clear()
        v = np.array([0.0, 0.0, 0.0, 0.0, s.safety_radius_m, s.dcpa_threshold_m, s.tcpa_threshold_s,
                      s.horizon_s, s.max_speed_mps, colocated_m, float(s.profile == "paper"), s.abaft_beam_rad,
                      s.head_on_bearing_tol_rad, s.head_on_course_tol_rad, s.in_extremis_dcpa_m,
                      s.in_extremis_tcpa_s], dtype=float)
        hit = _PRM[id(s)] = (s, v)
    return hit[1].copy()


if _kernels.HAVE_NUMBA:     # numba present and not switched off (_kernels decides that once)
    from numba import njit

    _assess = _kernels.assess
    _classify = _kernels.classify

    @njit(cache=True, nogil=True)
    def _setup(A, prm, hint, M, C, X):  # pragma: no cover - compiled
        """``A`` (T, 6) the targets (north, east, course, speed, length, beam); ``prm`` see
        ``settings_params`` with own north, east, course, speed in 0-3.  Fills ``M`` (``problem.ROWS``,
        as ``_kernels.assess``), ``C`` (4, T) int8 (as ``_kernels.classify``) and ``X`` (``X_ROWS``).
        Returns the flat index ``i * 6 + j`` of the first bad input (a non-finite value,
        or a negative speed, length or beam: ``_target_matrix``'s check), else -1; with a bad input the
        outputs are not filled."""
        n = A.shape[0]
        for i in range(n):
            for j in range(6):
                v = A[i, j]
                if not math.isfinite(v) or (j >= 3 and v < 0.0):
                    return i * 6 + j
        c0, v0 = prm[2], prm[3]
        own = np.empty(4)
        own[0], own[1], own[2], own[3] = prm[0], prm[1], c0, v0
        pa = np.empty(6)
        for k in range(6):
            pa[k] = prm[4 + k]
        _assess(A, own, pa, M)
        pc = np.empty(8)
        for k in range(6):
            pc[k] = prm[10 + k]
        pc[6], pc[7] = c0, v0
        _classify(M, A, hint, pc, C)
        ext_d, ext_t = prm[14], prm[15]
        cc, sc = math.cos(c0), math.sin(c0)
        for j in range(n):
            dcpa, tcpa = M[17, j], M[18, j]
            X[0, j] = 1.0 if (dcpa < ext_d and tcpa >= 0.0 and tcpa <= ext_t) else 0.0
            tp = tcpa if tcpa > 0.0 else 0.0          # np.maximum(tcpa, 0.0) (tcpa is finite here)
            wx, wy = M[22, j], M[23, j]
            px = M[0, j] - wx * tp
            py = M[1, j] - wy * tp
            X[1, j] = px * cc - py * sc
            X[2, j] = math.hypot(wx, wy)
        return -1

    @njit(cache=True, nogil=True)
    def _clear(M, X, side, role, prm, out):  # pragma: no cover - compiled
        """``memory.past_and_clear`` (``postponed=True``) per target of the problem, for the passing
        sides ``side`` and roles ``role`` (int8 codes; passing clear on the agreed side only for the
        give-way role ``prm[2]``): ``M`` the matrix (rows 13 range, 17 DCPA, 18 TCPA, 19 in the cone),
        ``X`` ``setup``'s rows (1 offset to starboard at the CPA, 2 relative speed); ``prm``: the
        widened gate, the TCPA gate, the give-way code.  ``out`` bool."""
        wide, tthr, give = prm[0], prm[1], prm[2]
        for j in range(out.shape[0]):
            rng, dcpa, tcpa = M[13, j], M[17, j], M[18, j]
            if M[19, j] > 0.0:
                out[j] = False
            elif X[2, j] < 0.05:                      # keeps station
                out[j] = rng >= wide
            else:
                sd = float(side[j])
                stb = X[1, j]
                sg = 1.0 if stb > 0.0 else (-1.0 if stb < 0.0 else (0.0 if stb == 0.0 else stb))   # np.sign
                passed = tcpa < 0.0 and rng >= wide
                passing = tcpa >= 0.0 and dcpa >= wide and (sd == 0.0 or sg == sd) and role[j] == give
                out[j] = passed or passing or tcpa > tthr

    @njit(cache=True, nogil=True)
    def _cpa_after(Lx, Ly, vx, vy, ux, uy, dcpa, tcpa):  # pragma: no cover - compiled
        """``geometry.relative_cpa(Lx, Ly, ux - vx, uy - vy)`` into ``dcpa``, ``tcpa``: the targets'
        CPA at the own velocity ``(ux, uy)`` (the same expressions, in the same order)."""
        for j in range(Lx.shape[0]):
            wx = ux - vx[j]
            wy = uy - vy[j]
            ww = wx * wx + wy * wy
            dot = Lx[j] * wx + Ly[j] * wy
            t = dot / ww if ww > 0.0 else 0.0
            tcpa[j] = t
            dcpa[j] = math.hypot(Lx[j] - wx * t, Ly[j] - wy * t)

    setup = _setup
    clear = _clear
    cpa_after = _cpa_after
