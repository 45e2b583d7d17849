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


# -- fast_frozen_init: the same objects and errors as the dataclass's own __init__ -------------------

import dataclasses  # noqa: E402

import pytest  # noqa: E402

from service.decision import memory as M  # noqa: E402
from service.decision import types as T  # noqa: E402
from service.decision._fastinit import fast_frozen_init  # noqa: E402

from service import guidance_events as GE  # noqa: E402
from service import ownship as OS  # noqa: E402

_PATCHED = (T.OwnShip, T.Target, T.TargetAssessment, T.OptimizerReport, T.Decision, M.TargetMemory, M.Manoeuvre,
            M.EncounterMemory, GE.Heartbeat, GE.DecisionMade, GE.CommandAck, GE.Tick, OS.Fix)


def _state(o):
    return [getattr(o, f.name) for f in dataclasses.fields(o)]


def _both(cls, *a, **k):
    """(result or exception) of the generated __init__ and of the fast one."""
    out = []
    for init in (cls.__init__.__dataclass_init__, cls.__init__):
        o = object.__new__(cls)
        try:
            init(o, *a, **k)
            out.append(("ok", _state(o)))
        except TypeError as exc:
            out.append(("TypeError", str(exc).replace("__create_fn__.<locals>.", "")))
    return out


@pytest.mark.parametrize("cls", _PATCHED, ids=lambda c: c.__name__)
def test_fast_init_is_the_dataclass_init(cls):
    assert hasattr(cls.__init__, "__dataclass_init__"), "not patched"
    fs = dataclasses.fields(cls)
    req = [f for f in fs if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    vals = [object() for _ in fs]
    for k in range(len(req), len(fs) + 2):          # positional: too few (below), each count, too many
        a, b = _both(cls, *vals[:k])
        assert a == b, (k, a, b)
    for k in range(len(req)):
        a, b = _both(cls, *vals[:k])
        assert a[0] == b[0] == "TypeError"
    kw = {f.name: v for f, v in zip(fs, vals)}
    assert _both(cls, **kw)[0] == _both(cls, **kw)[1]
    a, b = _both(cls, **kw, nonsense=1)
    assert a[0] == b[0] == "TypeError"
    if req:
        a, b = _both(cls, vals[0], **{req[0].name: 1})      # given twice
        assert a[0] == b[0] == "TypeError"


def test_fast_init_default_factory_makes_a_new_one_each_time():
    d1 = T.Decision(T.Action.KEEP, 0.0, 1.0, 0.0, 0.0, 0.0, True)
    d2 = T.Decision(T.Action.KEEP, 0.0, 1.0, 0.0, 0.0, 0.0, True)
    assert d1.extra == {} and d1.extra is not d2.extra
    with pytest.raises(dataclasses.FrozenInstanceError):
        d1.cost = 1.0        # type: ignore[misc]
    assert dataclasses.replace(d1, cost=2.0).cost == 2.0


def test_fast_init_leaves_what_it_does_not_cover():
    @dataclasses.dataclass(frozen=True)
    class NoSlots:
        a: int

    @dataclasses.dataclass(frozen=True, slots=True)
    class Post:
        a: int

        def __post_init__(self):
            pass

    for c in (NoSlots, Post):
        init = c.__init__
        assert fast_frozen_init(c).__init__ is init


def test_cpa_after_kernel_is_relative_cpa_bit_for_bit():
    from service.decision import _setup_kernel as sk
    from service.decision.geometry import relative_cpa
    if sk.cpa_after is None:
        pytest.skip("numba kernel not available")
    rng = np.random.default_rng(11)
    for k in range(500):
        n = int(rng.integers(1, 7))
        Lx, Ly = rng.normal(0, 800, n), rng.normal(0, 800, n)
        vx, vy = rng.normal(0, 4, n), rng.normal(0, 4, n)
        ux, uy = float(rng.normal(0, 4)), float(rng.normal(0, 4))
        if k % 5 == 0:                      # zero relative velocity, zero offsets, signed zeros
            vx[0], vy[0] = ux, uy
            Lx[-1] = -0.0
        d, t = np.empty(n), np.empty(n)
        sk.cpa_after(Lx, Ly, vx, vy, ux, uy, d, t)
        rd, rt = relative_cpa(Lx, Ly, np.float64(ux) - vx, np.float64(uy) - vy)
        assert d.tobytes() == np.asarray(rd).tobytes() and t.tobytes() == np.asarray(rt).tobytes()
