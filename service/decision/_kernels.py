"""Compiled hot path of the exact-model fitness (numba), with a pure-numpy fallback.

Why numba: the fitness is called ~10-30 times per decision on small arrays (population 8-12 x a
few targets).  numpy costs ~1.5-3 us of call overhead per array operation here, and the exact
model needs ~50 operations, i.e. ~100-160 us per call and several milliseconds per decision --
above the 2 ms p99 goal for 10 targets on its own.  The compiled kernel evaluates a whole
population x targets block in one call (~2-5 us for a population, ~50 us for the 1 500-point sweep
with 10 targets).  It computes exactly the formulas of ``Fitness.target_violations`` (the numpy
reference, also used for reporting and tested against this kernel).

Arguments are packed (``prm`` scalars, ``tm`` a (13, T) target matrix) because numba's dispatch
type-checks every argument (~1 us each).

Set ``USV_COLAV_NO_NUMBA=1`` to force the numpy path (or when numba is not installed).
"""

from __future__ import annotations

import math
import os

import numpy as np

__all__ = ["HAVE_NUMBA", "exact_penalised", "scan_first_feasible"]

HAVE_NUMBA = False
exact_penalised = None
scan_first_feasible = None

if os.environ.get("USV_COLAV_NO_NUMBA", "") not in ("1", "true", "yes"):
    try:
        from numba import njit
    except ImportError:  # pragma: no cover - numba is optional
        njit = None
    if njit is not None:
        @njit(cache=True, nogil=True)
        def _viol_point(dv, dc, early, prm, tm):  # pragma: no cover - compiled
            v0, c0, H, dthr = prm[0], prm[1], prm[2], prm[3]
            turn_min, turn_max, r8c, r8v, eps_c, eps_v = prm[6] > 0.0, prm[7] > 0.0, prm[8], prm[9], prm[10], prm[11]
            viol = 0.0
            if turn_min and dc < 0.0:
                viol += -dc
            if turn_max and dc > 0.0:
                viol += dc
            if r8c > 0.0:
                a = abs(dc)
                if a > eps_c and a < r8c:
                    viol += 1e-3 + r8c - a
            if r8v > 0.0:
                a = abs(dv)
                if a > eps_v and a < r8v:
                    viol += 1e-3 + (r8v - a) / max(v0, 1e-9)
            if early and viol > 0.0:
                return viol
            sp = v0 + dv
            c = c0 + dc
            ux = sp * math.sin(c)
            uy = sp * math.cos(c)
            for j in range(tm.shape[1]):
                wx = ux - tm[2, j]
                wy = uy - tm[3, j]
                qwx = tm[4, j] * wx + tm[5, j] * wy
                qwy = tm[6, j] * wx + tm[7, j] * wy
                dot = tm[8, j] * qwx + tm[9, j] * qwy
                ww = qwx * qwx + qwy * qwy + 1e-300
                if tm[11, j] > 0.0:
                    if not dot > 0.0:
                        q0n = math.sqrt(tm[10, j])
                        cl = -dot / (q0n * math.sqrt(ww) + 1e-12)
                        viol += 1e-3 + (1.0 - q0n) + max(cl, 0.0)
                        if early:
                            return viol
                    continue
                tt = -dot / ww
                if tt < 0.0:
                    tt = 0.0
                elif tt > H:
                    tt = H
                d = ww * tt
                d += 2.0 * dot
                d *= tt
                d += tm[10, j]
                if d < 1.0:
                    viol += 1.0 - d
                sg = tm[12, j]
                if sg != 0.0:
                    w2 = wx * wx + wy * wy + 1e-300
                    dotL = wx * tm[0, j] + wy * tm[1, j]
                    cross = wx * tm[1, j] - wy * tm[0, j]
                    perp = abs(cross) / math.sqrt(w2)
                    if sg * cross > 0.0 and dotL > 0.0 and dotL <= H * w2 and perp < dthr:
                        viol += 1e-3 + (dthr - perp) / dthr
                if early and viol > 0.0:
                    return viol
            return viol

        @njit(cache=True, nogil=True)
        def _exact_penalised(X, prm, tm, out_f, out_v):  # pragma: no cover - compiled
            k1, k2, P0 = prm[4], prm[5], prm[12]
            for i in range(X.shape[0]):
                dv = X[i, 0]
                dc = X[i, 1]
                viol = _viol_point(dv, dc, False, prm, tm)
                out_v[i] = viol
                cost = k1 * abs(dv) + k2 * abs(dc)
                out_f[i] = cost + (P0 + viol if viol > 0.0 else 0.0)

        @njit(cache=True, nogil=True)
        def _scan_first_feasible(P, costs, cmax, box, prm, tm):  # pragma: no cover - compiled
            """Index of the first feasible point of ``P`` (sorted by cost) inside the box with
            cost < cmax, or -1; and the number of points checked."""
            lo_v, hi_v, lo_c, hi_c = box[0], box[1], box[2], box[3]
            checked = 0
            for i in range(P.shape[0]):
                if costs[i] >= cmax:
                    break
                dv = P[i, 0]
                dc = P[i, 1]
                if dv < lo_v or dv > hi_v or dc < lo_c or dc > hi_c:
                    continue
                checked += 1
                viol = _viol_point(dv, dc, True, prm, tm)
                if viol <= 0.0:
                    return i, checked
            return -1, checked

        scan_first_feasible = _scan_first_feasible
        exact_penalised = _exact_penalised
        HAVE_NUMBA = True
