"""Population optimizers with a scipy-like entry point: ICS, CS and PSO.

``minimize(fun, bounds, method="ics" | "cs" | "pso", ...)`` minimises a vectorised objective
``fun: (n, d) -> (n,)`` inside box ``bounds``.  Pure numpy, no I/O; every random number comes from
one ``numpy.random.Generator`` so a seed gives a bit-identical result.  When ``fun`` is the decision
core's compiled fitness, CS/ICS run their iterations compiled with the same numbers and results
(``_cuckoo._compiled_objective``); an int seed's numbers for a one-block run are drawn once per
shape (``_cuckoo._DRAWS``).  This module is the entry point (options, bounds, seeding, the initial
population); the methods' loops are ``_cuckoo`` (CS, ICS) and ``_pso``, and what they share
(result, counted objective, clipping) is ``_opt_common``.

Methods (Fan et al. 2021, Applied Sciences 11, 9741, sections 4.1-4.2):

* ``"cs"`` standard cuckoo search (Yang & Deb 2009; paper Eqs 18-19), as in Yang's reference
  code: Lévy step ``x + alpha * L * (x - x_best) * n`` with ``L`` drawn by Mantegna's algorithm and
  ``n ~ N(0, 1)``, greedy replacement; then discovery: every component is discovered with
  probability ``pa`` and moved by the biased random walk of Eq 19, greedy replacement.
* ``"ics"`` improved cuckoo search (paper section 4.2.3, steps 1-5): the Lévy step of Eq 18 with
  the adaptive step size ``alpha_c(t)`` of Eq 20, greedy selection; Pa discovery with Eq 19,
  greedy selection; DE/rand/1 mutation (Eq 21, r1 != r2 != r3 != i) with binomial crossover
  (Eq 22, j_rand), greedy selection.
* ``"pso"`` global-best particle swarm (Kennedy & Eberhart; Shi & Eberhart inertia), c1 = c2 = 2,
  inertia 0.9 -> 0.4 linearly, velocity clamped to ``vmax_frac * (high - low)``.

Choices where the paper is ambiguous (also in ``docs/optimizers.md``):

* Eq 18 is used literally for ICS, ``x + alpha_c * L (.) (x - x_best)`` (entrywise product, no
  extra normal factor): a Lévy draw near -1 moves a nest onto the best one, draws in (-1, 0)
  sample the box between the nest and the best, the heavy tail explores.  The step is relative
  to the distance to the best, so it keeps contracting down to machine precision.  CS keeps
  Yang's extra ``N(0, 1)`` factor (``levy_normal=True``); both methods accept ``levy_normal``.
* Eq 20: ``alpha_c = (alpha_max - alpha_min) / (1 + exp(3 gamma t/T - gamma)) + alpha_min`` with
  ``t`` = 1..T the current iteration.  ``gamma > 0`` makes alpha_c decrease (from near alpha_max
  to near alpha_min, half-way at t = T/3); larger gamma = sharper drop.  Non-positive gamma is
  rejected.  Defaults ``alpha_max=2, alpha_min=0.3, gamma=3`` (tuned on the Table 2 protocol).
* Eq 19 prints ``x_i + r (x_i - x_k)`` but names two random nests x_j, x_k; we use Yang's
  ``x_i + r (x_j - x_k)`` with j, k two independent random permutations of the population and
  ``r ~ U[0, 1)`` per component.  Which nests are discovered (option ``discovery``):
  ``"component"`` (default) each component with probability ``pa`` (Yang's code moves a
  component with probability 1 - pa; we follow the paper's wording), ``"nest"`` whole nests
  with probability ``pa``, ``"worst"`` the ceil(pa N) worst nests are abandoned and rebuilt by
  Eq 19 without comparison (Yang & Deb 2009's text).  Otherwise step 3 is greedy, as in Yang's
  code (the paper is silent; unconditional replacement of random nests destroys convergence).
* Greedy selection after every other step, so the best point is never lost and ``history`` is
  non-increasing; a point seeded through ``x0`` survives unless something better is found.
* Bounds: every trial position is clipped to the box; PSO clips positions and clamps
  velocities (no reflection).
* In steps 2-3 only points that differ from their parent are evaluated (the best nest's Lévy
  step is zero, undiscovered nests do not move); ``nfev`` counts exactly the rows passed to
  ``fun``.
* NaN objective values are treated as +inf (never selected).

Improvements beyond the paper (ICS only, labelled ``ext_*``; ``ext_local=0, ext_restart=0,
ext_mid=0`` gives the paper-only algorithm):

* ``ext_local`` (default 1): that many Gaussian probes per iteration around the best nest, with a
  scale (fraction of the box width) adapted by the 1/5th success rule (x2 when a probe beats the
  best, x2^-1/4 otherwise); each probe replaces one of the worst nests if it is better than it.
  It lets the population follow a best nest that found a narrow basin alone.
* ``ext_restart`` (default 30): after that many iterations without a relative improvement of
  the best by more than ``ext_restart_rtol``, every nest but the best is redrawn uniformly in
  the bounds.  This gets a population that collapsed into a local basin out of it.
* ``ext_mid`` (default 0.5): ``round(ext_mid * N)`` (at most N - 1) midpoints ``(x_a + x_b) / 2``
  of random pairs of distinct nests per iteration (arithmetic crossover, as in real-coded GAs),
  evaluated in the same call as the ``ext_local`` probes; the best candidates replace the worst
  nests, each only if better.  The midpoint of two nests on opposite sides of a ring of local
  minima lies inside the ring (Schaffer F6), and of two nests on either side of a valley lies
  near its floor, which no relative Lévy or DE step produces often.
"""

