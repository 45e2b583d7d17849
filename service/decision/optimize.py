"""Population optimizers with a scipy-like entry point: ICS, CS and PSO.

``minimize(fun, bounds, method="ics" | "cs" | "pso", ...)`` minimises a vectorised objective
``fun: (n, d) -> (n,)`` inside box ``bounds``.  Pure numpy, no I/O; every random number comes from
one ``numpy.random.Generator`` so a seed gives a bit-identical result.  When ``fun`` is the decision
core's compiled fitness, CS/ICS run their iterations compiled with the same numbers and results
(``_compiled_objective``); an int seed's numbers for a one-block run are drawn once per shape
(``_DRAWS``).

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

import functools
import math
import threading
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from . import _kernels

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


# --------------------------------------------------------------------------- helpers


def levy_mantegna(rng: np.random.Generator, beta: float, size: tuple[int, ...]) -> np.ndarray:
    """Lévy-stable steps ``L ~ u / |v|^(1/beta)`` by Mantegna's algorithm (paper Eq 18, L(lambda)).

    ``u ~ N(0, sigma_u^2)``, ``v ~ N(0, 1)`` with
    ``sigma_u = [Gamma(1+beta) sin(pi beta/2) / (Gamma((1+beta)/2) beta 2^((beta-1)/2))]^(1/beta)``.
    """
    u = rng.standard_normal(size) * _mantegna_sigma(beta)
    v = rng.standard_normal(size)
    return u / np.abs(v) ** (1.0 / beta)


def _mantegna_sigma(beta: float) -> float:
    num = math.gamma(1.0 + beta) * math.sin(math.pi * beta / 2.0)
    den = math.gamma((1.0 + beta) / 2.0) * beta * 2.0 ** ((beta - 1.0) / 2.0)
    return (num / den) ** (1.0 / beta)


def ics_step_size(t: np.ndarray | int, T: int, alpha_max: float, alpha_min: float,
                  gamma: float) -> np.ndarray:
    """Adaptive Lévy step-size factor, paper Eq 20:
    ``alpha_c = (alpha_max - alpha_min) / (1 + exp(3 gamma t/T - gamma)) + alpha_min``."""
    t = np.asarray(t, dtype=float)
    return (alpha_max - alpha_min) / (1.0 + np.exp(3.0 * gamma * t / T - gamma)) + alpha_min


@functools.lru_cache(maxsize=64)
def _step_schedule(T: int, alpha_max: float, alpha_min: float, gamma: float) -> np.ndarray:
    """``ics_step_size`` for t = 1..T (cached, read-only: minimize() is called every decision cycle
    with the same T)."""
    a = ics_step_size(np.arange(1, T + 1), T, alpha_max, alpha_min, gamma)
    a.flags.writeable = False
    return a


def mutation_indices(rng: np.random.Generator, n: int, size: int | None = None) -> np.ndarray:
    """Indices (r1, r2, r3) for the DE mutation of Eq 21: for each target i in 0..n-1, three
    distinct indices, all different from i, uniformly over ordered triples.

    Returns shape (n, 3), or (size, n, 3) when ``size`` is given (one set per iteration).
    Needs n >= 4.
    """
    if n < 4:
        raise ValueError(f"DE mutation needs a population of at least 4, got {n}")
    m = 1 if size is None else int(size)
    keys = rng.random((m, n, n))
    keys.reshape(m, n * n)[:, ::n + 1] = 2.0  # the diagonal: never pick i itself (keys are in [0, 1))
    if n <= 32:   # small populations: one sort is cheaper than partition + sort of the three
        out = np.argsort(keys, axis=-1)[..., :3]
    else:
        part = np.argpartition(keys, 3, axis=-1)[..., :3]
        order = np.argsort(np.take_along_axis(keys, part, axis=-1), axis=-1)
        out = np.take_along_axis(part, order, axis=-1)
    return out[0] if size is None else out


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


def _greedy_all(X: np.ndarray, f: np.ndarray, Xn: np.ndarray, ev: _Evaluator) -> None:
    """Evaluate every row of ``Xn`` and keep the better ones in place (greedy selection,
    paper 4.2.3 steps 2 and 4)."""
    fn = ev(Xn)
    better = fn < f
    np.copyto(X, Xn, where=better[:, None])
    np.copyto(f, fn, where=better)


def _greedy_changed(X: np.ndarray, f: np.ndarray, Xn: np.ndarray, ev: _Evaluator) -> None:
    """Evaluate only the rows of ``Xn`` that differ from ``X`` and keep the better ones in place
    (greedy selection, paper 4.2.3 steps 2-3)."""
    changed = np.flatnonzero((Xn != X).any(axis=1))
    if changed.size == 0:
        return
    if changed.size == X.shape[0]:
        _greedy_all(X, f, Xn, ev)
        return
    sub = Xn[changed]
    fn = ev(sub)
    better = fn < f[changed]
    idx = changed[better]
    X[idx] = sub[better]
    f[idx] = fn[better]


def _replace_worst(X: np.ndarray, f: np.ndarray, P: np.ndarray, fp: np.ndarray) -> None:
    """The best of the candidates ``P`` (values ``fp``) replace the worst nests, best candidate
    into worst nest, each only if it is better than that nest (greedy; ext_* steps).  The worst
    nests are ``argsort(-f, stable)[:m]`` (ties: lowest index first), so the choice is defined
    exactly and the compiled loop (``_kernels.cuckoo_block``) makes the same one."""
    worst = np.argsort(-f, kind="stable")[:fp.size]
    order = np.argsort(fp, kind="stable")[:worst.size]
    take = fp[order] < f[worst]
    X[worst[take]] = P[order[take]]
    f[worst[take]] = fp[order[take]]


def _permutations(gen: np.random.Generator, ar: np.ndarray, B: int) -> np.ndarray:
    """(B, n): each row a random permutation of ``ar`` (``gen.permuted`` along rows, in place)."""
    P = np.empty((B, ar.size), dtype=ar.dtype)
    P[:] = ar
    return gen.permuted(P, axis=1, out=P)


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


_BLOCK_FLOATS = 1 << 17  # pre-draw random numbers in blocks of about this many floats


def _cuckoo_sizes(method: str, n: int, o: dict[str, Any]) -> tuple[int, int]:
    """(ext_local probes, ext_mid midpoints) per iteration."""
    if method != "ics":
        return 0, 0
    return o["ext_local"], min(n - 1, int(round(o["ext_mid"] * n)))  # ext_mid is a fraction of N


def _cuckoo_block(method: str, n: int, d: int, T: int, o: dict[str, Any]) -> int:
    """Iterations whose random numbers are drawn at once (about ``_BLOCK_FLOATS`` floats)."""
    n_loc, n_mid = _cuckoo_sizes(method, n, o)
    # floats drawn per iteration: levy u,v (+normal), discovery mask and r, perms, DE (keys n*n,
    # crossover mask, j_rand), ext_local probes, ext_mid pairs
    per_it = n * d * (4 + o["levy_normal"]) + 2 * n + (n * n + n * d + n if method == "ics" else 0) \
        + n_loc * d + 2 * n_mid
    return max(1, min(T, _BLOCK_FLOATS // max(per_it, 1)))


#: random numbers of a whole run for (int seed, method, N, d, T, options) when the run fits in one
#: block: a fresh ``default_rng(seed)`` gives exactly these every time (decide() calls minimize()
#: every cycle with the same seed and shape), so they are drawn once; the generator is then set to
#: the state after them (``ext_restart`` draws continue from there, as without the cache).  The arrays
#: are shared by every later call with the key: nothing may modify them in place (they stay writeable
#: because numba compiles read-only arrays as another type)
_DRAWS: dict[tuple, tuple] = {}
_DRAWS_MAX = 32


def _draws_key(rng, method: str, n: int, d: int, T: int, o: dict[str, Any]) -> tuple | None:
    if method == "pso" or T < 1 or isinstance(rng, (bool, np.bool_)) \
            or not isinstance(rng, (int, np.integer)) or T > _cuckoo_block(method, n, d, T, o):
        return None
    try:
        key = (int(rng), method, n, d, T, tuple(sorted(o.items())))
        hash(key)
    except TypeError:
        return None
    return key


def _draw_cuckoo(gen: np.random.Generator, method: str, B: int, t0: int, n: int, d: int, alphas: np.ndarray,
                 o: dict[str, Any]) -> tuple:
    """One block's random numbers, in a fixed order: Lévy steps (Mantegna, Eq 18, times alpha of
    Eq 20), the discovery walk factors (Eq 19, 0 where not discovered), two permutations, and for
    ICS the DE indices (Eq 21), crossover mask with j_rand (Eq 22), ext_local probes and ext_mid
    pairs.  Returns ``(L, walk_r, perm_j, perm_k, R, cross, probes, mid_a, mid_b)`` (None = unused)."""
    ics = method == "ics"
    pa, beta = o["pa"], o["beta"]
    n_loc, n_mid = _cuckoo_sizes(method, n, o)
    ar = np.arange(n)
    L = gen.standard_normal((B, n, d)) * _mantegna_sigma(beta)
    L /= np.abs(gen.standard_normal((B, n, d))) ** (1.0 / beta)        # Mantegna, Eq 18
    if o["levy_normal"]:
        L *= gen.standard_normal((B, n, d))
    L *= alphas[t0:t0 + B, None, None]
    walk_r = gen.random((B, n, d))
    if o["discovery"] != "worst":
        disc_u = gen.random((B, n, d) if o["discovery"] == "component" else (B, n, 1))
        np.multiply(walk_r, disc_u < pa, out=walk_r)                 # undiscovered: no move (r >= 0)
    perm_j = _permutations(gen, ar, B)
    perm_k = _permutations(gen, ar, B)
    R = cross = probes = mid_a = mid_b = None
    if ics:
        R = np.ascontiguousarray(mutation_indices(gen, n, size=B))  # Eq 21 indices (contiguous:
        #                                                             one compiled cuckoo_block type)
        cross = gen.random((B, n, d)) < o["pcr"]                    # Eq 22
        jr = gen.integers(0, d, size=(B, n))
        cross[np.arange(B)[:, None], ar[None, :], jr] = True        # j = j_rand
        probes = gen.standard_normal((B, n_loc, d)) if n_loc else None
        if n_mid:
            mid_a = gen.integers(0, n, size=(B, n_mid))
            mid_b = (mid_a + gen.integers(1, n, size=(B, n_mid))) % n   # b != a
    return L, walk_r, perm_j, perm_k, R, cross, probes, mid_a, mid_b


def _run_cuckoo(method: str, ev: _Evaluator, X: np.ndarray, lo: np.ndarray, hi: np.ndarray, T: int,
                gen: np.random.Generator, callback, o: dict[str, Any], first: tuple | None = None,
                store=None) -> OptimizeResult:
    """CS (Eqs 18-19) and ICS (Eqs 18-22, section 4.2.3) main loop.  ``first``: the first block's
    random numbers if already drawn (``_DRAWS``); ``store(draws)`` is called with them otherwise."""
    n, d = X.shape
    f = ev(X)
    ics = method == "ics"
    pa = o["pa"]
    worst_mode = o["discovery"] == "worst"
    n_aband = min(n - 1, int(math.ceil(pa * n))) if worst_mode else 0
    n_loc, n_mid = _cuckoo_sizes(method, n, o)
    if ics:
        alphas = _step_schedule(T, o["alpha_max"], o["alpha_min"], o["gamma"])
        K, stall_max, rtol = o["K"], o["ext_restart"], o["ext_restart_rtol"]
    else:
        alphas = np.full(T, o["alpha"])
        stall_max, rtol = 0, 0.0
    width = hi - lo
    loc_scale = 0.1
    loc_up, loc_down = 2.0, 2.0 ** -0.25   # 1/5th success rule
    stall, f_ref = 0, float(np.min(f))
    block = _cuckoo_block(method, n, d, T, o)
    hist: list[float] = []
    stopped = False
    ib = int(np.argmin(f))
    kargs = _compiled_objective(ev.fun) if callback is None and not worst_mode else None
    if kargs is not None:
        par = np.array([float(ics), K if ics else 0.0, n_loc, n_mid, loc_up, loc_down, stall_max, rtol])
        st = np.array([loc_scale, f_ref, 0.0, float(ib), 0.0])
        hist_buf = np.empty(block)
        no_r = np.zeros((block, n, 3), dtype=np.int64)
        no_cross = np.zeros((block, n, d), dtype=bool)
        no_probes = np.zeros((block, 0, d))
        no_mid = np.zeros((block, 0), dtype=np.int64)
    t0 = 0
    while t0 < T and not stopped:
        B = min(block, T - t0)
        # ---- this block's random numbers (fixed order -> reproducible)
        if t0 == 0 and first is not None:
            draws = first
        else:
            draws = _draw_cuckoo(gen, method, B, t0, n, d, alphas, o)
            if t0 == 0 and store is not None:
                store(draws)
        L, walk_r, perm_j, perm_k, R, cross, probes, mid_a, mid_b = draws
        if kargs is not None:
            # compiled objective: the same iterations in one compiled call per block (and per
            # ext_restart), same random numbers, same result (see _compiled_objective)
            b = 0
            while b < B:
                b_end, restart = _kernels.cuckoo_block(
                    b, X, f, L, walk_r, perm_j, perm_k, R if ics else no_r[:B], cross if ics else no_cross[:B],
                    probes if n_loc else no_probes[:B], mid_a if n_mid else no_mid[:B],
                    mid_b if n_mid else no_mid[:B], lo, hi, width, par, st, kargs[0], kargs[1], hist_buf)
                hist.extend(hist_buf[b:b_end].tolist())
                b = b_end
                if restart:
                    ib = _restart(X, f, int(st[3]), lo, hi, gen, ev)
                    st[0], st[1], st[2], st[3] = 0.1, f[ib], 0.0, float(ib)
            t0 += B
            continue
        for b in range(B):
            # Step 2: Lévy flight, Eq 18 (alpha_c from Eq 20 folded into L), greedy selection
            Xn = X - X[ib]
            Xn *= L[b]
            Xn += X
            _greedy_changed(X, f, _clip(Xn, lo, hi), ev)
            # Step 3: discovery with probability pa, biased random walk Eq 19, greedy selection
            if worst_mode:
                # the n_aband worst nests are abandoned and rebuilt by Eq 19, without comparison
                w = np.argpartition(f, n - n_aband)[n - n_aband:]
                Xw = X[perm_j[b, :n_aband]] - X[perm_k[b, :n_aband]]
                Xw *= walk_r[b, :n_aband]
                Xw += X[w]
                _clip(Xw, lo, hi)
                X[w] = Xw
                f[w] = ev(Xw)
            else:
                Xn = X[perm_j[b]] - X[perm_k[b]]
                Xn *= walk_r[b]
                Xn += X
                _greedy_changed(X, f, _clip(Xn, lo, hi), ev)
            if ics:
                # Step 4: DE/rand/1 mutation Eq 21 + binomial crossover Eq 22, greedy selection
                r = R[b]
                Y = X[r[:, 0]] + K * (X[r[:, 1]] - X[r[:, 2]])
                Xn = np.where(cross[b], Y, X)
                _greedy_all(X, f, _clip(Xn, lo, hi), ev)
                if n_loc or n_mid:
                    # ext_local (NOT in the paper): n_loc Gaussian probes around the best nest with
                    # a self-adapted scale (x UP when a probe beats the best, x DN otherwise).
                    # ext_mid (NOT in the paper): n_mid midpoints (x_a + x_b) / 2 of random pairs
                    # of distinct nests (arithmetic crossover).  Both kinds are evaluated in one
                    # call; the best candidates replace the n_loc + n_mid worst nests, each only
                    # if it is better than that nest (greedy).
                    ib = int(np.argmin(f))
                    fbest = f[ib]
                    parts = []
                    if n_loc:
                        parts.append(X[ib] + probes[b] * (loc_scale * width))
                    if n_mid:
                        M = X[mid_a[b]] + X[mid_b[b]]
                        M *= 0.5
                        parts.append(M)
                    P = _clip(parts[0] if len(parts) == 1 else np.concatenate(parts), lo, hi)
                    fp = ev(P)
                    _replace_worst(X, f, P, fp)
                    if n_loc:
                        if fp[:n_loc].min() < fbest:
                            loc_scale = min(loc_scale * loc_up, 0.5)
                        else:
                            loc_scale = max(loc_scale * loc_down, 1e-300)
            # Step 5: best nest, termination check
            ib = int(np.argmin(f))
            fb = f[ib]
            hist.append(float(fb))
            if callback is not None and callback(X[ib].copy(), float(fb), len(hist)):
                stopped = True
                break
            if stall_max:
                # ext_restart (NOT in the paper): after `stall_max` iterations without a relative
                # improvement > rtol, re-draw every nest but the best uniformly in the bounds.
                if fb < f_ref - rtol * abs(f_ref):
                    f_ref, stall = fb, 0
                else:
                    stall += 1
                    if stall >= stall_max:
                        ib = _restart(X, f, ib, lo, hi, gen, ev)
                        f_ref, stall, loc_scale = f[ib], 0, 0.1
        t0 += B
    if kargs is not None:
        ib = int(st[3])
        ev.nfev += int(st[4])
    return _finish(method, ev, X[ib], f[ib], hist, stopped)


def _restart(X: np.ndarray, f: np.ndarray, ib: int, lo: np.ndarray, hi: np.ndarray,
             gen: np.random.Generator, ev: _Evaluator) -> int:
    """ext_restart (NOT in the paper): every nest but the best ``ib`` redrawn uniformly in the box
    and evaluated, in place; returns the new best nest."""
    n, d = X.shape
    others = np.flatnonzero(np.arange(n) != ib)
    Xr = lo + (hi - lo) * gen.random((n - 1, d))
    X[others] = Xr
    f[others] = ev(Xr)
    return int(np.argmin(f))


def _compiled_objective(fun) -> tuple[np.ndarray, np.ndarray] | None:
    """The packed arguments ``(prm, tm)`` of the compiled exact-model fitness when ``fun`` is one
    (``decision.fitness.Fitness`` with the numba kernel exposes them as ``compiled_penalised``),
    else None.  Like scipy's ``LowLevelCallable``: CS/ICS then run each block of iterations in
    ``_kernels.cuckoo_block``, with the same random numbers drawn here in the same order, the
    same arithmetic and the same selection rules, so the result (x, fun, nfev, history) is the
    one the Python loop gives (tests/decision/test_decision_fastpath.py checks it bit for bit, up to
    the sign of a zero coordinate when a bound is exactly -0.0 / +0.0: numpy's maximum/minimum keep
    the bound's zero, the kernel the point's).
    decide() calls minimize() every cycle with a small budget; the Python loop's ~20 numpy calls
    per iteration on 4-8 nests were most of its cost."""
    if _kernels.cuckoo_block is None:
        return None
    if not isinstance(getattr(type(fun), "compiled_penalised", None), property):
        return None    # only the class's own property counts (not a proxy forwarding attributes)
    args = fun.compiled_penalised
    if args is None:
        return None
    return args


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
    block = max(1, min(T, _BLOCK_FLOATS // max(2 * n * d, 1)))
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
