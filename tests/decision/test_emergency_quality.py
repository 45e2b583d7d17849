"""EMERGENCY quality (issue 12): when no manoeuvre clears every vessel, the least-bad one is (nearly)
the safest there is and clearly safer than holding course.

Safety score (``Fitness.safety_score``, larger is safer): ``min_T dmin + 1e-3 mean_T min(dmin, 1)``,
``dmin`` = closest approach over the horizon / safety radius.  The reference is a brute-force
grid over the whole manoeuvre box at 0.5 deg x 0.05 m/s (``decide.fine_grid``).

Tolerance: the search refines the best point of a coarse sweep, so it may end on a lower peak than
the grid's best one when two peaks are nearly equal.  Measured over 55 random boxed-in situations:
52 within 1e-9 of the grid's maximum (or above it), the worst 0.025 below.  Stated tolerance:
``SCORE_TOL = 0.03`` (3 % of the safety radius, 1.5 m at 50 m) for any single situation, and at
least 90 % of situations within ``1e-6``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.decision import Action, DecisionSettings, OwnShip, Target, _kernels, build_problem, decide
from service.decision.decide import fine_grid

SCORE_TOL = 0.03
D = math.radians


def ring(rng):
    own = OwnShip(0.0, 0.0, float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(0.5, 8.0)))
    k = int(rng.integers(6, 16))
    r = rng.uniform(60.0, 200.0, k)
    a = rng.uniform(0, 2 * math.pi, k)
    ts = [Target(f"r{i}", float(r[i] * math.cos(a[i])), float(r[i] * math.sin(a[i])),
                 float(a[i] + math.pi + rng.normal(0, 0.2)), float(rng.uniform(2, 8)),
                 float(rng.choice([0.0, 40.0])), 0.0) for i in range(k)]
    return own, ts


def emergencies(seed, count):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(10 * count):
        own, ts = ring(rng)
        d = decide(own, ts)
        if d.action is Action.EMERGENCY:
            out.append((own, ts, d))
            if len(out) == count:
                break
    assert len(out) == count
    return out


def scores(own, ts, d):
    p = build_problem(own, ts, DecisionSettings())
    grid_max = float(p.fitness.safety_score(fine_grid(p.bounds)).max())
    hold = float(p.fitness.safety_score(np.zeros((1, 2)))[0])
    got = float(p.fitness.safety_score(np.array([[d.delta_speed_mps, d.delta_course_rad]]))[0])
    return got, grid_max, hold


def test_the_reported_score_is_the_commanded_manoeuvres():
    for own, ts, d in emergencies(3, 5):
        got, _, _ = scores(own, ts, d)
        assert d.extra["safety_score"] == pytest.approx(got, abs=1e-9)
        assert not d.feasible and d.extra["violation"] > 0.0


@pytest.mark.parametrize("numba", [True, False])
def test_emergency_is_as_safe_as_the_brute_force_grid_and_safer_than_holding_course(numba, monkeypatch, numpy_path):
    if numba and not _kernels.HAVE_NUMBA:
        pytest.skip("numba kernel not available")
    if not numba:
        numpy_path()
    cases = emergencies(5, 30 if numba else 10)
    gaps = []
    for own, ts, d in cases:
        got, grid_max, hold = scores(own, ts, d)
        assert got >= grid_max - SCORE_TOL, (got, grid_max)
        assert got > hold + 1e-3, (got, hold)
        gaps.append(grid_max - got)
    assert np.mean(np.array(gaps) <= 1e-6) >= 0.9, sorted(gaps)[-5:]


def test_boxed_in_ring_least_bad_manoeuvre():
    """Twelve vessels converging from 120 m (the suite's boxed-in case): no escape exists; the
    least-bad manoeuvre keeps the closest approach far from what holding course gives."""
    ts = [Target(f"b{k}", 120.0 * math.cos(D(a)), 120.0 * math.sin(D(a)), D(a + 180), 6.0)
          for k, a in enumerate(range(0, 360, 30))]
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    d = decide(own, ts)
    assert d.action is Action.EMERGENCY and not d.feasible
    got, grid_max, hold = scores(own, ts, d)
    assert got >= grid_max - 1e-6
    assert got > 2.0 * hold
    closest_after = min(a.dcpa_after_m for a in d.assessments if a.tcpa_after_s >= 0.0)
    closest_hold = min(a.dcpa_m for a in d.assessments if a.tcpa_s >= 0.0)
    assert closest_after > closest_hold + 10.0, (closest_after, closest_hold)
    assert "EMERGENCY" in d.reason


def test_emergency_respects_the_manoeuvre_box():
    s = DecisionSettings()
    for own, ts, d in emergencies(11, 8):
        p = build_problem(own, ts, s)
        B = p.bounds
        assert B[0, 0] - 1e-12 <= d.delta_speed_mps <= B[0, 1] + 1e-12
        assert B[1, 0] - 1e-12 <= d.delta_course_rad <= B[1, 1] + 1e-12
        assert 0.0 <= d.speed_mps <= s.max_speed_mps + 1e-9


def test_decision_record_fields():
    """What the decision log and the Zenoh record carry: booleans, the optimizer report, timing."""
    for own, ts, d in emergencies(3, 2):
        assert all(isinstance(a.binding, bool) for a in d.assessments)
        assert any(a.binding for a in d.assessments)
        assert d.optimizer.seeded is True and d.optimizer.nfev > 0
        assert d.compute_time_s > 0.0 and d.extra["n_threats"] >= 1
    k = decide(OwnShip(0.0, 0.0, 0.0, 5.0), [Target("far", 5000.0, 5000.0, 0.0, 1.0)])
    assert k.action is Action.KEEP and k.compute_time_s > 0.0
    assert k.extra == {"n_threats": 0, "n_stand_on": 0} and k.optimizer is None


def test_feasible_means_no_violation_at_all():
    """AVOID only for a manoeuvre that violates nothing; any violation left, however small, is an
    EMERGENCY (the least-bad manoeuvre), and the record says how much is left."""
    rng = np.random.default_rng(5)
    n_small = 0
    for _ in range(60):
        own, ts = ring(rng)
        d = decide(own, ts)
        p = build_problem(own, ts, DecisionSettings())
        # (decided without Rule 15's close-quarters sides when nothing complied with them: session 16)
        p.crossing_ahead_rule = not d.extra.get("crossing_ahead_relaxed", False)
        v = float(p.fitness.violation(np.array([[d.delta_speed_mps, d.delta_course_rad]]))[0])
        assert d.extra["violation"] == pytest.approx(v, abs=1e-12)
        assert d.feasible == (v <= 0.0) and (d.action is Action.AVOID) == d.feasible
        n_small += 0.0 < v < 1.0
    assert n_small >= 5, n_small


def test_record_extra_keys_and_reasons():
    d = decide(OwnShip(0.0, 0.0, 0.0, 5.0), [Target("h", 1000.0, 0.0, math.pi, 5.0)])
    assert d.action is Action.AVOID
    assert d.extra["n_stand_on"] == 0 and d.extra["n_threats"] == 1
    assert isinstance(d.extra["sweep_x"], tuple) and len(d.extra["sweep_x"]) == 2
    assert all(isinstance(v, float) for v in d.extra["sweep_x"])
    k = decide(OwnShip(0.0, 0.0, 0.0, 5.0), [Target("far", 5000.0, 5000.0, 0.0, 1.0)])
    assert k.reason == "keep: no risk of collision" and all(isinstance(a.binding, bool) for a in k.assessments)
    s = decide(OwnShip(0.0, 0.0, 0.0, 5.0), [Target("p", 600.0, -600.0, D(90), 5.0)])
    assert s.action is Action.STAND_ON and s.reason == "stand on (Rule 17(a)(i)): 1 give-way target(s)"


def test_linearised_model_marks_the_binding_target():
    d = decide(OwnShip(0.0, 0.0, 0.0, 5.0), [Target("h", 1000.0, 0.0, math.pi, 5.0), Target("far", -3000.0, 3000.0, 0.0, 1.0)],
               DecisionSettings(constraint_model="linearised"))
    assert d.action is Action.AVOID
    assert [a.binding for a in d.assessments] == [True, False]


def test_a_candidate_whose_safety_score_is_not_a_number_is_never_the_least_bad(monkeypatch, numpy_path):
    """Fault injection (the scores are finite for valid inputs; ``solve._emergency_numpy`` keeps a
    fallback for NaN): with every speed reduction scored NaN, the boxed-in ring's least-bad
    manoeuvre is still one manoeuvre, of a finite score, no speed reduction, safer than holding on."""
    from service.decision.fitness import Fitness
    numpy_path()
    real = Fitness.safety_score

    def faulty(self, X):
        out = np.array(real(self, X), dtype=float)
        out[np.asarray(X)[:, 0] < 0.0] = np.nan
        return out

    monkeypatch.setattr(Fitness, "safety_score", faulty)
    ts = [Target(f"b{k}", 120.0 * math.cos(D(a)), 120.0 * math.sin(D(a)), D(a + 180), 6.0)
          for k, a in enumerate(range(0, 360, 30))]
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    d = decide(own, ts)
    assert d.action is Action.EMERGENCY and d.delta_speed_mps >= 0.0
    assert np.isfinite(d.extra["safety_score"])
    p = build_problem(own, ts, DecisionSettings())
    assert d.extra["safety_score"] > float(real(p.fitness, np.zeros((1, 2)))[0])
