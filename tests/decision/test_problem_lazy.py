"""The decision problem builds its solver inputs (target arrays, bounds, turn restrictions, fitness)
only when they are used: a KEEP cycle needs none of them, and when they are built they are those of
the problem (the side row of the matrix the compiled fitness reads included)."""

from __future__ import annotations

import math

import numpy as np

from service.decision import Action, DecisionSettings, OwnShip, Target, decide
from service.decision.decide import ROWS, build_problem

S = DecisionSettings()
OWN = OwnShip(0.0, 0.0, 0.0, 5.0)


def test_a_keep_problem_builds_no_solver_inputs():
    far = [Target("far", 3000.0, 3000.0, math.pi, 3.0)]
    p = build_problem(OWN, far, S)
    assert not p.needs_action
    assert decide(OWN, far, S).action is Action.KEEP
    lazy = ("arrays", "bounds", "turn_min", "turn_max", "fitness")
    assert not any(k in vars(p) for k in lazy)


def test_solver_inputs_when_built_are_the_problems():
    head_on = [Target("h", 800.0, 5.0, math.pi, 5.0), Target("x", 500.0, 400.0, 1.5 * math.pi, 5.0)]
    p = build_problem(OWN, head_on, S)
    assert p.needs_action
    f = p.fitness                                        # builds arrays, bounds and turn restrictions first
    assert np.array_equal(p.matrix[ROWS["side"]], np.where(p.actor, p.side, 0))
    assert np.array_equal(p.arrays.side, np.where(p.actor, p.side, 0))
    assert p.bounds[1].tolist() == [-S.max_course_change_rad, S.max_course_change_rad]
    assert f.turn_min == p.turn_min and f.turn_max == p.turn_max
    d = decide(OWN, head_on, S)
    assert d.action is Action.AVOID and d.delta_course_rad > 0.0      # head-on: to starboard
