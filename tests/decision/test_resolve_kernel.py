"""The compiled ``resolve.time_to_clear`` gives exactly the numpy reference's answer (the grid time
or inf, bit for bit) on random multi-target encounters, for the candidates the decision core asks
about (the held manoeuvre and the resolution grid) and a dense candidate set."""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.decision import DecisionSettings, OwnShip, Target, decide
from service.decision import _resolve_kernel as rk
from service.decision.decide import build_problem
from service.decision.memory import EncounterMemory
from service.decision.resolve import _time_to_clear_numpy, time_to_clear

pytestmark = pytest.mark.skipif(rk.ttc is None, reason="numba not available: time_to_clear is the numpy path")

S = DecisionSettings(rule8_min_course_change_rad=math.radians(30.0))


def _random_case(rng: np.random.Generator):
    own = OwnShip(0.0, 0.0, float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(0.0, 6.0)))
    tgts = []
    for k in range(int(rng.integers(1, 6))):
        r, b = float(rng.uniform(60.0, 1500.0)), float(rng.uniform(0, 2 * math.pi))
        speed = 0.0 if rng.random() < 0.1 else float(rng.uniform(0.5, 8.0))
        tgts.append(Target(f"t{k}", r * math.cos(b), r * math.sin(b), float(rng.uniform(0, 2 * math.pi)), speed))
    return own, tgts


def test_compiled_time_to_clear_is_the_numpy_reference():
    rng = np.random.default_rng(20261223)
    dense = np.array([(dv, math.radians(dc)) for dv in np.arange(-5.0, 2.01, 0.5) for dc in range(-90, 91, 5)])
    checked = finite = 0
    for _ in range(300):
        own, tgts = _random_case(rng)
        first = decide(own, tgts, S, memory=EncounterMemory(), now_s=0.0)
        p = build_problem(own, tgts, S, first.memory, 1.0)
        idx = np.flatnonzero(p.active)
        if idx.size == 0:
            continue
        for X in (dense, np.array([[first.delta_speed_mps, first.delta_course_rad]])):
            got, want = time_to_clear(p, X, idx), _time_to_clear_numpy(p, X, idx)
            assert np.array_equal(got, want)
            checked += 1
            finite += int(np.isfinite(want).sum())
    assert checked >= 100 and finite > 1000          # not trivial: many encounters end on the grid


def test_without_the_compiled_kernel_time_to_clear_is_the_numpy_reference(monkeypatch):
    """No numba: ``time_to_clear`` falls back to the numpy reference, same answers."""
    import importlib
    res = importlib.import_module("service.decision.resolve")
    rng = np.random.default_rng(7)
    for _ in range(50):                  # the first case with a remembered encounter
        own, tgts = _random_case(rng)
        p = build_problem(own, tgts, S, decide(own, tgts, S, memory=EncounterMemory(), now_s=0.0).memory, 1.0)
        if p.active.any():
            break
    idx = np.flatnonzero(p.active)
    assert idx.size
    X = np.array([(dv, math.radians(dc)) for dv in (-2.0, 0.0) for dc in range(-60, 61, 15)])
    want = time_to_clear(p, X, idx)
    monkeypatch.setattr(res._rk, "ttc", None)
    assert np.array_equal(res.time_to_clear(p, X, idx), want)


def test_the_numpy_reference_at_slow_and_zero_relative_speeds():
    """issue 12, seed-24 triage: the cases the random ones rarely draw - overtaking a vessel 0.6 m/s
    slower (relative speed below 1 m/s), one keeping station on the beam (none: the range rule),
    a vessel fine on the bow closing at 0.3 m/s - each alone and all together: the numpy reference
    gives the kernel's answers (the kernel is checked against an independent propagation in
    test_memory.py)."""
    D = math.radians
    own = OwnShip(0.0, 0.0, D(40.0), 5.0)
    at = lambda r, b: (r * math.cos(D(40.0 + b)), r * math.sin(D(40.0 + b)))  # noqa: E731
    slow = Target("s", *at(40.0, 4.0), D(40.0), 4.4)
    station = Target("k", *at(100.0, 90.0), D(40.0), 5.0)
    bow = Target("b", *at(60.0, -3.0), D(40.0), 4.7)
    X = np.array([(dv, D(dc)) for dv in (-4.0, -2.0, 0.0, 1.0) for dc in range(-90, 91, 10)])
    finite = set()
    for tgts in ([slow], [station], [bow], [slow, station, bow]):
        p = build_problem(own, tgts, S)
        idx = np.arange(len(tgts))
        want = time_to_clear(p, X, idx)
        assert np.array_equal(_time_to_clear_numpy(p, X, idx), want)
        finite |= set(want[np.isfinite(want)].tolist())
    assert len(finite) > 5                              # not trivial


def test_the_squared_range_test_is_the_hypot_test():
    """``_reaches(x, y, r, *_square_band(r))`` is the kernel's former ``math.hypot(x, y) >= r`` (numba's
    hypot, the C library's as numpy's: Python's own ``math.hypot`` rounds differently) for every input:
    random ranges around the gate (down to a few ulps from it), huge and tiny values, zeros,
    infinities, NaNs, and gates of 0, tiny, huge, infinite and NaN (hypot decides there)."""
    from numba import njit
    hypot_test = njit(lambda x, y, r: math.hypot(x, y) >= r)
    rng = np.random.default_rng(3)
    gates = [110.0, 55.0, 1.0, 0.0, 1e-100, 1e-101, 1e-300, 1e100, 1e101, 1e300, math.inf, math.nan, 5e-324]
    xs = [0.0, -0.0, 1e-320, 5e-324, 1e-160, 1e-154, 1e154, 1e155, 1e308, math.inf, -math.inf, math.nan]
    for r in gates:
        band = rk._square_band(r)
        pts = [(x, y) for x in xs for y in xs]
        if math.isfinite(r) and r > 0.0:
            a = rng.uniform(0.0, 2.0 * math.pi, 4000)
            d = r * (1.0 + rng.choice([1e-15, 1e-13, 1e-12, 1e-11, 1e-6, 0.1], 4000) * rng.uniform(-1.0, 1.0, 4000))
            pts += list(zip((d * np.cos(a)).tolist(), (d * np.sin(a)).tolist()))
            for k in range(-40, 41):          # along an axis: hypot is exact there, ulps from the gate
                x = r
                for _ in range(abs(k)):
                    x = math.nextafter(x, math.inf if k > 0 else 0.0)
                pts += [(x, 0.0), (0.0, -x), (x * math.sqrt(0.5), x * math.sqrt(0.5))]
        for x, y in pts:
            assert rk._reaches(x, y, r, *band) == hypot_test(x, y, r), (x, y, r)
            assert (np.hypot(x, y) >= r) == hypot_test(x, y, r)
