"""What every optimizer of ``optimize.minimize`` shares: the result object, the counted objective,
clipping to the box and the end of a run (split from optimize.py)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

__all__ = ["OptimizeResult", "BLOCK_FLOATS"]

BLOCK_FLOATS = 1 << 17  # pre-draw random numbers in blocks of about this many floats


@dataclass(frozen=True)
class OptimizeResult:
    """Result of :func:`minimize` (shape of ``scipy.optimize.OptimizeResult``, but frozen).

    ``x`` best point (d,), ``fun`` its value, ``nfev`` points evaluated (rows passed to ``fun``),
    ``nit`` iterations done, ``history`` best value after each iteration (nit,), ``method``,
    ``success`` (a finite best value was found), ``message``.
    """

    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    history: np.ndarray = field(repr=False)
    method: str
    success: bool
    message: str


class _Evaluator:
    """Calls the vectorised objective, checks the shape, maps NaN to +inf, counts nfev."""

    __slots__ = ("fun", "nfev")

    def __init__(self, fun: Callable[[np.ndarray], np.ndarray]):
        self.fun = fun
        self.nfev = 0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        n = x.shape[0]
        f = self.fun(x)
        if type(f) is not np.ndarray or f.dtype != np.float64:
            f = np.asarray(f, dtype=np.float64)
        if f.shape != (n,):
            if f.size != n:
                raise ValueError(f"fun must map an (n, d) array to shape (n,); got {f.shape} for n={n}")
            f = f.reshape(n)
        if f.base is not None:  # a view (maybe of x, which we update in place): own the values
            f = f.copy()
        self.nfev += n
        nan = np.isnan(f)
        if nan.any():  # NaN -> +inf so that a NaN is never selected by greedy comparisons
            f = np.where(nan, np.inf, f)
        return f


def _clip(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Keep positions inside the box by clipping (in place; cheaper than ``np.clip``)."""
    np.maximum(x, lo, out=x)
    return np.minimum(x, hi, out=x)


def _finish(method: str, ev: _Evaluator, x: np.ndarray, fx: float, hist: list[float],
            stopped: bool) -> OptimizeResult:
    success = bool(np.isfinite(fx))
    if not success:
        msg = "no finite objective value found"
    elif stopped:
        msg = "stopped by callback"
    else:
        msg = "maximum number of iterations reached"
    return OptimizeResult(x=np.array(x, dtype=float), fun=float(fx), nfev=int(ev.nfev), nit=len(hist),
                          history=np.asarray(hist, dtype=float), method=method, success=success,
                          message=msg)
