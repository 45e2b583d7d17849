"""The compiled RK4 step (``sim._dynamics_kernel.rk4``, what ``rk4_step`` runs with numba) gives
the Python step's (``rk4_step_py``) bits: every finite output compared by bit pattern (``np.array_equal``
on the float64 words: signed zeros count), infinities by value, NaN as NaN on random states, inputs, steps
and currents, and on edge values (an infinite angle: the Python step's ValueError either way)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from sim import _dynamics_kernel as _dk
from sim.dynamics import VesselState, rk4_step, rk4_step_py
from sim.vessel_telemetron import TELEMETRON

pytestmark = pytest.mark.skipif(_dk.rk4 is None, reason="numba off or not installed")

_FIELDS = ("north_m", "east_m", "heading_rad", "u_mps", "v_mps", "r_rps")


def _bits(s: VesselState) -> np.ndarray:
    return np.array([getattr(s, f) for f in _FIELDS], dtype=np.float64).view(np.uint64)


def _check(p, st, tau_u, tau_r, h, tau_v):
    a, b = copy.copy(st), copy.copy(st)
    try:
        rk4_step_py(p, a, tau_u, tau_r, h, tau_v)
    except ValueError:                      # math.cos of an infinite angle: the compiled path raises alike
        with pytest.raises(ValueError):
            rk4_step(p, b, tau_u, tau_r, h, tau_v)
        return True
    rk4_step(p, b, tau_u, tau_r, h, tau_v)
    # every finite output by bit pattern (signed zeros too); a NaN as a NaN: its sign bit is not even
    # stable in the Python step (the same inputs after other work give either), and a non-finite
    # position sends the compiled path to the Python step anyway
    va, vb = _bits(a).view(np.float64), _bits(b).view(np.float64)
    fin = np.isfinite(va)
    return np.array_equal(va, vb, equal_nan=True) and np.array_equal(_bits(a)[fin], _bits(b)[fin])


def test_compiled_step_is_the_python_step_bit_for_bit():
    rng = np.random.default_rng(25)
    p = TELEMETRON
    bad = 0
    for i in range(60_000):
        st = VesselState(*rng.normal(0.0, [2e3, 2e3, 6.0, 6.0, 1.5, 0.6]).tolist())
        if i % 3 == 0:
            st.current_n_mps, st.current_e_mps = rng.normal(0.0, 0.7, 2).tolist()
        h = (0.05, 0.1, 0.02, 0.5, float(rng.random()))[i % 5]
        tau_v = 0.0 if i % 2 else float(rng.normal(0.0, 200.0))
        bad += not _check(p, st, float(rng.normal(0.0, 3e3)), float(rng.normal(0.0, 800.0)), h, tau_v)
    assert bad == 0


def test_compiled_step_edge_values():
    p = TELEMETRON
    vals = (0.0, -0.0, 1e-300, -1e-300, 2.0 * math.pi, -2.0 * math.pi, math.pi, 1e12, -1e12,
            math.inf, -math.inf, math.nan)
    rng = np.random.default_rng(26)
    n = 0
    for _ in range(4000):
        x = [float(rng.choice(vals)) if rng.random() < 0.4 else float(rng.normal(0.0, 5.0)) for _ in range(10)]
        st = VesselState(*x[:6])
        st.current_n_mps, st.current_e_mps = x[6], 0.0
        with np.errstate(all="ignore"):
            assert _check(p, st, x[7], x[8], 0.05, x[9]), x
        n += 1
    # a plant-like run: 20 Hz for 10 min under a varying input, the states stay identical
    a, b = VesselState(0.0, 0.0, 0.3, 2.0, 0.0, 0.0), VesselState(0.0, 0.0, 0.3, 2.0, 0.0, 0.0)
    for k in range(12_000):
        tu, tr = 2000.0 * math.sin(k * 1e-3), 500.0 * math.cos(k * 7e-4)
        rk4_step_py(p, a, tu, tr, 0.05)
        rk4_step(p, b, tu, tr, 0.05)
    assert np.array_equal(_bits(a), _bits(b)) and n == 4000


def test_params_are_cached_per_vessel_object():
    p = TELEMETRON
    assert _dk.params(p) is _dk.params(p)
    assert _dk.params(p).tolist() == [p.m11_kg, p.m22_kg, p.m33_kgm2, p.d11_ns_per_m, p.d11q_ns2_per_m2,
                                      p.d22_ns_per_m, p.d22q_ns2_per_m2, p.d33_nms, p.d33q_nms2, p.yaw_rate_max_rps]
