"""Per-call overhead cuts in decide()/Problem (session 10) give the same values as what they replace."""

import itertools
import math

import numpy as np

from service.decision import DecisionSettings, OwnShip, Target, build_problem, colregs as col
from service.decision import problem as P
from service.decision.decide import _clip_box

_VALS = [-2.0, -1.0, -0.5, -0.0, 0.0, 0.5, 1.0, 2.0, math.nan, math.inf, -math.inf]


def _same(a: float, b: float) -> bool:
    return (a != a and b != b) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))


def test_clip_box_is_np_clip_with_nans_and_signed_zeros():
    for a, b, lo, hi in itertools.product(_VALS, _VALS, _VALS, _VALS):
        x = np.array([a, b])
        B = np.array([[lo, hi], [hi, lo]])
        ref = np.clip(x, B[:, 0], B[:, 1])
        got = _clip_box(x, B)
        assert got.dtype == ref.dtype and got.shape == ref.shape
        assert all(_same(u, w) for u, w in zip(ref.tolist(), got.tolist())), (a, b, lo, hi, ref, got)


def test_role_tables_are_the_role_comparisons():
    role = np.array(range(len(col.ROLES)), dtype=np.int8)
    assert (P._ACTOR_ROLE[role] == ((role == col.R_GIVE) | (role == col.R_EXT))).all()
    assert (P._STAND_ROLE[role] == (role == col.R_STAND)).all()
    assert (P._EXT_ROLE[role] == (role == col.R_EXT)).all()


def test_counts_match_the_masks():
    rng = np.random.default_rng(3)
    for _ in range(200):
        own = OwnShip(0.0, 0.0, float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(1, 8)))
        ts = [Target(f"t{i}", float(rng.uniform(-1500, 1500)), float(rng.uniform(-1500, 1500)),
                     float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(0, 8))) for i in range(int(rng.integers(0, 6)))]
        p = build_problem(own, ts, DecisionSettings())
        assert p.n_actor == int(p.actor.sum()) and p.n_standon == int(p.standon.sum())
        assert p.needs_action == bool(p.actor.any())
        assert (p.actor == (p.risk & ((p.role == col.R_GIVE) | (p.role == col.R_EXT)))).all()
        assert (p.standon == (p.risk & (p.role == col.R_STAND))).all()