from __future__ import annotations

import math
import threading
from typing import Any, Callable, Sequence

import numpy as np

from ._cuckoo import _DRAWS, _DRAWS_MAX, _draws_key, _run_cuckoo, ics_step_size, levy_mantegna, mutation_indices
from ._opt_common import OptimizeResult, _clip, _Evaluator
from ._pso import _run_pso

__all__ = ["minimize", "OptimizeResult", "METHODS", "DEFAULTS", "mutation_indices", "levy_mantegna",
           "ics_step_size"]

METHODS = ("ics", "cs", "pso")

#: Default options of each method (see module docstring and docs/optimizers.md).
DEFAULTS: dict[str, dict[str, Any]] = {
    "ics": {
        "pa": 0.25,          # discovery probability (paper 4.4, [34])
        "K": 0.55,           # DE scaling factor, Eq 21 (paper 6.1)
        "pcr": 0.2,          # crossover probability, Eq 22 (paper 6.1)
        "alpha_max": 2.0,    # Eq 20 (ours)
        "alpha_min": 0.3,    # Eq 20 (ours)
        "gamma": 3.0,        # Eq 20 decreasing rate (ours)
        "beta": 1.5,         # Lévy index (Mantegna)
        "levy_normal": False,
        "discovery": "component",
        "ext_local": 1,      # NOT in the paper, see module docstring
        "ext_restart": 30,   # NOT in the paper, see module docstring
        "ext_restart_rtol": 1e-10,
        "ext_mid": 0.5,      # NOT in the paper (fraction of N), see module docstring
    },
    "cs": {
        "pa": 0.25,
        "alpha": 0.01,       # fixed step-size factor, Eq 18 (Yang & Deb's code)
        "beta": 1.5,
        "levy_normal": True,
        "discovery": "component",
    },
    "pso": {
        "c1": 2.0,
        "c2": 2.0,
        "w_start": 0.9,
        "w_end": 0.4,
        "vmax_frac": 0.2,    # |v_j| <= vmax_frac * (high_j - low_j)
    },
}


_SEEDED = threading.local()


