"""Resolving an encounter, not postponing it: the time until every remembered encounter is past and
clear if a manoeuvre is held (pure, vectorised).

A target on a near-parallel course at a similar speed (a converging vessel alongside, an overtaking
that barely gains) is not resolved by a course alteration alone: the own ship turns away, the range
stops closing, and at the mission course the target is still converging - so the encounter never
ends and the helm is never handed back.  ``time_to_clear`` propagates the relative motion for a
candidate manoeuvre held from now (both vessels at constant velocity) and asks, at each instant,
whether the encounter would then be past and clear *at the reference velocity* (the mission course:
what the own ship returns to), with ``memory.past_and_clear``'s rules (passed, or passing clear of
the widened gate on the agreed side, or too slow to matter).  ``decide`` uses it to prefer a
manoeuvre that ends the encounter within ``RESOLVE_S``: usually opening the range with speed (let a
vessel on the own port side pass ahead, or draw ahead of one), as a seaman would.
"""

from __future__ import annotations

import math

import numpy as np

from . import _resolve_kernel as _rk
from . import colregs as _col
from . import memory as _mem
from .frames import velocity_xy

__all__ = ["time_to_clear", "RESOLVE_S", "STEP_S"]

#: a manoeuvre should end its encounters within this time (s)
RESOLVE_S = 150.0
#: the propagation step and span (s)
STEP_S = 5.0
SPAN_S = 600.0


def time_to_clear(p, X: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Per candidate row ``(dv, dc)`` of ``X`` (relative to ``p``'s reference velocity): the first time
    (s, on a ``STEP_S`` grid up to ``SPAN_S``; ``inf`` beyond) at which every target in ``idx`` would be
    past and clear at the reference velocity if the candidate were held from now.  Compiled
    (``_resolve_kernel``, the same answer) when numba is there, else ``_time_to_clear_numpy``."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    if idx.size == 0:
        return np.zeros(X.shape[0])
    if _rk.ttc is None:
        return _time_to_clear_numpy(p, X, idx)
    s = p.settings
    mx, my = p.velocity                                     # velocity_xy(p.c0, p.v0), made once per problem
    ux, uy = velocity_xy(p.c0 + X[:, 1], np.maximum(0.0, p.v0 + X[:, 0]))
    prm = np.array([s.dcpa_threshold_m * (1.0 + s.clear_margin_frac), math.cos(p.c0), math.sin(p.c0), mx, my,
                    _col.R_GIVE])
    out = np.empty(X.shape[0])
    # the target table (Lx, Ly, vx, vy: the matrix's rows 0-3, as p.arrays) is built in the kernel
    _rk.ttc_of(np.ascontiguousarray(ux, dtype=float), np.ascontiguousarray(uy, dtype=float), p.matrix,
               np.ascontiguousarray(idx, dtype=np.intp), p.side, p.role, _T, prm, out)
    return out


_T = np.arange(0.0, SPAN_S + 1e-9, STEP_S)


def _time_to_clear_numpy(p, X: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """The numpy reference of ``time_to_clear`` (``X`` 2-D, ``idx`` not empty)."""
    s = p.settings
    t = np.arange(0.0, SPAN_S + 1e-9, STEP_S)                      # (S,)
    A = p.arrays
    Lx, Ly, vx, vy = A.Lx[idx], A.Ly[idx], A.vx[idx], A.vy[idx]     # (T,)
    side = p.side[idx].astype(float)
    give = p.role[idx] == _col.R_GIVE
    mx, my = velocity_xy(p.c0, p.v0)                                # the reference velocity
    wmx, wmy = mx - vx, my - vy                                     # relative velocity at it (T,)
    w2 = wmx * wmx + wmy * wmy
    wn = np.sqrt(w2)
    cc, sc = math.cos(p.c0), math.sin(p.c0)
    ux, uy = velocity_xy(p.c0 + X[:, 1], np.maximum(0.0, p.v0 + X[:, 0]))   # (C,)
    # relative positions over time with the candidate held: L(t) = L + (v_t - u) t   (C, S, T)
    tt = t[None, :, None]
    px = Lx[None, None, :] + (vx[None, None, :] - ux[:, None, None]) * tt
    py = Ly[None, None, :] + (vy[None, None, :] - uy[:, None, None]) * tt
    # CPA at the reference velocity from there (geometry.relative_cpa, inlined)
    inv = np.where(w2 > 1e-12, 1.0 / np.where(w2 > 1e-12, w2, 1.0), 0.0)
    tcpa = (px * wmx + py * wmy) * inv
    dcpa = np.hypot(px - wmx * tcpa, py - wmy * tcpa)
    rng = np.hypot(px, py)
    tp = np.maximum(tcpa, 0.0)
    stb = (px - wmx * tp) * cc - (py - wmy * tp) * sc
    ok = _mem.past_and_clear(np.zeros(rng.shape, dtype=bool), dcpa, tcpa, rng, np.broadcast_to(wn, rng.shape), stb,
                             np.broadcast_to(side, rng.shape), s, postponed=False,
                             passing=np.broadcast_to(give, rng.shape))
    allok = np.all(ok, axis=2)                                      # (C, S)
    first = np.argmax(allok, axis=1)
    return np.where(allok.any(axis=1), t[first], math.inf)
