"""Benchmark test functions of Fan et al. 2021, Table 1 (vectorised, pure numpy).

Every function maps an ``(n, d)`` float array (``n`` points of dimension ``d``) to an ``(n,)``
array, so an optimizer evaluates a whole population in one call.  A 1-D input of shape ``(d,)``
is accepted too and gives a 0-d result.  All four have their global minimum 0 at the origin.

Search ranges (Table 1, per dimension): Sphere [-5.12, 5.12], Ackley [-32, 32],
Griewank [-600, 600], Schaffer F6 [-10, 10].

Ackley: the paper prints ``exp(sum cos(2*pi*x_i/D))``.  Read literally that has no zero at the
origin (``e - e**D`` for D = 2), so it is a misprint.  :func:`ackley` implements the STANDARD form
``-20 exp(-0.2 sqrt(mean x_i^2)) - exp(mean cos(2 pi x_i)) + 20 + e`` by default
(``variant="standard"``); ``variant="paper"`` keeps the printed ``cos(2*pi*x_i/D)`` inside the
cosine but with the standard ``1/D`` mean of the cosines so the optimum stays 0 at the origin.
The benchmark (``bench/bench_table2.py``) uses the standard form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = [
    "sphere",
    "ackley",
    "ackley_paper",
    "griewank",
    "schaffer_f6",
    "TestFunction",
    "TEST_FUNCTIONS",
    "get",
]


def _as2d(x: np.ndarray) -> tuple[np.ndarray, bool]:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        return a[None, :], True
    if a.ndim != 2:
        raise ValueError(f"expected an (n, d) or (d,) array, got shape {a.shape}")
    return a, False


def _out(v: np.ndarray, squeeze: bool) -> np.ndarray:
    return v[0] if squeeze else v


def sphere(x: np.ndarray) -> np.ndarray:
    """Sphere, Table 1 f1: ``sum_i x_i^2``; range [-5.12, 5.12]; minimum 0 at 0."""
    a, sq = _as2d(x)
    return _out(np.einsum("ij,ij->i", a, a), sq)


def ackley(x: np.ndarray, variant: str = "standard") -> np.ndarray:
    """Ackley, Table 1 f2; range [-32, 32]; minimum 0 at 0.

    ``variant="standard"`` (default): ``-20 exp(-0.2 sqrt(sum x_i^2 / D))
    - exp(sum cos(2 pi x_i) / D) + 20 + e``.
    ``variant="paper"``: as printed in Table 1, ``cos(2 pi x_i / D)`` inside the cosine (with the
    sum of cosines divided by D, without which the printed formula has no zero; see module doc).
    """
    a, sq = _as2d(x)
    d = a.shape[1]
    if variant == "standard":
        c = np.cos((2.0 * math.pi) * a)
    elif variant == "paper":
        c = np.cos((2.0 * math.pi / d) * a)
    else:
        raise ValueError(f"ackley variant must be 'standard' or 'paper', got {variant!r}")
    r = np.sqrt(np.einsum("ij,ij->i", a, a) / d)
    v = -20.0 * np.exp(-0.2 * r) - np.exp(c.sum(axis=1) / d) + 20.0 + math.e
    return _out(v, sq)


def ackley_paper(x: np.ndarray) -> np.ndarray:
    """Ackley with the paper's printed ``cos(2 pi x_i / D)`` (see :func:`ackley`)."""
    return ackley(x, variant="paper")


def griewank(x: np.ndarray) -> np.ndarray:
    """Griewank, Table 1 f3: ``sum x_i^2 / 4000 - prod cos(x_i / sqrt(i)) + 1`` (i from 1);
    range [-600, 600]; minimum 0 at 0."""
    a, sq = _as2d(x)
    i = np.sqrt(np.arange(1, a.shape[1] + 1, dtype=float))
    v = np.einsum("ij,ij->i", a, a) / 4000.0 - np.prod(np.cos(a / i), axis=1) + 1.0
    return _out(v, sq)


def schaffer_f6(x: np.ndarray) -> np.ndarray:
    """Schaffer F6, Table 1 f4: ``0.5 + (sin^2 sqrt(r2) - 0.5) / (1 + 0.001 r2)^2`` with
    ``r2 = x_1^2 + x_2^2`` (for D != 2 the sum of all squares); range [-10, 10]; minimum 0 at 0."""
    a, sq = _as2d(x)
    r2 = np.einsum("ij,ij->i", a, a)
    s = np.sin(np.sqrt(r2))
    den = 1.0 + 0.001 * r2
    v = 0.5 + (s * s - 0.5) / (den * den)
    return _out(v, sq)


@dataclass(frozen=True)
class TestFunction:
    """A Table 1 entry: the function, its per-dimension search range and its optimum."""

    name: str
    fun: Callable[[np.ndarray], np.ndarray]
    low: float
    high: float
    optimum_value: float = 0.0

    __test__ = False  # not a pytest test class

    def bounds(self, d: int = 2) -> list[tuple[float, float]]:
        """Table 1 search scope repeated over ``d`` dimensions."""
        return [(self.low, self.high)] * d

    def optimum_x(self, d: int = 2) -> np.ndarray:
        return np.zeros(d)


TEST_FUNCTIONS: dict[str, TestFunction] = {
    "sphere": TestFunction("Sphere", sphere, -5.12, 5.12),
    "ackley": TestFunction("Ackley", ackley, -32.0, 32.0),
    "griewank": TestFunction("Griewank", griewank, -600.0, 600.0),
    "schaffer": TestFunction("Schaffer F6", schaffer_f6, -10.0, 10.0),
}


def get(name: str) -> TestFunction:
    """Look up a Table 1 function by key (``sphere``, ``ackley``, ``griewank``, ``schaffer``)."""
    try:
        return TEST_FUNCTIONS[name.lower()]
    except KeyError:
        raise ValueError(f"unknown test function {name!r}; known: {sorted(TEST_FUNCTIONS)}") from None
