"""Compiled ``resolve.time_to_clear`` (numba), with the numpy reference as the fallback.

``time_to_clear`` runs on every cycle of a held manoeuvre (``seamanship.never_clears``) over a
(candidates x 121 steps x targets) block: ~40 numpy operations whose call overhead (~1-3 us each)
is most of its cost, ~0.2 ms per decision with 5 targets (docs/campaign.md "Speed").  The kernel
computes, element by element and in the same order, the same IEEE expressions as the numpy
reference (``resolve._time_to_clear_numpy``; no fastmath, so no reassociation or fused
multiply-adds), and stops at the first instant at which every target is past and clear: the answer
is the same grid time (tested bit for bit against the reference on random encounters).

``USV_COLAV_NO_NUMBA=1`` (or no numba) leaves ``ttc`` as None: ``resolve`` then uses numpy.
"""

from __future__ import annotations

import math

import numpy as np

from ._kernels import HAVE_NUMBA

__all__ = ["ttc", "ttc_of"]

ttc = None
ttc_of = None

if HAVE_NUMBA:     # numba present and not switched off (service.decision._kernels decides that once)
    from numba import njit

    @njit(cache=True, nogil=True)
    def _square_band(r):  # pragma: no cover - compiled
        """``(lo, hi)`` for ``_reaches``: ``r * r * (1 -/+ 1e-12)`` for ``1e-100 <= r <= 1e100``, else NaNs
        (no squared test: hypot decides every case)."""
        if r >= 1e-100 and r <= 1e100:
            r2 = r * r
            return r2 * (1.0 - 1e-12), r2 * (1.0 + 1e-12)
        return math.nan, math.nan

    @njit(cache=True, nogil=True)
    def _reaches(x, y, r, r2_lo, r2_hi):  # pragma: no cover - compiled
        """``math.hypot(x, y) >= r``, the same answer for every input, mostly without the hypot: the
        squared norm decides when it is more than 1e-12 (relative) away from ``r * r`` - far beyond
        the rounding of either side (a few 1e-16; with ``1e-100 <= r``, no underflow reaches the
        band either) - and hypot decides the rest (and NaN, ``_square_band``'s NaNs)."""
        d2 = x * x + y * y
        if d2 >= r2_hi:
            return True
        if d2 < r2_lo:
            return False
        return math.hypot(x, y) >= r

    @njit(cache=True, nogil=True)
    def _ttc(ux, uy, tm, t, prm, out):  # pragma: no cover - compiled
        """``out[c]``: the first ``t[k]`` at which every target (columns of ``tm``: Lx, Ly, vx, vy,
        wmx, wmy, inv, wn, side, give) is past and clear with candidate velocity ``(ux[c], uy[c])``
        held (``memory.past_and_clear`` with ``postponed=False``, no cone), else inf.
        ``prm``: the widened gate ``wide``, ``cos``/``sin`` of the reference course.  (The range and the
        DCPA are compared with ``wide`` by ``_reaches``: ``math.hypot(...) >= wide``, the same answer.)"""
        wide, cc, sc = prm[0], prm[1], prm[2]
        lo, hi = _square_band(wide)         # (range and DCPA against the gate: ``_reaches``)
        n_t = tm.shape[1]
        for c in range(ux.shape[0]):
            out[c] = math.inf
            for k in range(t.shape[0]):
                tk = t[k]
                allok = True
                for j in range(n_t):
                    px = tm[0, j] + (tm[2, j] - ux[c]) * tk
                    py = tm[1, j] + (tm[3, j] - uy[c]) * tk
                    wmx, wmy = tm[4, j], tm[5, j]
                    if tm[7, j] < 0.05:                      # keeps station: far enough off
                        ok = _reaches(px, py, wide, lo, hi)
                    else:
                        tcpa = (px * wmx + py * wmy) * tm[6, j]
                        if tcpa < 0.0:                       # passed
                            ok = _reaches(px, py, wide, lo, hi)
                        elif tcpa >= 0.0 and tm[9, j] > 0.0:  # passing clear on the agreed side (DCPA)
                            ok = _reaches(px - wmx * tcpa, py - wmy * tcpa, wide, lo, hi)
                            sd = tm[8, j]
                            if ok and sd != 0.0:
                                tp = tcpa if tcpa > 0.0 else 0.0
                                stb = (px - wmx * tp) * cc - (py - wmy * tp) * sc
                                sg = 1.0 if stb > 0.0 else (-1.0 if stb < 0.0 else (0.0 if stb == 0.0 else stb))
                                ok = sg == sd
                        else:
                            ok = False
                    if not ok:
                        allok = False
                        break
                if allok:
                    out[c] = tk
                    break

    @njit(cache=True, nogil=True)
    def _ttc_of(ux, uy, M, idx, side, role, t, prm, out):  # pragma: no cover - compiled
        """``_ttc`` with its target table built here (``resolve.time_to_clear``'s numpy preparation,
        the same IEEE operations): ``M`` the problem's matrix (rows 0-3: Lx, Ly, vx, vy), ``idx`` the
        targets, ``side``/``role`` the problem's int8 codes; ``prm``: ``wide``, ``cos``/``sin`` of the
        reference course, the reference velocity ``mx``, ``my``, the give-way role code."""
        n_t = idx.shape[0]
        tm = np.empty((10, n_t))
        mx, my, give = prm[3], prm[4], prm[5]
        for k in range(n_t):
            j = idx[k]
            vx, vy = M[2, j], M[3, j]
            wmx = mx - vx
            wmy = my - vy
            w2 = wmx * wmx + wmy * wmy
            tm[0, k] = M[0, j]
            tm[1, k] = M[1, j]
            tm[2, k] = vx
            tm[3, k] = vy
            tm[4, k] = wmx
            tm[5, k] = wmy
            tm[6, k] = 1.0 / w2 if w2 > 1e-12 else 0.0
            tm[7, k] = math.sqrt(w2)
            tm[8, k] = float(side[j])
            tm[9, k] = 1.0 if role[j] == give else 0.0
        _ttc(ux, uy, tm, t, prm, out)

    ttc = _ttc
    ttc_of = _ttc_of
