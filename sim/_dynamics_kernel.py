"""The plant's RK4 step compiled (numba): :func:`sim.dynamics.rk4_step`'s arithmetic, bit for bit.

``rk4_step`` is the plant's hottest call (one per 20 Hz step); in Python its ~150 float operations
cost ~8 us, compiled ~2 us including the dispatch.  ``rk4(...)`` is ``dynamics.rk4_step_py``
(Fan et al. 2021, Eq 25 with quadratic damping, classic RK4 with the input held, the current's
``h V_c`` on the position, the heading wrapped to [0, 2 pi), the yaw-rate clamp) written with the
same expressions in the same order: no fastmath (no reassociation, no fused multiply-adds),
``math.cos`` / ``math.sin`` the C library's as Python's, ``%`` numba's Python-semantics float
modulo, ``abs`` and the clamp's compares IEEE's.  ``tests/sim/test_sim_dynamics_kernel.py`` checks
every output against the Python version with ``==`` on random states, steps and inputs (NaN and
infinities included, compared by bit pattern).

``USV_COLAV_NO_NUMBA=1`` (or no numba) leaves ``rk4`` as None: ``rk4_step`` then runs the Python
version.  (This module is the plant's own: ``sim`` does not import ``service``.)
"""

from __future__ import annotations

import math
import os

import numpy as np

__all__ = ["rk4", "params"]

rk4 = None

#: the vessel parameters as ``rk4``'s array, by parameters object (frozen: the values cannot change; the
#: object is kept so that its id is not reused while it is in the table)
_PRM: dict[int, tuple] = {}


def params(p) -> np.ndarray:
    """``rk4``'s parameter array for a ``VesselParams``: m11, m22, m33, d11, d11q, d22, d22q, d33,
    d33q, yaw_rate_max (read-only: shared by every call with that object)."""
    hit = _PRM.get(id(p))
    if hit is None or hit[0] is not p:
        if len(_PRM) >= 64:
            _PRM.clear()
        v = np.array([p.m11_kg, p.m22_kg, p.m33_kgm2, p.d11_ns_per_m, p.d11q_ns2_per_m2, p.d22_ns_per_m,
                      p.d22q_ns2_per_m2, p.d33_nms, p.d33q_nms2, p.yaw_rate_max_rps], dtype=float)
        hit = _PRM[id(p)] = (p, v)
    return hit[1]


if os.environ.get("USV_COLAV_NO_NUMBA", "") not in ("1", "true", "yes"):
    try:
        from numba import njit
    except ImportError:  # pragma: no cover - numba is optional
        njit = None
    if njit is not None:
        @njit(cache=True, nogil=True, inline="always")
        def _stage(ps, u, v, r, tau_u, tau_v, tau_r, prm):  # pragma: no cover - compiled
            """Eq 25 at one RK4 stage: the position rates (rows 1-2) at heading ``ps`` and the
            surge, sway and yaw accelerations (rows 4-6), in ``rk4_step_py``'s expressions and order."""
            m11, m22, m33 = prm[0], prm[1], prm[2]
            c, sn = math.cos(ps), math.sin(ps)
            ku = (m22 * v * r - (prm[3] + prm[4] * abs(u)) * u + tau_u) / m11
            kv = (-m11 * u * r - (prm[5] + prm[6] * abs(v)) * v + tau_v) / m22
            kr = ((m11 - m22) * u * v - (prm[7] + prm[8] * abs(r)) * r + tau_r) / m33
            return u * c - v * sn, u * sn + v * c, ku, kv, kr

        @njit(cache=True, nogil=True)
        def _rk4(x0, y0, p0, u0, v0, r0, cur_n_mps, cur_e_mps, tau_u, tau_r, h, tau_v,
                 prm):  # pragma: no cover - compiled
            """One RK4 step of Eq 25 from (north, east, heading, u, v, r); returns the new six."""
            h2 = 0.5 * h
            k1x, k1y, k1u, k1v, k1r = _stage(p0, u0, v0, r0, tau_u, tau_v, tau_r, prm)
            # k2 at the midpoint along k1, k3 at the midpoint along k2, k4 at the end along k3
            k2p = r = r0 + h2 * k1r
            k2x, k2y, k2u, k2v, k2r = _stage(p0 + h2 * r0, u0 + h2 * k1u, v0 + h2 * k1v, r, tau_u, tau_v, tau_r, prm)
            k3p = r = r0 + h2 * k2r
            k3x, k3y, k3u, k3v, k3r = _stage(p0 + h2 * k2p, u0 + h2 * k2u, v0 + h2 * k2v, r, tau_u, tau_v, tau_r,
                                             prm)
            k4p = r = r0 + h * k3r
            k4x, k4y, k4u, k4v, k4r = _stage(p0 + h * k3p, u0 + h * k3u, v0 + h * k3v, r, tau_u, tau_v, tau_r, prm)
            h6 = h / 6.0
            north = x0 + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x) + h * cur_n_mps
            east = y0 + h6 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y) + h * cur_e_mps
            heading = (p0 + h6 * (r0 + 2.0 * k2p + 2.0 * k3p + k4p)) % (2.0 * math.pi)
            u1 = u0 + h6 * (k1u + 2.0 * k2u + 2.0 * k3u + k4u)
            v1 = v0 + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            r1 = r0 + h6 * (k1r + 2.0 * k2r + 2.0 * k3r + k4r)
            rmax = prm[9]
            return north, east, heading, u1, v1, (rmax if r1 > rmax else (-rmax if r1 < -rmax else r1))

        rk4 = _rk4
