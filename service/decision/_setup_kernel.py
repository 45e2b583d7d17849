"""The decision problem's set-up in one compiled call (numba): ``Problem.__init__``'s numeric part.

``decide()`` builds a :class:`service.decision.problem.Problem` 1-3 times per cycle.  With numba its
numeric part was two compiled calls (``assess``, ``classify``, now in this file), each with its own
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
from .colregs import NOT_UNDER_WAY_SPEED_MPS as _NOT_UNDER_WAY_MPS   # a compile-time constant in _classify

__all__ = ["setup", "setup_flags", "actors", "clear", "cpa_after", "solver_inputs", "assess", "classify",
           "settings_params", "X_ROWS", "B_ROWS"]

setup = None
setup_flags = None
actors = None
clear = None
cpa_after = None
solver_inputs = None
assess = None
classify = None

#: rows of ``setup``'s third output (float): the in-extremis gate (1/0), the target's offset to starboard
#: of the own course at the CPA, the relative speed
X_ROWS = ("extremis", "cpa_stbd", "rel_speed")
#: rows of ``setup_flags``'s bool output: in the cone, risk, the in-extremis gate (the matrix's and
#: ``X``'s 1/0 rows as ``> 0.0`` masks)
B_ROWS = ("in_cone", "risk", "extremis")

#: the settings part of ``setup``'s parameters, by settings object (frozen: the values cannot change;
#: the object is kept so that its id is not reused while it is in the table)
_PRM: dict[int, tuple] = {}


def settings_params(s, colocated_m: float) -> np.ndarray:
    """``setup``'s parameter vector with the own-ship slots (0-3) to fill: safety radius, DCPA gate,
    TCPA gate, horizon, max speed, co-located distance (4-9), profile (1 = paper), abaft-beam angle,
    head-on bearing and course tolerances, in-extremis DCPA, TCPA and range (10-16).  A fresh
    copy each call (the caller writes the own-ship slots)."""
    hit = _PRM.get(id(s))
    if hit is None or hit[0] is not s:
        if len(_PRM) >= 64:
            _PRM.clear()
        v = np.array([0.0, 0.0, 0.0, 0.0, s.safety_radius_m, s.dcpa_threshold_m, s.tcpa_threshold_s,
                      s.horizon_s, s.max_speed_mps, colocated_m, float(s.profile == "paper"), s.abaft_beam_rad,
                      s.head_on_bearing_tol_rad, s.head_on_course_tol_rad, s.in_extremis_dcpa_m,
                      s.in_extremis_tcpa_s, s.in_extremis_range_m], dtype=float)
        hit = _PRM[id(s)] = (s, v)
    return hit[1].copy()


if _kernels.HAVE_NUMBA:     # numba present and not switched off (_kernels decides that once)
    from numba import njit

    # Every kernel ``_setup`` calls is defined in this file: numba's cache keys a compiled kernel on
    # its own source file only, so a callee in another file could change without the cached caller
    # seeing it (tests/decision/test_precompile.py checks that no kernel calls across files).
    @njit(cache=True, nogil=True)
    def _wrap_2pi(a):  # pragma: no cover - compiled
        """``frames.wrap_2pi`` (same arithmetic)."""
        a = a % (2.0 * math.pi)
        return 0.0 if a >= 2.0 * math.pi else a

    @njit(cache=True, nogil=True)
    def _classify(M, A, hint, prm, out):  # pragma: no cover - compiled
        """``colregs.classify`` compiled (same rules, same arithmetic; tested against it).

        ``M``: ``decide.ROWS`` matrix from ``_assess`` (rows 13 range, 15 relative bearing, 16 aspect,
        17 DCPA, 18 TCPA, 20 risk); ``A`` (T, 6) target inputs (column 2 course, 3 speed);
        ``hint`` int8 Rule 13(d) memory (``colregs.ENCOUNTERS`` codes, -1 none; size 0 = none);
        ``prm``: profile (0 colregs, 1 paper), abaft-beam angle, head-on bearing and course
        tolerances, in-extremis DCPA and TCPA, own course, own speed, in-extremis range (crossing from
        port only; 0 = none).
        ``out`` (4, T) int8:
        encounter, role, side sign, turn sign (codes of ``colregs``)."""
        two_pi = 2.0 * math.pi
        paper = prm[0] > 0.0
        beam, hb, hc, ext_d, ext_t, c0, v0, ext_r = prm[1], prm[2], prm[3], prm[4], prm[5], prm[6], prm[7], prm[8]
        deg = math.pi / 180.0
        has_hint = hint.size > 0
        for j in range(A.shape[0]):
            tc = A[j, 2]
            enc, role, side, turn = 0, 0, 0, 0
            if M[20, j] > 0.0:
                if paper:   # Fan et al. 2021 Fig 5 on the course difference
                    diff = _wrap_2pi(c0 - tc) / deg
                    same = diff <= 45.0 or diff >= 315.0
                    role = 1
                    if same and v0 > A[j, 3]:
                        enc, side, turn = 4, 1, -1
                    elif same:
                        enc = 5
                    elif diff >= 165.0 and diff <= 195.0:
                        enc, side, turn = 1, -1, 1
                    elif diff > 45.0 and diff < 165.0:
                        enc, side, turn = 2, -1, 1
                    elif diff > 195.0 and diff < 315.0:
                        enc, side, turn = 3, 1, -1
                else:       # COLREGS Rules 13-17
                    rb, asp = M[15, j], M[16, j]
                    overtaking = asp > beam and asp < two_pi - beam
                    overtaken = rb > beam and rb < two_pi - beam
                    if has_hint:   # Rule 13(d)
                        if hint[j] == 4:
                            overtaking, overtaken = True, False
                        elif hint[j] == 5:
                            overtaking, overtaken = False, True
                    if A[j, 3] < _NOT_UNDER_WAY_MPS:   # Rule 3(i): not under way, keep clear
                        enc, role = 6, 1
                    elif overtaking:
                        enc, role = 4, 1
                    elif overtaken:
                        enc, role = 5, 2
                    elif abs(_wrap_2pi(rb + math.pi) - math.pi) <= hb and \
                            abs(_wrap_2pi(tc - c0 - math.pi + math.pi) - math.pi) <= hc:
                        enc, role, side, turn = 1, 1, -1, 1
                    elif rb <= beam:
                        enc, role, side, turn = 2, 1, -1, 1
                    else:
                        enc, role = 3, 2
                    tcpa = M[18, j]
                    if role == 2 and M[17, j] < ext_d and tcpa >= 0.0 and (
                            tcpa <= ext_t or (enc == 3 and ext_r > 0.0 and M[13, j] <= ext_r)):
                        role = 3           # Rule 17(a)(ii)/(b)
                        if enc == 3:
                            turn = 1       # Rule 17(c)
            out[0, j] = enc
            out[1, j] = role
            out[2, j] = side
            out[3, j] = turn

    @njit(cache=True, nogil=True)
    def _assess(A, own, prm, out):  # pragma: no cover - compiled
        """Per-target geometry at the current velocities (same formulas as ``decide._assess_numpy``).

        ``A`` (T, 6): north, east, course, speed, length, beam; ``own``: north, east, course, speed;
        ``prm``: safety radius, DCPA gate, TCPA gate, horizon, max speed, co-located distance.
        ``out`` rows: see ``decide.ROWS``."""
        on, oe, c0, v0 = own[0], own[1], own[2], own[3]
        R, dthr, tthr, H, vmax, colo = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5]
        ux = v0 * math.sin(c0)
        uy = v0 * math.cos(c0)
        for j in range(A.shape[0]):
            tn, te, tc, ts, tl, tb = A[j, 0], A[j, 1], A[j, 2], A[j, 3], A[j, 4], A[j, 5]
            Lx = te - oe
            Ly = tn - on
            rng = math.hypot(Lx, Ly)
            if rng < colo:
                Lx = colo * math.sin(c0)
                Ly = colo * math.cos(c0)
            vx = ts * math.sin(tc)
            vy = ts * math.cos(tc)
            wx = ux - vx
            wy = uy - vy
            ww = wx * wx + wy * wy
            tcpa = (Lx * wx + Ly * wy) / ww if ww > 0.0 else 0.0
            dcpa = math.hypot(Lx - wx * tcpa, Ly - wy * tcpa)
            brg = _wrap_2pi(math.atan2(Lx, Ly))
            rb = _wrap_2pi(brg - c0)
            asp = _wrap_2pi(brg + math.pi - tc)
            beam = 0.16 * tl if (tb <= 0.0 and tl > 0.0) else tb
            a = beam / 2.0 + R
            b = tl / 2.0 + R
            al = _wrap_2pi(math.pi / 2.0 - tc)
            t = al - math.pi / 2.0
            ct = math.cos(t)
            st = math.sin(t)
            m00 = ct / a
            m01 = st / a
            m10 = -st / b
            m11 = ct / b
            q0x = -(m00 * Lx + m01 * Ly)
            q0y = -(m10 * Lx + m11 * Ly)
            q0n = math.hypot(q0x, q0y)
            inside = q0n <= 1.0
            qwx = m00 * wx + m01 * wy
            qwy = m10 * wx + m11 * wy
            qww = qwx * qwx + qwy * qwy
            qdot = q0x * qwx + q0y * qwy
            tt = -qdot / qww if qww > 0.0 else 0.0
            if tt < 0.0:
                tt = 0.0
            elif tt > H:
                tt = H
            dmin = math.hypot(q0x + qwx * tt, q0y + qwy * tt)
            cone = (qdot <= 0.0) if inside else (dmin < 1.0)
            risk = cone or (dcpa < dthr and tcpa >= 0.0 and tcpa <= tthr)
            reach = (vmax + ts) * H / min(a, b)
            out[0, j] = Lx
            out[1, j] = Ly
            out[2, j] = vx
            out[3, j] = vy
            out[4, j] = m00
            out[5, j] = m01
            out[6, j] = m10
            out[7, j] = m11
            out[8, j] = q0x
            out[9, j] = q0y
            out[10, j] = q0x * q0x + q0y * q0y
            out[11, j] = 1.0 if inside else 0.0
            out[12, j] = 0.0
            out[13, j] = rng
            out[14, j] = brg
            out[15, j] = rb
            out[16, j] = asp
            out[17, j] = dcpa
            out[18, j] = tcpa
            out[19, j] = 1.0 if cone else 0.0
            out[20, j] = 1.0 if risk else 0.0
            out[21, j] = 1.0 if q0n - reach <= 1.0 else 0.0
            out[22, j] = wx
            out[23, j] = wy
            out[24, j] = a
            out[25, j] = b

    @njit(cache=True, nogil=True)
    def _setup(A, prm, hint, M, C, X):  # pragma: no cover - compiled
        """``A`` (T, 6) the targets (north, east, course, speed, length, beam); ``prm`` see
        ``settings_params`` with own north, east, course, speed in 0-3.  Fills ``M`` (``problem.ROWS``,
        as ``assess``), ``C`` (4, T) int8 (as ``classify``) and ``X`` (``X_ROWS``).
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
        pc = np.empty(9)
        for k in range(6):
            pc[k] = prm[10 + k]
        pc[6], pc[7], pc[8] = c0, v0, prm[16]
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
    def _setup_flags(A, prm, hint, M, C, X, B):  # pragma: no cover - compiled
        """``_setup``, and ``B`` (3, T) bool: ``M[19] > 0.0`` (in the cone), ``M[20] > 0.0`` (risk),
        ``X[0] > 0.0`` (the in-extremis gate) - the masks ``Problem`` made of them with numpy (not
        filled with a bad input)."""
        bad = _setup(A, prm, hint, M, C, X)
        if bad >= 0:
            return bad
        for j in range(A.shape[0]):
            B[0, j] = M[19, j] > 0.0
            B[1, j] = M[20, j] > 0.0
            B[2, j] = X[0, j] > 0.0
        return -1

    @njit(cache=True, nogil=True)
    def _actors(risk, role, enc, act_role, stand_role, ext_role, e_ovtn, out):  # pragma: no cover - compiled
        """``Problem._finish``'s masks by role-code tables, as numpy's ``risk & table[role]``: ``out[0]``
        the actors (``act_role``: give-way, in extremis), ``out[1]`` the stand-on targets; returns
        (actors, stand-on targets, actors in extremis - ``ext_role`` - overtaking the own ship:
        ``enc == e_ovtn``)."""
        n_act = n_stand = n_ovt = 0
        for j in range(risk.shape[0]):
            r = role[j]
            a = risk[j] and act_role[r]
            st = risk[j] and stand_role[r]
            out[0, j] = a
            out[1, j] = st
            if a:
                n_act += 1
                if ext_role[r] and enc[j] == e_ovtn:
                    n_ovt += 1
            if st:
                n_stand += 1
        return n_act, n_stand, n_ovt

    @njit(cache=True, nogil=True)
    def _clear(M, X, side, role, prm, under_way, out):  # pragma: no cover - compiled
        """``memory.past_and_clear`` (``postponed=True``) per target of the problem, for the passing
        sides ``side`` and roles ``role`` (int8 codes; passing clear on the agreed side only for the
        give-way role ``prm[2]``): ``M`` the matrix (rows 13 range, 17 DCPA, 18 TCPA, 19 in the cone),
        ``X`` ``setup``'s rows (1 offset to starboard at the CPA, 2 relative speed); ``prm``: the
        widened gate, the TCPA gate, the give-way code, the far gate (``FAR_CLEAR_GATES`` x ``wide``);
        ``under_way`` bool per target (passing far off: a role other than give-way, under way).  ``out`` bool."""
        wide, tthr, give, far = prm[0], prm[1], prm[2], prm[3]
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
                far_off = tcpa >= 0.0 and dcpa >= far and role[j] != give and under_way[j]
                out[j] = passed or passing or far_off or tcpa > tthr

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

    @njit(cache=True, nogil=True)
    def _solver_inputs(M, A, actor, side, risk, turn, enc, prm, side_out, clear_out, order):  # pragma: no cover - compiled
        """``Problem.arrays``' masks and ``Fitness``'s order of the constrained targets in one call (the
        same values as the numpy code: ~25 operations on arrays of a few targets).

        ``side_out`` (int8): the side each target's constraint requires - ``side`` for an actor, else
        0, and -1 (passing astern) for a vessel that is not a risk, crossing from starboard towards
        the own port side (``colregs.crossing_ahead_forbidden`` and ``crossing_to_port``) when
        ``prm[0] > 0`` (the colregs profile's Rule 15 bar); also written, as a float, to the matrix's
        side row (12).  ``clear_out``: ``M[21] > 0.0`` (the targets the exact model constrains).
        ``order[:k]``: those targets by ``hypot(q0x, q0y) - 1e6 * (side != 0)``, a stable sort (as
        ``Fitness``'s ``argsort(kind="stable")``).  ``prm``: the Rule 15 flag, the abaft-beam angle,
        the own course, ``colregs.CROSSING_TO_PORT_RAD``, the not-under-way speed, the colregs
        profile flag, the crossing stand-on encounter code.  ``M``: the matrix (rows 2-3 target
        velocity, 8-9 q0, 15 relative bearing, 16 aspect, 21 clear); ``A`` the targets (column 2
        course); ``turn``, ``enc`` the problem's int8 codes.  Returns (k, the number of vessels so
        barred, ``Problem.turn_min``, ``Problem.turn_max``: an actor's turn sign > 0 or, colregs, a
        crossing stand-on risk target / an actor's turn sign < 0)."""
        rule15, beam, c0, lo, hi, nuw = prm[0] > 0.0, prm[1], prm[2], prm[3], prm[4], prm[5]
        colregs, e_stand = prm[6] > 0.0, prm[7]
        two_pi = 2.0 * math.pi
        n = A.shape[0]
        n_cq = 0
        k = 0
        turn_min = turn_max = False
        keys = np.empty(n)
        for j in range(n):
            if actor[j]:
                turn_min = turn_min or turn[j] > 0
                turn_max = turn_max or turn[j] < 0
            if colregs and risk[j] and enc[j] == e_stand:
                turn_min = True
            sd = side[j] if actor[j] else np.int8(0)
            if rule15 and not risk[j]:
                rb, asp = M[15, j], M[16, j]
                overtaking = asp > beam and asp < two_pi - beam
                if rb <= beam and not overtaking and math.hypot(M[2, j], M[3, j]) >= nuw:
                    d = _wrap_2pi(A[j, 2] - c0)
                    if d > lo and d < hi:
                        sd = np.int8(-1)
                        n_cq += 1
            side_out[j] = sd
            M[12, j] = float(sd)
            c = M[21, j] > 0.0
            clear_out[j] = c
            if c:                                   # insertion into the sorted prefix (stable)
                q = math.hypot(M[8, j], M[9, j]) - 1e6 * (1.0 if sd != 0 else 0.0)
                i = k
                while i > 0 and keys[i - 1] > q:
                    keys[i] = keys[i - 1]
                    order[i] = order[i - 1]
                    i -= 1
                keys[i] = q
                order[i] = j
                k += 1
        return k, n_cq, turn_min, turn_max

    setup = _setup
    setup_flags = _setup_flags
    actors = _actors
    clear = _clear
    cpa_after = _cpa_after
    solver_inputs = _solver_inputs
    assess = _assess
    classify = _classify
