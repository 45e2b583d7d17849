"""Side, turn and Rule 8 constraints: the numpy reference (``Fitness.violation_numpy``,
``target_violations``, ``global_violations``) equals the compiled kernel on every kind of problem
the profiles produce (issue 12: mutation survivors), and says what the rules say on hand-made
points.

* ``turn_min`` (no alteration to port): give-way head-on / crossing (COLREGS), Rule 17(c).
* ``turn_max`` (no alteration to starboard): the paper profile's port crossing and overtaking.
* Rule 8(b): an alteration is either none (|dc| <= 1e-3 rad, |dv| <= 1e-3 m/s) or large enough.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.decision import DecisionSettings, OwnShip, Target, _kernels, build_problem
from service.decision.fitness import RULE8_EPS_COURSE_RAD, RULE8_EPS_SPEED_MPS

D = math.radians
needs_numba = pytest.mark.skipif(not _kernels.HAVE_NUMBA, reason="numba kernel not available")

OWN = OwnShip(0.0, 0.0, 0.0, 5.0)
# head-on, starboard crossing, port crossing (paper: turn left), a slow vessel ahead (paper: overtaking, turn left)
SCENE = [Target("h", 1000.0, 20.0, math.pi, 5.0), Target("s", 500.0, 500.0, D(270), 5.0),
         Target("p", 600.0, -600.0, D(90), 5.0, 60.0, 12.0), Target("o", 300.0, 10.0, 0.0, 2.0)]


def points(p, n=2000, seed=0):
    rng = np.random.default_rng(seed)
    B = p.bounds
    X = np.column_stack([rng.uniform(B[0, 0], B[0, 1], n), rng.uniform(B[1, 0], B[1, 1], n)])
    # the Rule 8 "no alteration" edges and the turn-rule edge, exactly
    e = np.array([0.0, RULE8_EPS_COURSE_RAD, -RULE8_EPS_COURSE_RAD, 2 * RULE8_EPS_COURSE_RAD, D(10), -D(10)])
    dv = np.array([0.0, RULE8_EPS_SPEED_MPS, -RULE8_EPS_SPEED_MPS, 0.5, -0.5])
    edges = np.array([[v, c] for v in dv for c in e])
    return np.vstack([X, edges])


CASES = [
    dict(),
    dict(profile="paper"),
    dict(rule8_min_course_change_rad=D(30)),
    dict(rule8_min_speed_change_frac=0.25),
    dict(profile="paper", rule8_min_course_change_rad=D(20), rule8_min_speed_change_frac=0.3),
]


@needs_numba
@pytest.mark.parametrize("kw", CASES, ids=lambda kw: ",".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
                                                            for k, v in kw.items()) or "default")
def test_numpy_reference_equals_the_kernel(kw):
    p = build_problem(OWN, SCENE, DecisionSettings(**kw))
    f = p.fitness
    X = points(p)
    v_kernel = f.violation(X)
    v_numpy = f.violation_numpy(X)
    assert np.allclose(v_kernel, v_numpy, rtol=1e-9, atol=1e-12)
    # per target (the side constraints), target by target
    for x in X[::97]:
        assert np.allclose(f.per_target(x), f.target_violations(x[None, :], f.tc)[0], rtol=1e-9, atol=1e-12)


def test_paper_profile_forbids_both_turns_when_both_kinds_of_target_are_threats():
    """Paper profile: a starboard crossing (turn right only) and a port crossing (turn left only) at
    once: every course alteration is penalised by its own size; holding course is not."""
    p = build_problem(OWN, SCENE[1:3], DecisionSettings(profile="paper"))
    f = p.fitness
    assert f.turn_min and f.turn_max
    g = f.global_violations(np.array([[0.0, D(10)], [0.0, -D(20)], [0.0, 0.0], [1.0, 0.0]]))
    assert g == pytest.approx([D(10), D(20), 0.0, 0.0])


def test_turn_rules_alone():
    p = build_problem(OWN, SCENE[:1], DecisionSettings())          # head-on: no port alteration
    f = p.fitness
    assert f.turn_min and not f.turn_max
    assert f.global_violations(np.array([[0.0, -D(5)], [0.0, D(5)], [0.3, 0.0]])) == pytest.approx([D(5), 0.0, 0.0])
    q = build_problem(OWN, SCENE[2:3], DecisionSettings(profile="paper"))   # port crossing: turn left
    assert q.fitness.turn_max and not q.fitness.turn_min
    assert q.fitness.global_violations(np.array([[0.0, D(5)], [0.0, -D(5)]])) == pytest.approx([D(5), 0.0])


def test_no_restriction_no_penalty():
    # a vessel overtaking from astern: the own ship stands on, no side or turn restriction
    p = build_problem(OWN, [Target("x", -300.0, 0.0, 0.0, 9.0)], DecisionSettings())
    assert p.risk[0] and p.enc[0] == 5
    assert not (p.fitness.turn_min or p.fitness.turn_max)
    assert np.all(p.fitness.global_violations(points(p, 200)) == 0.0)


def test_port_crossing_stand_on_forbids_port_turns_for_anyone():
    """Rule 17(c), extended: while a vessel crossing from port is a risk (own ship stand-on), no
    manoeuvre - for her or for another vessel - alters course to port, towards her."""
    standon = Target("x", 500.0, -500.0, D(90), 5.0)
    p = build_problem(OWN, [standon], DecisionSettings())
    assert p.risk[0] and p.enc[0] == 3
    assert p.fitness.turn_min and not p.fitness.turn_max
    assert p.fitness.global_violations(np.array([[0.0, -D(10)]]))[0] == pytest.approx(D(10))
    assert not build_problem(OWN, [standon], DecisionSettings(profile="paper")).fitness.turn_min


def test_rule8_course_change_readily_apparent():
    """Rule 8(b): a course alteration is none at all or at least the configured size; the penalty
    grows as the alteration falls short."""
    p = build_problem(OWN, SCENE[:1], DecisionSettings(rule8_min_course_change_rad=D(30)))
    g = p.fitness.global_violations
    none, tiny, short, shorter, enough = (np.array([[0.0, c]]) for c in
                                          (0.0, RULE8_EPS_COURSE_RAD, D(20), D(10), D(30)))
    assert g(none)[0] == 0.0 and g(tiny)[0] == 0.0 and g(enough)[0] == 0.0
    assert g(short)[0] == pytest.approx(1e-3 + D(10))
    assert g(shorter)[0] == pytest.approx(1e-3 + D(20)) and g(shorter)[0] > g(short)[0]
    just = np.array([[0.0, 1.5 * RULE8_EPS_COURSE_RAD]])
    assert g(just)[0] > 0.0


def test_rule8_speed_change_readily_apparent():
    """Rule 8(b) for speed: 25 % of 5 m/s = 1.25 m/s, or none; penalty relative to the own speed."""
    p = build_problem(OWN, SCENE[:1], DecisionSettings(rule8_min_speed_change_frac=0.25))
    f = p.fitness
    assert f.r8v == pytest.approx(1.25)
    X = np.array([[0.0, D(40)], [RULE8_EPS_SPEED_MPS, D(40)], [-1.25, D(40)], [0.5, D(40)], [-0.25, D(40)]])
    g = f.global_violations(X)
    assert g[:3] == pytest.approx([0.0, 0.0, 0.0])
    assert g[3] == pytest.approx(1e-3 + 0.75 / 5.0) and g[4] == pytest.approx(1e-3 + 1.0 / 5.0)


def test_side_constraint_numpy_head_on(monkeypatch, numpy_path):
    """The numpy path alone (no kernel): a head-on vessel may not be passed starboard to starboard
    inside the DCPA gate, even when the pass is clear of the safety circle."""
    numpy_path()
    p = build_problem(OWN, [Target("h", 1000.0, 0.0, math.pi, 5.0)], DecisionSettings())
    f = p.fitness
    assert not f.use_kernel
    tv = f.target_violations(np.array([[0.0, -D(10)], [0.0, D(30)]]), f.tc)
    assert tv[0, 0] > 0.0 and tv[1, 0] == 0.0


def test_rule8_speed_penalty_at_low_own_speed():
    """25 % of 2 m/s is 0.5 m/s: a smaller speed change is still penalised."""
    p = build_problem(OwnShip(0.0, 0.0, 0.0, 2.0), SCENE[:1], DecisionSettings(rule8_min_speed_change_frac=0.25))
    f = p.fitness
    assert f.r8v == pytest.approx(0.5)
    g = f.global_violations(np.array([[0.2, D(40)], [0.5, D(40)]]))
    assert g[0] == pytest.approx(1e-3 + 0.3 / 2.0) and g[1] == 0.0


def test_rule8_speed_penalty_below_1_mps():
    """The speed shortfall is measured against the own speed, also below 1 m/s."""
    p = build_problem(OwnShip(0.0, 0.0, 0.0, 0.8), SCENE[:1], DecisionSettings(rule8_min_speed_change_frac=0.25))
    g = p.fitness.global_violations(np.array([[0.1, D(40)]]))
    assert g[0] == pytest.approx(1e-3 + 0.1 / 0.8)


@needs_numba
def test_safety_score_numpy_of_a_single_target_equals_the_kernel():
    p = build_problem(OWN, SCENE[:1], DecisionSettings())
    X = points(p, 50)
    ref = p.fitness.safety_score_numpy(X)
    assert np.all(np.isfinite(ref))
    assert np.allclose(p.fitness.safety_score(X), ref, rtol=1e-9, atol=1e-12)
