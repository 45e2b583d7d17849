"""The compiled problem set-up (``_setup_kernel.setup``) gives ``Problem`` exactly what the code it
replaces gave (the compiled ``assess`` + ``classify`` + numpy), bit for bit, on random
multi-target encounters with and without an encounter memory, hints, co-located, stopped and
paper-profile cases; bad inputs raise the same errors."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from service.decision import DecisionSettings, OwnShip, Target, decide
from service.decision.types import Encounter
from service.decision import _setup_kernel as sk
from service.decision import colregs as col
from service.decision.decide import build_problem
from service.decision.memory import EncounterMemory

pytestmark = pytest.mark.skipif(sk.setup is None, reason="numba not available: Problem uses the numpy path")

HINTS = (None, None, None, Encounter.HEAD_ON, Encounter.OVERTAKING, Encounter.BEING_OVERTAKEN, Encounter.CROSSING_GIVE_WAY)


def _case(rng: np.random.Generator):
    own = OwnShip(float(rng.uniform(-50, 50)), float(rng.uniform(-50, 50)), float(rng.uniform(0, 2 * math.pi)),
                  0.0 if rng.random() < 0.05 else float(rng.uniform(0.0, 8.0)))
    tgts = []
    for k in range(int(rng.integers(1, 9))):
        if rng.random() < 0.03:                     # co-located
            n, e = own.north_m, own.east_m
        else:
            r, b = float(rng.uniform(5.0, 3000.0)), float(rng.uniform(0, 2 * math.pi))
            n, e = own.north_m + r * math.cos(b), own.east_m + r * math.sin(b)
        speed = 0.0 if rng.random() < 0.1 else float(rng.uniform(0.1, 12.0))
        L = 0.0 if rng.random() < 0.4 else float(rng.uniform(5.0, 300.0))
        B = 0.0 if rng.random() < 0.3 else L / float(rng.uniform(3.0, 8.0))
        tgts.append(Target(f"t{k}", n, e, float(rng.uniform(0, 2 * math.pi)), speed, L, B,
                           encounter_hint=HINTS[int(rng.integers(len(HINTS)))]))
    return own, tgts


def _state(p) -> dict:
    out = {k: getattr(p, k) for k in ("matrix", "range", "bearing", "rel_bearing", "dcpa", "tcpa", "in_cone", "risk",
                                      "enc", "role", "side", "turn", "active", "actor", "standon")}
    out.update({f"geom{i}": np.asarray(g) for i, g in enumerate(p.geom)})
    out["memory_targets"] = p.memory_targets
    out["arrays"] = dataclasses.asdict(p.arrays)
    out["bounds"] = p.bounds
    return out


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b


@pytest.mark.parametrize("profile", ["colregs", "paper"])
def test_compiled_setup_is_the_code_it_replaces(monkeypatch, profile):
    s = DecisionSettings(profile=profile, rule8_min_course_change_rad=math.radians(30.0))
    rng = np.random.default_rng(20261224)
    checked = remembered = 0
    got_setup = sk.setup
    for _ in range(300):
        own, tgts = _case(rng)
        mem = decide(own, tgts, s, memory=EncounterMemory(), now_s=0.0).memory
        for memory, now in ((None, 0.0), (mem, 1.0)):
            got = _state(build_problem(own, tgts, s, memory, now))
            with monkeypatch.context() as m:
                m.setattr(sk, "setup", None)
                m.setattr(sk, "actors", None)       # (the numpy reference throughout)
                want = _state(build_problem(own, tgts, s, memory, now))
                m.setattr(sk, "setup", got_setup)   # the compiled set-up, the numpy masks of _finish
                half = _state(build_problem(own, tgts, s, memory, now))
            assert _same(got, want)
            assert _same(half, want)
            checked += 1
            remembered += bool(memory is not None and len(got["memory_targets"]))
    assert checked == 600 and remembered > 50


def test_setup_extras_are_the_numpy_expressions():
    """The kernel's own rows (in-extremis gate, offset to starboard at the CPA, relative speed) against
    the numpy expressions on the same compiled assessment."""
    s = DecisionSettings()
    rng = np.random.default_rng(5)
    from service.decision.problem import COLOCATED_M, ROWS, _NO_HINT, _target_matrix
    n_range_only = 0
    for _ in range(200):
        own, tgts = _case(rng)
        for k, t in enumerate(tgts[:2]):    # on the port beam closing at 1 m/s: the range gate's own case
            port = own.course_rad - math.pi / 2.0           # (crossing from port, TCPA 100 and 145 s)
            r = 100.0 + 45.0 * k
            vn = own.speed_mps * math.cos(own.course_rad) - math.cos(port)
            ve = own.speed_mps * math.sin(own.course_rad) - math.sin(port)
            tgts[k] = dataclasses.replace(t, north_m=own.north_m + r * math.cos(port),
                                          east_m=own.east_m + r * math.sin(port),
                                          course_rad=math.atan2(ve, vn) % (2 * math.pi), speed_mps=math.hypot(vn, ve))
        A = _target_matrix(tgts)
        n = A.shape[0]
        prm = sk.settings_params(s, COLOCATED_M)
        prm[:4] = own.north_m, own.east_m, own.course_rad, own.speed_mps
        M, C, X = np.empty((len(ROWS), n)), np.empty((4, n), dtype=np.int8), np.empty((3, n))
        assert sk.setup(A, prm, _NO_HINT, M, C, X) == -1
        dcpa, tcpa, wx, wy = M[ROWS["dcpa"]], M[ROWS["tcpa"]], M[ROWS["wx"]], M[ROWS["wy"]]
        ext = (dcpa < s.in_extremis_dcpa_m) & (tcpa >= 0.0) & (tcpa <= s.in_extremis_tcpa_s)
        near = (dcpa < s.in_extremis_dcpa_m) & (tcpa >= 0.0) & (M[ROWS["range"]] <= s.in_extremis_range_m)
        # (the TCPA window alone: the range gate is classify's, and memory.recall's for a latched crossing)
        n_range_only += int(np.count_nonzero(near & ~ext & (C[1] == col.R_EXT)))
        tp = np.maximum(tcpa, 0.0)
        px, py = M[ROWS["Lx"]] - wx * tp, M[ROWS["Ly"]] - wy * tp
        stb = px * math.cos(own.course_rad) - py * math.sin(own.course_rad)
        assert np.array_equal(X[0] > 0.0, ext)
        assert np.array_equal(X[1], stb) and np.array_equal(X[2], np.hypot(wx, wy))
        M2, C2, X2, B = (np.empty((len(ROWS), n)), np.empty((4, n), dtype=np.int8), np.empty((3, n)),
                         np.empty((3, n), dtype=bool))
        assert sk.setup_flags(A, prm, _NO_HINT, M2, C2, X2, B) == -1
        assert M2.tobytes() == M.tobytes() and C2.tobytes() == C.tobytes() and X2.tobytes() == X.tobytes()
        assert np.array_equal(B[0], M[ROWS["in_cone"]] > 0.0) and np.array_equal(B[1], M[ROWS["risk"]] > 0.0)
        assert np.array_equal(B[2], X[0] > 0.0)
    assert n_range_only > 20


def test_compiled_actor_masks_are_the_role_tables():
    """``actors``: the actor and stand-on masks and counts as ``risk & table[role]``, and the count of
    actors in extremis being overtaken, on every role and encounter code."""
    from service.decision.problem import _ACTOR_ROLE, _EXT_ROLE, _STAND_ROLE
    rng = np.random.default_rng(11)
    for _ in range(500):
        n = int(rng.integers(1, 12))
        risk = rng.random(n) < 0.6
        role = rng.integers(0, len(col.ROLES), size=n).astype(np.int8)
        enc = rng.integers(0, len(col.ENCOUNTERS), size=n).astype(np.int8)
        out = np.empty((2, n), dtype=bool)
        counts = sk.actors(risk, role, enc, _ACTOR_ROLE, _STAND_ROLE, _EXT_ROLE, col.E_OVTN, out)
        actor, standon = risk & _ACTOR_ROLE[role], risk & _STAND_ROLE[role]
        assert np.array_equal(out[0], actor) and np.array_equal(out[1], standon)
        ovt = actor & _EXT_ROLE[role] & (enc == col.E_OVTN)
        assert counts == (int(np.count_nonzero(actor)), int(np.count_nonzero(standon)), int(np.count_nonzero(ovt)))
        assert all(type(c) is int for c in counts)


@pytest.mark.parametrize("field,value,msg", [("speed_mps", -1.0, "targets[1].speed_mps must be >= 0"),
                                             ("north_m", math.nan, "targets[1].north_m must be finite"),
                                             ("beam_m", math.inf, "targets[1].beam_m must be finite")])
def test_bad_target_values_raise_as_before(field, value, msg):
    ok = Target("a", 500.0, 0.0, math.pi, 5.0)
    bad = dataclasses.replace(Target("b", 400.0, 100.0, math.pi, 5.0), **{field: value})
    with pytest.raises(ValueError, match=msg.replace("[", r"\[").replace("]", r"\]")):
        build_problem(OwnShip(0.0, 0.0, 0.0, 5.0), [ok, bad], DecisionSettings())


def test_compiled_past_and_clear_is_memory_past_and_clear():
    """``_setup_kernel.clear`` against ``memory.past_and_clear`` for random passing sides and roles (as
    the memory substitutes them), on the geometry of random problems."""
    from service.decision.memory import FAR_CLEAR_GATES, past_and_clear
    s = DecisionSettings()
    rng = np.random.default_rng(11)
    wide = s.dcpa_threshold_m * (1.0 + s.clear_margin_frac)
    n_true = n_all = 0
    for _ in range(300):
        own, tgts = _case(rng)
        p = build_problem(own, tgts, s)
        n = p.n
        side = rng.integers(-1, 2, n).astype(np.int8)
        role = rng.integers(0, 4, n).astype(np.int8)
        tp = np.maximum(p.tcpa, 0.0)
        M = p.matrix
        Lx, Ly, wx, wy = M[0], M[1], M[22], M[23]
        stb = (Lx - wx * tp) * math.cos(own.course_rad) - (Ly - wy * tp) * math.sin(own.course_rad)
        X = np.vstack([np.zeros(n), stb, np.hypot(wx, wy)])
        out = np.empty(n, dtype=bool)
        under_way = rng.random(n) < 0.7
        sk.clear(M, X, side, role, np.array([wide, s.tcpa_threshold_s, col.R_GIVE, FAR_CLEAR_GATES * wide]),
                 under_way, out)
        want = past_and_clear(p.in_cone, p.dcpa, p.tcpa, p.range, X[2], stb, side, s, passing=role == col.R_GIVE,
                              under_way=under_way)
        assert np.array_equal(out, want)
        n_true += int(want.sum())
        n_all += n
    assert 0.1 * n_all < n_true < 0.9 * n_all


@pytest.mark.parametrize("profile", ["colregs", "paper"])
def test_compiled_solver_inputs_are_the_numpy_code(monkeypatch, profile):
    """``solver_inputs``: ``Problem.arrays`` (the side each constraint requires, with Rule 15's bar for
    the vessels crossing from starboard; the constrained targets), the matrix's side row, the number
    of vessels barred, ``Fitness``'s order of the constrained targets (its packed matrix) and the turn
    restrictions as the numpy code gives them, with and without the bar (``decide`` lifts it)."""
    s = DecisionSettings(profile=profile)
    rng = np.random.default_rng(20261225)
    barred = sided = 0
    turns = set()
    for _ in range(400):
        own, tgts = _case(rng)
        mem = decide(own, tgts, s, memory=EncounterMemory(), now_s=0.0).memory
        for memory, rule15 in ((None, True), (mem, True), (mem, False)):
            got = []
            for kernel in (sk.solver_inputs, None):
                with monkeypatch.context() as m:
                    m.setattr(sk, "solver_inputs", kernel)
                    p = build_problem(own, tgts, s, memory, 1.0)
                    p.crossing_ahead_rule = rule15
                    f = p.fitness
                    got.append({"arrays": dataclasses.asdict(p.arrays), "matrix": p.matrix, "tc": f.tc_index,
                                "tm": f._tm if f.use_kernel else None, "n_ca": p.n_crossing_ahead,
                                "turns": (p.turn_min, p.turn_max), "f_turns": (f.turn_min, f.turn_max)})
                    assert type(p.turn_min) is bool and type(p.turn_max) is bool
            assert _same(got[0], got[1])
            barred += got[0]["n_ca"] > 0
            sided += bool(np.count_nonzero(got[0]["arrays"]["side"]))
            turns.add(got[0]["turns"])
    assert sided > 50 and (barred > 50 or profile == "paper")
    assert {(False, False), (True, False), (False, True)} <= turns