def _as_generator(rng: int | np.random.Generator | None, cached: bool = True) -> np.random.Generator:
    """The Generator to draw from: ``rng`` itself, a fresh ``default_rng()`` for None, or for an
    int seed a generator in the state ``default_rng(seed)`` starts in (one per seed and thread,
    reset to that state: the same numbers as a new ``default_rng(seed)`` without building its
    SeedSequence, ~10x cheaper -- decide() passes the same seed every cycle).  ``cached=False``
    (a minimize() called from inside another one's objective or callback) builds a new one."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None:
        return np.random.default_rng()
    if isinstance(rng, (int, np.integer)):
        if not cached:
            return np.random.default_rng(rng)
        cache = getattr(_SEEDED, "gens", None)
        if cache is None:
            cache = _SEEDED.gens = {}
        key = int(rng)
        hit = cache.get(key)
        if hit is None:
            if len(cache) >= 32:
                cache.clear()
            gen = np.random.default_rng(key)
            hit = cache[key] = (gen, gen.bit_generator.state)
        hit[0].bit_generator.state = hit[1]
        return hit[0]
    raise ValueError(f"rng must be None, an int seed or a numpy.random.Generator, got {type(rng).__name__}")


def _check_bounds(bounds: Sequence[Sequence[float]]) -> tuple[np.ndarray, np.ndarray]:
    if type(bounds) is np.ndarray and bounds.dtype == np.float64 and bounds.ndim == 2 \
            and bounds.shape[1] == 2 and bounds.shape[0] >= 1:
        # fast path (decide() passes a float array every cycle): the same checks, fewer conversions
        lo, hi = bounds[:, 0].copy(), bounds[:, 1].copy()
        if all(math.isfinite(l) and math.isfinite(h) and h > l for l, h in bounds.tolist()):
            return lo, hi
    try:
        b = np.asarray(bounds, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"bounds must be a sequence of (low, high) pairs: {exc}") from None
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise ValueError(f"bounds must be a non-empty sequence of (low, high) pairs, got shape {b.shape}")
    lo, hi = b[:, 0].copy(), b[:, 1].copy()
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("bounds must be finite")
    if np.any(hi <= lo):
        bad = np.flatnonzero(hi <= lo).tolist()
        raise ValueError(f"bounds need low < high in every dimension; violated in dimensions {bad}")
    return lo, hi


_OPTIONS_CACHE: dict[tuple, dict[str, Any]] = {}


def _check_options(method: str, options: dict[str, Any]) -> dict[str, Any]:
    """Validated options (a fresh dict).  Validation is a pure function of ``(method, options)``, so
    results are memoised for hashable options: decide() calls minimize() every cycle with the same
    ones, and re-validating ~20 numbers was a measurable share of its small-budget call."""
    try:
        key = (method, tuple(sorted(options.items())))
        hit = _OPTIONS_CACHE.get(key)
    except TypeError:   # unhashable option values: validate every time
        key, hit = None, None
    if hit is not None:
        return dict(hit)
    o = _validate_options(method, options)
    if key is not None and len(_OPTIONS_CACHE) < 256:
        _OPTIONS_CACHE[key] = dict(o)
    return o


def _validate_options(method: str, options: dict[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(options) - set(DEFAULTS[method]))
    if unknown:
        raise ValueError(f"unknown option(s) {unknown} for method {method!r}; "
                         f"allowed: {sorted(DEFAULTS[method])}")
    o = {**DEFAULTS[method], **options}

    def num(name: str, lo: float, hi: float, lo_open: bool = False, hi_open: bool = False) -> None:
        v = o[name]
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(v)):
            raise ValueError(f"option {name!r} must be a finite number, got {v!r}")
        v = float(v)
        if (v < lo or (lo_open and v == lo)) or (v > hi or (hi_open and v == hi)):
            lb = "(" if lo_open else "["
            rb = ")" if hi_open else "]"
            raise ValueError(f"option {name!r} must be in {lb}{lo}, {hi}{rb}, got {v!r}")
        o[name] = v

    if method in ("ics", "cs"):
        num("pa", 0.0, 1.0)
        num("beta", 0.0, 2.0, lo_open=True, hi_open=True)
        o["levy_normal"] = bool(o["levy_normal"])
        if o["discovery"] not in ("component", "nest", "worst"):
            raise ValueError(f"option 'discovery' must be 'component', 'nest' or 'worst', got {o['discovery']!r}")
    if method == "cs":
        num("alpha", 0.0, math.inf, lo_open=True)
    if method == "ics":
        num("K", 0.0, 2.0, lo_open=True)
        num("pcr", 0.0, 1.0)
        num("alpha_max", 0.0, math.inf, lo_open=True)
        num("alpha_min", 0.0, math.inf, lo_open=True)
        num("gamma", 0.0, math.inf, lo_open=True)
        if o["alpha_min"] > o["alpha_max"]:
            raise ValueError(f"option 'alpha_min' ({o['alpha_min']}) must be <= 'alpha_max' ({o['alpha_max']})")
        e = o["ext_restart"]
        if isinstance(e, bool) or not isinstance(e, (int, np.integer)) or e < 0:
            raise ValueError(f"option 'ext_restart' must be an int >= 0 (0 = off), got {e!r}")
        o["ext_restart"] = int(e)
        num("ext_restart_rtol", 0.0, 1.0)
        e = o["ext_local"]
        if isinstance(e, bool) or not isinstance(e, (int, np.integer)) or e < 0:
            raise ValueError(f"option 'ext_local' must be an int >= 0 (0 = off), got {e!r}")
        o["ext_local"] = int(e)
        num("ext_mid", 0.0, 1.0)
    if method == "pso":
        num("c1", 0.0, math.inf)
        num("c2", 0.0, math.inf)
        num("w_start", 0.0, 2.0)
        num("w_end", 0.0, 2.0)
        num("vmax_frac", 0.0, math.inf, lo_open=True)
    return o


def _init_population(U0: np.ndarray, lo: np.ndarray, hi: np.ndarray, n: int,
                     x0: np.ndarray | None) -> np.ndarray:
    """Uniform initial population ``lo + (hi - lo) U0`` (``U0`` (n, d) in [0, 1)), ``x0`` rows first."""
    d = lo.size
    X = lo + (hi - lo) * U0
    if x0 is not None:
        s = np.asarray(x0, dtype=float)
        if s.ndim == 1:
            s = s[None, :]
        if s.ndim != 2 or s.shape[1] != d:
            raise ValueError(f"x0 must have shape (m, {d}) (or ({d},)), got {np.shape(x0)}")
        if s.shape[0] > n:
            raise ValueError(f"x0 has {s.shape[0]} points, more than the population ({n})")
        if not np.isfinite(s).all():
            raise ValueError("x0 must be finite")
        X[: s.shape[0]] = s
        _clip(X[: s.shape[0]], lo, hi)
    return X


# --------------------------------------------------------------------------- entry point


def minimize(fun: Callable[[np.ndarray], np.ndarray], bounds: Sequence[Sequence[float]], *,
             method: str = "ics", population: int = 30, iterations: int = 100,
             rng: int | np.random.Generator | None = None,
             callback: Callable[[np.ndarray, float, int], bool | None] | None = None,
             x0: np.ndarray | None = None, **options: Any) -> OptimizeResult:
    """Minimise ``fun`` over the box ``bounds`` with ICS (default), CS or PSO.

    Parameters
    ----------
    fun : callable ``(n, d) float array -> (n,)``; called once per population evaluation.
    bounds : sequence of ``(low, high)`` pairs, one per dimension, ``low < high``, finite.
    method : ``"ics"`` (paper 4.2), ``"cs"`` (paper 4.1, Yang & Deb) or ``"pso"``.
    population : number of nests / particles N (ICS needs >= 4, CS >= 2, PSO >= 1).
    iterations : number of iterations T (also the horizon of Eq 20 and of PSO's inertia).
    rng : int seed or ``numpy.random.Generator`` (None: fresh ``default_rng()``).
    callback : ``callback(xk, fk, nit)`` after every iteration with the best point so far;
        returning True stops early.
    x0 : optional ``(m, d)`` points (m <= N) put into the initial population (clipped to bounds).
    **options : per method, see ``DEFAULTS``:
        ICS ``pa, K, pcr, alpha_max, alpha_min, gamma, beta, levy_normal, discovery, ext_local,
        ext_restart, ext_restart_rtol, ext_mid``;
        CS ``pa, alpha, beta, levy_normal, discovery``; PSO ``c1, c2, w_start, w_end, vmax_frac``.

    Returns
    -------
    OptimizeResult
    """
    if not isinstance(method, str) or method.lower() not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    method = method.lower()
    if not callable(fun):
        raise ValueError("fun must be callable")
    lo, hi = _check_bounds(bounds)
    min_pop = {"ics": 4, "cs": 2, "pso": 1}[method]
    if isinstance(population, bool) or not isinstance(population, (int, np.integer)) or population < min_pop:
        raise ValueError(f"population must be an int >= {min_pop} for method {method!r}, got {population!r}")
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 0:
        raise ValueError(f"iterations must be an int >= 0, got {iterations!r}")
    if callback is not None and not callable(callback):
        raise ValueError("callback must be callable or None")
    opts = _check_options(method, options)
    if method == "ics" and opts["ext_local"] >= population:
        raise ValueError(f"option 'ext_local' ({opts['ext_local']}) must be < population ({population})")
    depth = getattr(_SEEDED, "depth", 0)   # > 0: called from inside a running minimize()
    gen = _as_generator(rng, cached=depth == 0)
    n, T = int(population), int(iterations)
    _SEEDED.depth = depth + 1
    try:
        key = _draws_key(rng, method, n, lo.size, T, opts)
        hit = _DRAWS.get(key) if key is not None else None
        if hit is not None:   # the numbers this seed gives for this shape: already drawn once
            U0, first, post_state = hit
            gen.bit_generator.state = post_state
        else:
            U0, first = gen.random((n, lo.size)), None
        X = _init_population(U0, lo, hi, n, x0)
        ev = _Evaluator(fun)
        if method == "pso":
            return _run_pso(ev, X, lo, hi, T, gen, callback, opts)
        store = None
        if key is not None and hit is None:
            def store(draws, key=key, U0=U0, gen=gen):
                if len(_DRAWS) >= _DRAWS_MAX:
                    _DRAWS.clear()
                _DRAWS[key] = (U0, draws, gen.bit_generator.state)
        return _run_cuckoo(method, ev, X, lo, hi, T, gen, callback, opts, first, store)
    finally:
        _SEEDED.depth = depth
