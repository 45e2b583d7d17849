"""Global-best particle swarm (Kennedy & Eberhart; Shi & Eberhart inertia) for ``optimize.minimize``
(``method="pso"``, the paper's comparison method of section 6.1; split from optimize.py)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ._opt_common import BLOCK_FLOATS, _clip, _Evaluator, _finish, OptimizeResult

__all__: list[str] = []


def _run_pso(ev: _Evaluator, X: np.ndarray, lo: np.ndarray, hi: np.ndarray, T: int,
             gen: np.random.Generator, callback, o: dict[str, Any]) -> OptimizeResult:
    """Global-best PSO: ``v = w v + c1 r1 (p - x) + c2 r2 (g - x)``, ``|v| <= vmax``,
    ``x = clip(x + v)``; w falls linearly from w_start to w_end over T iterations (paper 6.1, [43])."""
    n, d = X.shape
    c1, c2 = o["c1"], o["c2"]
    vmax = o["vmax_frac"] * (hi - lo)
    V = gen.uniform(-1.0, 1.0, (n, d)) * vmax
    f = ev(X)
    P = X.copy()
    fP = f.copy()
    ig = int(np.argmin(fP))
    ws = o["w_start"] - (o["w_start"] - o["w_end"]) * (np.arange(T) / max(T - 1, 1))
    block = max(1, min(T, BLOCK_FLOATS // max(2 * n * d, 1)))
    hist: list[float] = []
    stopped = False
    t0 = 0
    while t0 < T and not stopped:
        B = min(block, T - t0)
        R1 = gen.random((B, n, d)) * c1
        R2 = gen.random((B, n, d)) * c2
        for b in range(B):
            V *= ws[t0 + b]
            V += R1[b] * (P - X)
            V += R2[b] * (P[ig] - X)
            _clip(V, -vmax, vmax)
            X += V
            _clip(X, lo, hi)
            f = ev(X)
            better = f < fP
            np.copyto(P, X, where=better[:, None])
            np.copyto(fP, f, where=better)
            ig = int(np.argmin(fP))
            fb = fP[ig]
            hist.append(float(fb))
            if callback is not None and callback(P[ig].copy(), float(fb), len(hist)):
                stopped = True
                break
        t0 += B
    return _finish("pso", ev, P[ig], fP[ig], hist, stopped)
