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

import numpy as np  # noqa: F401  (the compiled kernels take numpy arrays)

__all__ = ["HAVE_NUMBA", "exact_penalised", "penalised_early", "per_target", "safety",
           "mesh_screen", "scan_first_feasible", "scan_bands", "refine", "emergency", "cuckoo_block"]

HAVE_NUMBA = False
exact_penalised = None
scan_first_feasible = None
per_target = None
safety = None
penalised_early = None
mesh_screen = None
scan_bands = None
refine = None
cuckoo_block = None
emergency = None

if os.environ.get("USV_COLAV_NO_NUMBA", "") not in ("1", "true", "yes"):
    try:
        from numba import njit
    except ImportError:  # pragma: no cover - numba is optional
        njit = None
    if njit is not None:
        @njit(cache=True, nogil=True)
        def _viol_point(dv, dc, early, prm, tm):  # pragma: no cover - compiled
            c = prm[1] + dc
            return _viol_uv(dv, dc, math.sin(c), math.cos(c), early, prm, tm)

        @njit(cache=True, nogil=True)
        def _viol_uv(dv, dc, sin_c, cos_c, early, prm, tm):  # pragma: no cover - compiled
            """Total violation of manoeuvre (dv, dc); ``sin_c``/``cos_c`` of the new course."""
            v0, c0, H, dthr = prm[0], prm[1], prm[2], prm[3]
            viol = _global_viol(dv, dc, prm)   # turn restrictions and Rule 8 (shared with the scans)
            if early and viol > 0.0:
                return viol
            sp = v0 + dv
            ux = sp * sin_c
            uy = sp * cos_c
            for j in range(tm.shape[1]):
                viol += _viol_target(ux, uy, H, dthr, tm, j)
                if early and viol > 0.0:
                    return viol
            return viol

        @njit(cache=True, nogil=True)
        def _viol_target(ux, uy, H, dthr, tm, j):  # pragma: no cover - compiled
            """Violation of target j (column of ``tm``) for own velocity (ux, uy)."""
            viol = 0.0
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
                return viol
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
            return viol

        @njit(cache=True, nogil=True)
        def _per_target(dv, dc, prm, tm, out):  # pragma: no cover - compiled
            """Per-target violations (T,) of one manoeuvre (no global terms)."""
            sp = prm[0] + dv
            c = prm[1] + dc
            ux = sp * math.sin(c)
            uy = sp * math.cos(c)
            for j in range(tm.shape[1]):
                out[j] = _viol_target(ux, uy, prm[2], prm[3], tm, j)

        @njit(cache=True, nogil=True)
        def _penalised_point(dv, dc, prm, tm):  # pragma: no cover - compiled
            """Penalised value (Eq 23 cost, + P0 + violation if infeasible) and violation of one point."""
            viol = _viol_point(dv, dc, False, prm, tm)
            cost = prm[4] * abs(dv) + prm[5] * abs(dc)
            return cost + (prm[12] + viol if viol > 0.0 else 0.0), viol

        @njit(cache=True, nogil=True)
        def _exact_penalised(X, prm, tm, out_f, out_v):  # pragma: no cover - compiled
            for i in range(X.shape[0]):
                out_f[i], out_v[i] = _penalised_point(X[i, 0], X[i, 1], prm, tm)

        @njit(cache=True, nogil=True)
        def _clip_rows(A, m, lo, hi):  # pragma: no cover - compiled
            """Clip rows ``0..m-1`` of ``A`` to the box in place (``_opt_common._clip``; a NaN stays NaN)."""
            for i in range(m):
                for k in range(A.shape[1]):
                    v = A[i, k]
                    if v < lo[k]:
                        v = lo[k]
                    if v > hi[k]:
                        v = hi[k]
                    A[i, k] = v

        @njit(cache=True, nogil=True)
        def _stable_argsort(a):  # pragma: no cover - compiled
            """``np.argsort(a, kind="mergesort")`` (stable, NaN last) for the few nests of a cuckoo
            block: an insertion sort, which numba compiles in a fraction of the time its mergesort
            takes (~19 s of a cold start otherwise)."""
            n = a.size
            idx = np.empty(n, dtype=np.int64)
            key = np.empty(n)
            for i in range(n):
                idx[i] = i
                key[i] = math.inf if a[i] != a[i] else a[i]
            for i in range(1, n):
                j = idx[i]
                v = key[j]
                k = i - 1
                while k >= 0 and key[idx[k]] > v:
                    idx[k + 1] = idx[k]
                    k -= 1
                idx[k + 1] = j
            return idx

        @njit(cache=True, nogil=True)
        def _greedy_rows(X, f, Xn, lo, hi, changed_only, prm, tm):  # pragma: no cover - compiled
            """Clip ``Xn`` to the box, evaluate its rows (only those that differ from ``X`` when
            ``changed_only``; NaN -> +inf) and keep the better ones in place (greedy selection,
            paper 4.2.3).  Returns the number of rows evaluated.  Same semantics as
            ``_cuckoo._greedy_changed`` / ``_greedy_all``."""
            n, d = X.shape
            nfev = 0
            _clip_rows(Xn, n, lo, hi)
            for i in range(n):
                if changed_only:
                    same = True
                    for k in range(d):
                        if Xn[i, k] != X[i, k]:
                            same = False
                    if same:
                        continue
                fn = _penalised_point(Xn[i, 0], Xn[i, 1], prm, tm)[0]
                if fn != fn:
                    fn = math.inf
                nfev += 1
                if fn < f[i]:
                    f[i] = fn
                    for k in range(d):
                        X[i, k] = Xn[i, k]
            return nfev

        @njit(cache=True, nogil=True)
        def _argmin_first(f):  # pragma: no cover - compiled
            k = 0
            for i in range(1, f.size):
                if f[i] < f[k]:
                    k = i
            return k

        @njit(cache=True, nogil=True)
        def _cuckoo_block(b0, X, f, L, walk_r, perm_j, perm_k, R, cross, probes, mid_a, mid_b,
                          lo, hi, width, par, st, prm, tm, hist):  # pragma: no cover - compiled
            """Iterations ``b0 ..`` of one pre-drawn block of ``_cuckoo._run_cuckoo`` (CS / ICS,
            discovery "component" or "nest", no callback) with the compiled exact-model fitness:
            the same steps, arithmetic and random numbers as the Python loop, so the same result
            (tested bit for bit), without ~20 numpy calls per iteration.

            Steps per iteration (paper 4.2.3): 2 Lévy flight (Eq 18; ``L`` holds alpha_c of Eq 20
            times the Mantegna draw), greedy; 3 discovery + biased random walk (Eq 19; ``walk_r``
            is 0 for undiscovered components), greedy; ICS only: 4 DE/rand/1 (Eq 21) + binomial
            crossover (Eq 22), greedy; ext_local / ext_mid candidates replacing the worst nests;
            5 best nest, history, ext_restart stall counter.

            ``par`` = (ics, K, n_loc, n_mid, loc_up, loc_down, stall_max, rtol); ``st`` (in/out) =
            (loc_scale, f_ref, stall, ib, nfev).  Returns the index after the last iteration done
            and whether an ext_restart is due there (the caller redraws the population, whose
            random numbers come after this block's, and resumes)."""
            n, d = X.shape
            ics = par[0] > 0.0
            K = par[1]
            n_loc = int(par[2])
            n_mid = int(par[3])
            loc_up, loc_down = par[4], par[5]
            stall_max = int(par[6])
            rtol = par[7]
            loc_scale, f_ref, stall, ib, nfev = st[0], st[1], int(st[2]), int(st[3]), int(st[4])
            Xn = np.empty((n, d))
            m = n_loc + n_mid
            P = np.empty((m, d))
            fp = np.empty(m)
            B = L.shape[0]
            b = b0
            restart = False
            while b < B:
                # step 2: Lévy flight, Eq 18, greedy selection
                for i in range(n):
                    for k in range(d):
                        t = X[i, k] - X[ib, k]
                        t *= L[b, i, k]
                        Xn[i, k] = t + X[i, k]
                nfev += _greedy_rows(X, f, Xn, lo, hi, True, prm, tm)
                # step 3: discovery, biased random walk Eq 19, greedy selection
                for i in range(n):
                    for k in range(d):
                        t = X[perm_j[b, i], k] - X[perm_k[b, i], k]
                        t *= walk_r[b, i, k]
                        Xn[i, k] = t + X[i, k]
                nfev += _greedy_rows(X, f, Xn, lo, hi, True, prm, tm)
                if ics:
                    # step 4: DE/rand/1 Eq 21 + binomial crossover Eq 22, greedy selection
                    for i in range(n):
                        r0, r1, r2 = R[b, i, 0], R[b, i, 1], R[b, i, 2]
                        for k in range(d):
                            if cross[b, i, k]:
                                Xn[i, k] = X[r0, k] + K * (X[r1, k] - X[r2, k])
                            else:
                                Xn[i, k] = X[i, k]
                    nfev += _greedy_rows(X, f, Xn, lo, hi, False, prm, tm)
                    if m > 0:
                        # ext_local probes around the best nest and ext_mid midpoints (NOT in the paper)
                        ib = _argmin_first(f)
                        fbest = f[ib]
                        for q in range(n_loc):
                            for k in range(d):
                                P[q, k] = X[ib, k] + probes[b, q, k] * (loc_scale * width[k])
                        for q in range(n_mid):
                            a, c = mid_a[b, q], mid_b[b, q]
                            for k in range(d):
                                P[n_loc + q, k] = (X[a, k] + X[c, k]) * 0.5
                        _clip_rows(P, m, lo, hi)
                        for q in range(m):
                            fq = _penalised_point(P[q, 0], P[q, 1], prm, tm)[0]
                            fp[q] = math.inf if fq != fq else fq
                        nfev += m
                        # the best candidates replace the worst nests, each only if better
                        worst = _stable_argsort(-f)
                        order = _stable_argsort(fp)
                        for q in range(min(m, n)):
                            w, o = worst[q], order[q]
                            if fp[o] < f[w]:
                                f[w] = fp[o]
                                for k in range(d):
                                    X[w, k] = P[o, k]
                        if n_loc > 0:
                            if fp[:n_loc].min() < fbest:
                                loc_scale = min(loc_scale * loc_up, 0.5)
                            else:
                                loc_scale = max(loc_scale * loc_down, 1e-300)
                # step 5: best nest
                ib = _argmin_first(f)
                fb = f[ib]
                hist[b] = fb
                b += 1
                if stall_max > 0:
                    if fb < f_ref - rtol * abs(f_ref):
                        f_ref = fb
                        stall = 0
                    else:
                        stall += 1
                        if stall >= stall_max:
                            restart = True
                            break
            st[0], st[1], st[2], st[3], st[4] = loc_scale, f_ref, float(stall), float(ib), float(nfev)
            return b, restart

        @njit(cache=True, nogil=True)
        def _penalised_early(X, prm, tm, out_f):  # pragma: no cover - compiled
            """Like ``_exact_penalised`` but stops summing at the first violated target: exact for
            feasible points, a lower bound of the violation for infeasible ones (ranking only)."""
            k1, k2, P0 = prm[4], prm[5], prm[12]
            for i in range(X.shape[0]):
                dv = X[i, 0]
                dc = X[i, 1]
                viol = _viol_point(dv, dc, True, prm, tm)
                cost = k1 * abs(dv) + k2 * abs(dc)
                out_f[i] = cost + (P0 + viol if viol > 0.0 else 0.0)

        @njit(cache=True, nogil=True)
        def _global_viol(dv, dc, prm):  # pragma: no cover - compiled
            """Turn restrictions (Rules 14, 15, 17(c)) and Rule 8 terms of ``_viol_uv``."""
            v0 = prm[0]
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
            return viol

        @njit(cache=True, nogil=True)
        def _viol_first(dv, dc, sin_c, cos_c, prm, tm, first):  # pragma: no cover - compiled
            """Early-exit violation of (dv, dc) that tries target ``first`` (the last violator of a
            neighbouring point) before the others: ``(viol, violating target or -1)``.  Exact (the
            full sum, 0) for a feasible point; for an infeasible one a positive lower bound."""
            viol = _global_viol(dv, dc, prm)
            if viol > 0.0:
                return viol, first
            sp = prm[0] + dv
            ux = sp * sin_c
            uy = sp * cos_c
            H, dthr = prm[2], prm[3]
            T = tm.shape[1]
            if first >= 0 and first < T:
                viol = _viol_target(ux, uy, H, dthr, tm, first)
                if viol > 0.0:
                    return viol, first
            for j in range(T):
                if j == first:
                    continue
                viol = _viol_target(ux, uy, H, dthr, tm, j)
                if viol > 0.0:
                    return viol, j
            return 0.0, first

        @njit(cache=True, nogil=True)
        def _scan_first_feasible(P, K, sin_tab, cos_tab, costs, cmax, box, prm, tm):  # pragma: no cover - compiled
            """Index of the first feasible point of ``P`` (sorted by cost) inside the box with
            cost < cmax, or -1; and the number of points checked.  Each point tries the previous
            point's violator first (neighbours in cost order are mostly stopped by the same target)."""
            lo_v, hi_v, lo_c, hi_c = box[0], box[1], box[2], box[3]
            checked = 0
            first = 0
            for i in range(P.shape[0]):
                if costs[i] >= cmax:
                    break
                dv = P[i, 0]
                dc = P[i, 1]
                if dv < lo_v or dv > hi_v or dc < lo_c or dc > hi_c:
                    continue
                checked += 1
                k = K[i]
                viol, first = _viol_first(dv, dc, sin_tab[k], cos_tab[k], prm, tm, first)
                if viol <= 0.0:
                    return i, checked
            return -1, checked

        @njit(cache=True, nogil=True, error_model="numpy")
        def _mark_clearance(j, dvs, sns, css, n, prm, tm, mark):  # pragma: no cover - compiled
            """``mark[i]`` = target j's clearance term of ``_viol_target`` (exact cone over the
            horizon, or "opening range" when inside) is violated at point i -- branch-free over a
            batch so the compiler can vectorise it.  A marked point is infeasible."""
            v0, H = prm[0], prm[2]
            vx, vy = tm[2, j], tm[3, j]
            m00, m01, m10, m11 = tm[4, j], tm[5, j], tm[6, j], tm[7, j]
            q0x, q0y, q0n2 = tm[8, j], tm[9, j], tm[10, j]
            inside = tm[11, j] > 0.0
            for i in range(n):
                sp = v0 + dvs[i]
                wx = sp * sns[i] - vx
                wy = sp * css[i] - vy
                qwx = m00 * wx + m01 * wy
                qwy = m10 * wx + m11 * wy
                dot = q0x * qwx + q0y * qwy
                ww = qwx * qwx + qwy * qwy + 1e-300
                tt = min(max(-dot / ww, 0.0), H)
                d = (ww * tt + 2.0 * dot) * tt + q0n2
                mark[i] = (not dot > 0.0) if inside else (d < 1.0)

        @njit(cache=True, nogil=True)
        def _scan_bands(sv, sc, kv, kc, sin_tab, cos_tab, cmax, box, prm, tm, out):  # pragma: no cover - compiled
            """Cheapest feasible point of the lattice ``(iv sv, ic sc)``, ``|iv| <= kv``, ``|ic| <= kc``,
            inside the box, with cost (Eq 23) ``< cmax``; ties go to the lowest mesh index
            ``(iv + kv) (2 kc + 1) + ic + kc`` -- i.e. the first feasible point of the stable cost-sorted
            lattice (``_scan_first_feasible`` over ``decide._sorted_lattice``), without the table.

            The lattice is visited in increasing-cost bands of width ``4 max(k1 sv, k2 sc)``.  A band's
            points that pass the turn restrictions and Rule 8 are gathered, then filtered by one
            branch-free (vectorisable) clearance pass per target -- targets in decreasing order of the
            points they stopped in earlier bands, survivors compacted after each pass -- and only the
            points no target's clearance term stopped get the full early-exit test (side terms).  The
            first band with a feasible point ends the scan.  ``sin_tab``/``cos_tab``: sin/cos of the new course per column ``ic + kc``.
            ``out`` = (dv, dc, cost).  Returns (found, points tested).  Needs ``k1, k2 > 0``."""
            k1, k2 = prm[4], prm[5]
            lo_v, hi_v, lo_c, hi_c = box[0], box[1], box[2], box[3]
            nc = 2 * kc + 1
            width = 4.0 * max(k1 * sv, k2 * sc)
            top = k1 * float(kv) * sv + k2 * float(kc) * sc   # the dearest lattice point
            if cmax > top + width:
                cmax = top + width
            cap = min(nc * 2 * (int(width / (k1 * sv)) + 4), (2 * kv + 1) * nc)
            bdv = np.empty(cap)
            bdc = np.empty(cap)
            bsn = np.empty(cap)
            bcs = np.empty(cap)
            bco = np.empty(cap)
            brk = np.empty(cap, dtype=np.int64)
            mark = np.empty(cap, dtype=np.bool_)
            bix = np.empty(cap, dtype=np.int64)
            T = tm.shape[1]
            kills = np.zeros(T, dtype=np.int64)
            order = np.arange(T)
            first = 0
            r8v = prm[9]
            checked = 0
            found = False
            best_cost = math.inf
            best_rank = 0
            blo = 0.0
            while blo < cmax:
                bhi = min(blo + width, cmax)
                nb = 0
                for ic in range(-kc, kc + 1):
                    dc = float(ic) * sc
                    if dc < lo_c or dc > hi_c:
                        continue
                    cc = k2 * abs(dc)
                    if cc >= bhi:
                        continue
                    if _global_viol(0.0, dc, prm) > 0.0:   # the column's turn/Rule 8 course terms
                        continue
                    m_lo = int(math.floor((blo - cc) / k1 / sv)) - 1
                    m_hi = int(math.ceil((bhi - cc) / k1 / sv)) + 1
                    if m_lo < 0:
                        m_lo = 0
                    if m_hi > kv:
                        m_hi = kv
                    for m in range(m_lo, m_hi + 1):
                        for sgn in range(2):
                            if sgn == 1 and m == 0:
                                continue
                            iv = m if sgn == 0 else -m
                            dv = float(iv) * sv
                            if dv < lo_v or dv > hi_v:
                                continue
                            cost = k1 * abs(dv) + k2 * abs(dc)
                            if cost < blo or cost >= bhi:
                                continue
                            if r8v > 0.0 and _global_viol(dv, dc, prm) > 0.0:
                                continue
                            bdv[nb] = dv
                            bdc[nb] = dc
                            bsn[nb] = sin_tab[ic + kc]
                            bcs[nb] = cos_tab[ic + kc]
                            bco[nb] = cost
                            brk[nb] = (iv + kv) * nc + ic + kc
                            nb += 1
                checked += nb
                # filter: one branch-free clearance pass per target (most-stopping target first,
                # counts carried over from the previous bands), survivors compacted after each
                # pass; a marked point is infeasible, so only the survivors need the exact test
                alive = nb
                for i in range(nb):
                    bix[i] = i
                for jj in range(T):
                    if alive == 0:
                        break
                    j = order[jj]
                    _mark_clearance(j, bdv, bsn, bcs, alive, prm, tm, mark)
                    w = 0
                    for i in range(alive):
                        if not mark[i]:
                            bdv[w] = bdv[i]
                            bsn[w] = bsn[i]
                            bcs[w] = bcs[i]
                            bix[w] = bix[i]
                            w += 1
                    kills[j] += alive - w
                    alive = w
                for i in range(alive):
                    b = bix[i]
                    cost = bco[b]
                    rank = brk[b]
                    if found and (cost > best_cost or (cost == best_cost and rank > best_rank)):
                        continue
                    viol, first = _viol_first(bdv[i], bdc[b], bsn[i], bcs[i], prm, tm, first)
                    if viol <= 0.0:
                        found = True
                        best_cost = cost
                        best_rank = rank
                        out[0] = bdv[i]
                        out[1] = bdc[b]
                        out[2] = cost
                if found:
                    break
                # targets ordered by how many points they stopped so far (stable insertion sort)
                for a in range(1, T):
                    j = order[a]
                    q = a - 1
                    while q >= 0 and kills[order[q]] < kills[j]:
                        order[q + 1] = order[q]
                        q -= 1
                    order[q + 1] = j
                blo = bhi
            return found, checked

        @njit(cache=True, nogil=True, error_model="numpy")
        def _add_target_batch(j, sp, sn, cs, n, prm, tm, acc):  # pragma: no cover - compiled
            """``acc[i] += _viol_target(sp[i] sn[i], sp[i] cs[i], ...)`` for target j over a batch of
            points, the same formulas and operation order, written without data-dependent branches
            (loop-invariant cases hoisted) so the compiler can vectorise the loop."""
            H, dthr = prm[2], prm[3]
            vx, vy = tm[2, j], tm[3, j]
            m00, m01, m10, m11 = tm[4, j], tm[5, j], tm[6, j], tm[7, j]
            q0x, q0y, q0n2 = tm[8, j], tm[9, j], tm[10, j]
            Lx, Ly, sg = tm[0, j], tm[1, j], tm[12, j]
            if tm[11, j] > 0.0:       # inside: opening range (no side)
                q0n = math.sqrt(q0n2)
                for i in range(n):
                    wx = sp[i] * sn[i] - vx
                    wy = sp[i] * cs[i] - vy
                    qwx = m00 * wx + m01 * wy
                    qwy = m10 * wx + m11 * wy
                    dot = q0x * qwx + q0y * qwy
                    ww = qwx * qwx + qwy * qwy + 1e-300
                    cl = -dot / (q0n * math.sqrt(ww) + 1e-12)
                    v = 1e-3 + (1.0 - q0n) + max(cl, 0.0)
                    acc[i] += 0.0 if dot > 0.0 else v
                return
            for i in range(n):
                wx = sp[i] * sn[i] - vx
                wy = sp[i] * cs[i] - vy
                qwx = m00 * wx + m01 * wy
                qwy = m10 * wx + m11 * wy
                dot = q0x * qwx + q0y * qwy
                ww = qwx * qwx + qwy * qwy + 1e-300
                tt = min(max(-dot / ww, 0.0), H)
                d = ww * tt
                d += 2.0 * dot
                d *= tt
                d += q0n2
                v = 1.0 - d if d < 1.0 else 0.0
                if sg != 0.0:
                    w2 = wx * wx + wy * wy + 1e-300
                    dotL = wx * Lx + wy * Ly
                    cross = wx * Ly - wy * Lx
                    perp = abs(cross) / math.sqrt(w2)
                    wrong = sg * cross > 0.0 and dotL > 0.0 and dotL <= H * w2 and perp < dthr
                    v += (1e-3 + (dthr - perp) / dthr) if wrong else 0.0
                acc[i] += v

        @njit(cache=True, nogil=True)
        def _mesh_screen(dv_axis, dc_axis, prm, tm, out_f, seeds):  # pragma: no cover - compiled
            """Penalised values (Eq 23 + penalty, the full violation sum as ``_exact_penalised``) of
            the mesh ``dv_axis x dc_axis`` in ``decide._mesh`` order (row ``iv * n_dc + ic``), without
            building it; one vectorisable pass per target.  ``seeds`` (4,) gets the first minimum
            overall and the first minimum among the feasible points with a port turn
            (``dc < -1e-12``), no turn, a starboard turn (-1: none)."""
            k1, k2, P0, v0 = prm[4], prm[5], prm[12], prm[0]
            nv = dv_axis.size
            nc = dc_axis.size
            n = nv * nc
            sp = np.empty(n)
            sn = np.empty(n)
            cs = np.empty(n)
            acc = np.empty(n)
            sin_tab = np.empty(nc)
            cos_tab = np.empty(nc)
            for ic in range(nc):
                c = prm[1] + dc_axis[ic]
                sin_tab[ic] = math.sin(c)
                cos_tab[ic] = math.cos(c)
            for iv in range(nv):
                dv = dv_axis[iv]
                for ic in range(nc):
                    i = iv * nc + ic
                    sp[i] = v0 + dv
                    sn[i] = sin_tab[ic]
                    cs[i] = cos_tab[ic]
                    acc[i] = _global_viol(dv, dc_axis[ic], prm)
            for j in range(tm.shape[1]):
                _add_target_batch(j, sp, sn, cs, n, prm, tm, acc)
            for q in range(4):
                seeds[q] = -1
            best = math.inf
            bs0 = math.inf
            bs1 = math.inf
            bs2 = math.inf
            for iv in range(nv):
                dv = dv_axis[iv]
                for ic in range(nc):
                    dc = dc_axis[ic]
                    i = iv * nc + ic
                    viol = acc[i]
                    cost = k1 * abs(dv) + k2 * abs(dc)
                    f = cost + (P0 + viol if viol > 0.0 else 0.0)
                    out_f[i] = f
                    if f < best:
                        best = f
                        seeds[0] = i
                    if f < P0:
                        if dc < -1e-12:
                            if f < bs0:
                                bs0 = f
                                seeds[1] = i
                        elif dc <= 1e-12:
                            if f < bs1:
                                bs1 = f
                                seeds[2] = i
                        elif f < bs2:
                            bs2 = f
                            seeds[3] = i

        @njit(cache=True, nogil=True)
        def _refine(x, fx, box, stages, prm, tm, out):  # pragma: no cover - compiled
            """Nested local grids around ``x`` (``stages`` rows: half-width course, half-width speed,
            step course, step speed), each as ``decide._local_axes`` + ``_mesh_screen``: the grid's
            first minimum replaces the incumbent when it is cheaper.  ``out`` = (dv, dc, f); returns
            the number of points evaluated."""
            bdv = x[0]
            bdc = x[1]
            bf = fx
            n = 0
            seeds = np.empty(4, dtype=np.int64)
            for st in range(stages.shape[0]):
                hc, hv, sc, sv = stages[st, 0], stages[st, 1], stages[st, 2], stages[st, 3]
                kv = int(round(hv / sv))
                kc = int(round(hc / sc))
                zv = np.empty(2 * kv + 1)
                zc = np.empty(2 * kc + 1)
                for a in range(-kv, kv + 1):
                    zv[a + kv] = min(max(bdv + float(a) * sv, box[0]), box[1])
                for b in range(-kc, kc + 1):
                    zc[b + kc] = min(max(bdc + float(b) * sc, box[2]), box[3])
                f = np.empty(zv.size * zc.size)
                _mesh_screen(zv, zc, prm, tm, f, seeds)
                n += f.size
                k = seeds[0]
                if f[k] < bf:
                    bf = f[k]
                    bdv = zv[k // zc.size]
                    bdc = zc[k % zc.size]
            out[0] = bdv
            out[1] = bdc
            out[2] = bf
            return n

        scan_first_feasible = _scan_first_feasible
        mesh_screen = _mesh_screen
        scan_bands = _scan_bands
        refine = _refine
        per_target = _per_target
        penalised_early = _penalised_early
        @njit(cache=True, nogil=True, error_model="numpy")
        def _safety(X, prm, tm, n_all, out):  # pragma: no cover - compiled
            """Emergency score: min over targets of the horizon clearance ``dmin`` plus 1e-3 x the
            mean of ``min(dmin, 1)`` over ``n_all`` targets (the ``n_all - T`` pruned ones count 1).
            One branch-free pass per target over all points (vectorisable); ``dmin`` as
            ``geometry.exact_min_clearance`` (``sqrt(dx^2 + dy^2)`` at the clamped CPA time)."""
            v0, c0, H = prm[0], prm[1], prm[2]
            n = X.shape[0]
            T = tm.shape[1]
            ux = np.empty(n)
            uy = np.empty(n)
            dmin = np.empty(n)
            acc = np.empty(n)
            for i in range(n):
                sp = v0 + X[i, 0]
                c = c0 + X[i, 1]
                ux[i] = sp * math.sin(c)
                uy[i] = sp * math.cos(c)
                dmin[i] = math.inf
                acc[i] = float(n_all - T)
            for j in range(T):
                vx, vy = tm[2, j], tm[3, j]
                m00, m01, m10, m11 = tm[4, j], tm[5, j], tm[6, j], tm[7, j]
                q0x, q0y = tm[8, j], tm[9, j]
                for i in range(n):
                    wx = ux[i] - vx
                    wy = uy[i] - vy
                    qwx = m00 * wx + m01 * wy
                    qwy = m10 * wx + m11 * wy
                    dot = q0x * qwx + q0y * qwy
                    ww = qwx * qwx + qwy * qwy
                    tt = min(max(-dot / ww, 0.0), H) if ww > 0.0 else 0.0
                    dx = q0x + qwx * tt
                    dy = q0y + qwy * tt
                    d = math.sqrt(dx * dx + dy * dy)
                    dmin[i] = min(dmin[i], d)
                    acc[i] += min(d, 1.0)
            for i in range(n):
                dm = dmin[i] if T > 0 else 1.0
                out[i] = min(dm, 1.0e300) + 1e-3 * acc[i] / max(n_all, 1)

        @njit(cache=True, nogil=True)
        def _pick_safest(X, n, prm, tm, n_all, buf):  # pragma: no cover - compiled
            """``decide._emergency``'s ``pick`` over rows ``0..n-1`` of ``X``: the highest safety
            score rounded as ``np.round(score, 9)`` (multiply, rint, divide, as numpy does), ties to
            the lowest Eq 23 cost, then the first row.  -1 if a score is NaN (the caller then uses
            the numpy reference, which sorts)."""
            _safety(X[:n], prm, tm, n_all, buf)
            mx = -math.inf
            for i in range(n):
                v = np.rint(buf[i] * 1e9) / 1e9
                if v != v:
                    return -1
                buf[i] = v
                if v > mx:
                    mx = v
            k1, k2 = prm[4], prm[5]
            best, best_c = -1, math.inf
            for i in range(n):
                if buf[i] == mx:
                    c = k1 * abs(X[i, 0]) + k2 * abs(X[i, 1])
                    if best < 0 or c < best_c:
                        best, best_c = i, c
            return best

        @njit(cache=True, nogil=True)
        def _emergency(X, offs, sizes, box, prm, tm, n_all, out):  # pragma: no cover - compiled
            """``decide._emergency`` compiled: pick the safest row of ``X`` (sweep mesh + extra
            points), then for each refinement stage ``s`` the safest of the local grid
            ``center + offs[stage rows]`` (clipped to the box, rows as ``decide._local``) plus the
            center itself (last).  ``out`` = (dv, dc).  Returns False if a NaN score was met."""
            m_max = 0
            for st in range(sizes.size):
                if sizes[st] > m_max:
                    m_max = sizes[st]
            buf = np.empty(max(X.shape[0], m_max + 1))
            k = _pick_safest(X, X.shape[0], prm, tm, n_all, buf)
            if k < 0:
                return False
            cx, cy = X[k, 0], X[k, 1]
            Z = np.empty((m_max + 1, 2))
            o = 0
            for st in range(sizes.size):
                m = sizes[st]
                for i in range(m):
                    z0 = cx + offs[o + i, 0]
                    z1 = cy + offs[o + i, 1]
                    Z[i, 0] = min(max(z0, box[0]), box[1])
                    Z[i, 1] = min(max(z1, box[2]), box[3])
                Z[m, 0] = cx
                Z[m, 1] = cy
                k = _pick_safest(Z, m + 1, prm, tm, n_all, buf)
                if k < 0:
                    return False
                cx, cy = Z[k, 0], Z[k, 1]
                o += m
            out[0] = cx
            out[1] = cy
            return True

        emergency = _emergency
        safety = _safety
        exact_penalised = _exact_penalised
        cuckoo_block = _cuckoo_block
        HAVE_NUMBA = True
