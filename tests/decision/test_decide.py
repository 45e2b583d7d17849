"""decide(): COLREGS behaviour, degenerate input, validation, determinism, optimality."""

import math
import os

import numpy as np
import pytest

from service.decision import (Action, DecisionSettings, Encounter, OwnShip, Role, Target, build_problem, decide)
from service.decision import _kernels, fitness as fitness_mod
from service.decision.decide import fine_grid
from service.decision.frames import velocity_xy

D = math.radians
OWN = OwnShip(0.0, 0.0, 0.0, 5.0)
R = DecisionSettings().safety_radius_m


def cross_side(own, d, tgt):
    """> 0 when, after the manoeuvre, the target is on the own ship's port side of the relative track."""
    ux, uy = velocity_xy(d.course_rad, d.speed_mps)
    vx, vy = velocity_xy(tgt.course_rad, tgt.speed_mps)
    wx, wy = ux - vx, uy - vy
    Lx, Ly = tgt.east_m - own.east_m, tgt.north_m - own.north_m
    return wx * Ly - wy * Lx


def test_no_targets_keep():
    d = decide(OWN, [])
    assert d.action is Action.KEEP and d.feasible and d.delta_course_rad == 0.0 and d.assessments == ()
    assert d.course_rad == OWN.course_rad and d.speed_mps == OWN.speed_mps


def test_head_on_alters_to_starboard():
    t = Target("h", 1000.0, 0.0, math.pi, 5.0)
    d = decide(OWN, [t])
    a = d.assessments[0]
    assert d.action is Action.AVOID and d.feasible
    assert d.delta_course_rad > 0.0 and a.encounter is Encounter.HEAD_ON
    assert a.dcpa_after_m >= R - 1e-6 and a.binding
    assert cross_side(OWN, d, t) > 0.0          # port-to-port
    assert a.tcpa_s == pytest.approx(100.0) and a.dcpa_m == pytest.approx(0.0, abs=1e-6)
    assert d.cost <= d.extra["sweep_cost"] + 1e-12
    assert d.optimizer is not None and d.optimizer.method == "ics" and d.compute_time_s > 0.0


def test_starboard_crossing_turns_starboard_and_passes_astern():
    t = Target("s", 600.0, 600.0, D(270), 5.0)
    d = decide(OWN, [t])
    assert d.action is Action.AVOID and d.delta_course_rad >= 0.0
    assert d.assessments[0].encounter is Encounter.CROSSING_GIVE_WAY
    assert d.assessments[0].dcpa_after_m >= R - 1e-6
    assert cross_side(OWN, d, t) > 0.0          # target crosses ahead: own passes astern


def test_port_crossing_stands_on_in_colregs_and_turns_left_in_paper():
    t = Target("p", 600.0, -600.0, D(90), 5.0)
    d = decide(OWN, [t])
    assert d.action is Action.STAND_ON and d.delta_course_rad == 0.0 and d.delta_speed_mps == 0.0
    assert d.assessments[0].role is Role.STAND_ON
    dp = decide(OWN, [t], DecisionSettings(profile="paper"))
    assert dp.action is Action.AVOID and dp.delta_course_rad < 0.0
    assert dp.assessments[0].dcpa_after_m >= R - 1e-6


def test_in_extremis_acts_and_not_to_port_for_port_side_vessel():
    t = Target("x", 150.0, -150.0, D(90), 5.0)
    d = decide(OWN, [t])
    assert d.assessments[0].role is Role.IN_EXTREMIS
    # 30 s from collision there is still a feasible escape: the stand-on vessel takes it, to starboard
    # (Rule 17(c): not to port for a vessel on her own port side), and clears the safety radius
    assert d.action is Action.AVOID and d.feasible
    assert d.delta_course_rad > 0.0
    assert d.assessments[0].dcpa_after_m >= R - 1e-6
    # Rule 17(c) is what keeps it off the port side: without the restriction a port turn is cheaper
    p = build_problem(OWN, [t], DecisionSettings())
    assert p.turn[0] == 1


def test_overtaking_keeps_clear():
    t = Target("o", 400.0, 5.0, 0.0, 1.5)
    d = decide(OWN, [t])
    assert d.assessments[0].encounter is Encounter.OVERTAKING
    assert d.action is Action.AVOID and d.assessments[0].dcpa_after_m >= R - 1e-6


def test_several_targets_all_constraints_at_once():
    ts = [Target("h", 1000.0, 0.0, math.pi, 5.0), Target("s", 500.0, 500.0, D(270), 5.0),
          Target("far", -3000.0, 3000.0, 0.0, 3.0)]
    d = decide(OWN, ts)
    assert d.action is Action.AVOID and d.delta_course_rad >= 0.0
    for a, t in zip(d.assessments[:2], ts[:2]):
        assert a.dcpa_after_m >= R - 1e-6 or a.tcpa_after_s < 0.0
        assert cross_side(OWN, d, t) > 0.0
    assert d.assessments[2].risk is False
    assert [a.target_id for a in d.assessments] == ["h", "s", "far"]


def test_rule8_readily_apparent():
    t = Target("h", 1000.0, 0.0, math.pi, 5.0)
    d = decide(OWN, [t], DecisionSettings(rule8_min_course_change_rad=D(30)))
    assert d.action is Action.AVOID
    assert abs(d.delta_course_rad) >= D(30) - 1e-9 or abs(d.delta_course_rad) <= 1e-3


def test_linearised_model_head_on():
    d = decide(OWN, [Target("h", 1000.0, 0.0, math.pi, 5.0)], DecisionSettings(constraint_model="linearised"))
    assert d.action is Action.AVOID and d.delta_course_rad > 0.0
    # the linearisation under-estimates the needed turn slightly; the exact DCPA is reported honestly
    assert d.assessments[0].dcpa_after_m > 0.8 * R


def test_zero_own_speed():
    own = OwnShip(0.0, 0.0, 0.0, 0.0)
    d = decide(own, [Target("h", 300.0, 0.0, math.pi, 5.0)])
    # stopped, a vessel 60 s away head-on: get under way (a stopped boat cannot turn out of the way)
    assert d.action is Action.AVOID and d.feasible
    assert np.isfinite(d.course_rad) and d.speed_mps > 0.0
    assert d.delta_speed_mps > 0.0 and d.assessments[0].dcpa_after_m >= R - 1e-6


def test_colocated_target_is_defined():
    d = decide(OWN, [Target("c", 0.0, 0.0, D(90), 3.0)])
    assert d.action in (Action.AVOID, Action.EMERGENCY)
    assert d.assessments[0].range_m == 0.0 and np.isfinite(d.course_rad) and np.isfinite(d.cost)


def test_boxed_in_is_emergency_never_an_exception():
    ts = [Target(f"b{k}", 120.0 * math.cos(D(a)), 120.0 * math.sin(D(a)), D(a + 180), 6.0)
          for k, a in enumerate(range(0, 360, 30))]
    d = decide(OWN, ts)
    assert d.action is Action.EMERGENCY and not d.feasible
    # the least-bad manoeuvre is far safer than holding course into the ring (score: clearance /
    # safety radius at the closest approach; test_emergency_quality checks it against a full grid)
    hold = build_problem(OWN, ts, DecisionSettings()).fitness.safety_score(np.zeros((1, 2)))[0]
    assert d.extra["safety_score"] > 2.0 * hold and d.extra["safety_score"] > 0.3
    assert any(a.binding for a in d.assessments)


def test_many_targets():
    rng = np.random.default_rng(3)
    ts = [Target(str(i), rng.uniform(-3000, 3000), rng.uniform(-3000, 3000), rng.uniform(0, 6.28),
                 rng.uniform(0, 8), rng.choice([0.0, 50.0]), 10.0) for i in range(300)]
    d = decide(OWN, ts)
    assert len(d.assessments) == 300 and np.isfinite(d.cost)
    assert [a.target_id for a in d.assessments] == [str(i) for i in range(300)]
    # the action follows from the risk picture: a give-way threat -> avoid (feasible here), clear of
    # every threat after the manoeuvre
    p = build_problem(OWN, ts, DecisionSettings())
    assert p.needs_action
    assert d.action is Action.AVOID and d.feasible
    for a, actor in zip(d.assessments, p.actor):
        if actor:
            assert a.dcpa_after_m >= R - 1e-6 or a.tcpa_after_s < 0.0


def test_deterministic_with_seed():
    ts = [Target("h", 1000.0, 30.0, math.pi, 5.0), Target("s", 500.0, 500.0, D(265), 4.0)]
    a, b = decide(OWN, ts), decide(OWN, ts)
    assert (a.course_rad, a.speed_mps, a.cost, a.optimizer.nfev) == (b.course_rad, b.speed_mps, b.cost, b.optimizer.nfev)


@pytest.mark.parametrize("seed", range(16))
def test_close_to_brute_force_grid_and_never_worse_than_sweep(seed):
    """Seeds 0-11: 1-7 converging targets; 12-15: a ring of 12-15 vessels closing in from 60-160 m
    (boxed in, EMERGENCY: the least-bad manoeuvre is at least as safe as the fine grid's safest point)."""
    rng = np.random.default_rng(seed)
    own = OwnShip(0.0, 0.0, rng.uniform(0, 2 * math.pi), rng.uniform(1, 8))
    ts = []
    crowd = seed >= 12
    for i in range(int(rng.integers(12, 16)) if crowd else 0):   # a ring closing in from 60-160 m
        r, a = rng.uniform(60.0, 160.0), rng.uniform(0, 2 * math.pi)
        ts.append(Target(f"r{i}", r * math.cos(a), r * math.sin(a), (a + math.pi + rng.normal(0, 0.2)) % (2 * math.pi),
                         rng.uniform(3, 8)))
    for i in range(0 if crowd else int(rng.integers(1, 8))):
        tc, vt, ct = rng.uniform(30, 250), rng.uniform(0, 8), rng.uniform(0, 2 * math.pi)
        ux, uy = velocity_xy(own.course_rad, own.speed_mps)
        vx, vy = velocity_xy(ct, vt)
        off = rng.normal(0, 40, 2)
        ts.append(Target(str(i), (uy - vy) * tc + off[1], (ux - vx) * tc + off[0], ct, vt))
    eq23 = DecisionSettings(course_alone_max_rad=0.0)     # the paper's Eq 23 alone (no Rule 8(b) preference)
    d = decide(own, ts, eq23)
    p = build_problem(own, ts, eq23)
    if not p.needs_action:   # nothing to give way to: course and speed unchanged, at no cost
        assert d.action is (Action.STAND_ON if np.any(p.standon) else Action.KEEP)
        assert (d.delta_course_rad, d.delta_speed_mps, d.cost) == (0.0, 0.0, 0.0)
        return
    # (no seed here is one where holding course already clears: KEEP would fail this; that case is
    # test_memory's test_no_takeover_when_doing_nothing_already_clears)
    assert d.action is (Action.AVOID if d.feasible else Action.EMERGENCY)
    G = fine_grid(p.bounds)
    f = p.fitness(G)
    grid_feasible = bool(f.min() < p.fitness.P0)
    assert d.feasible == grid_feasible
    if d.feasible:
        assert d.cost <= f.min() + 0.01
        assert d.cost <= d.extra["sweep_cost"] + 1e-12
    else:
        assert crowd
        assert d.extra["safety_score"] >= p.fitness.safety_score(G).max() - 1e-3


@pytest.mark.parametrize("seed", list(range(12)) + [14, 29, 128, 171])   # 14, 29: the Eq 23 optimum is a speed
#   change alone; 128, 171: no course alteration alone clears
def test_course_alone_is_the_smallest_clearing_course_alteration(seed):
    """Rule 8(b): with the default settings a manoeuvre at ordinary speed is a course alteration alone
    whenever one of <= 60 deg clears every constraint, and it is the smallest such (oracle: every
    smaller course-only alteration on a 0.5 deg grid fails a constraint)."""
    rng = np.random.default_rng(100 + seed)
    own = OwnShip(0.0, 0.0, rng.uniform(0, 2 * math.pi), rng.uniform(3, 8))
    ts = []
    for i in range(int(rng.integers(1, 5))):
        tc, vt, ct = rng.uniform(60, 250), rng.uniform(0, 8), rng.uniform(0, 2 * math.pi)
        ux, uy = velocity_xy(own.course_rad, own.speed_mps)
        vx, vy = velocity_xy(ct, vt)
        off = rng.normal(0, 30, 2)
        ts.append(Target(str(i), (uy - vy) * tc + off[1], (ux - vx) * tc + off[0], ct, vt))
    d = decide(own, ts)
    p = build_problem(own, ts, DecisionSettings())
    dc = np.arange(0.5, 60.01, 0.5)
    viol = {}
    for a in dc:
        for sgn in (1, -1):
            viol[sgn * a] = float(p.fitness.violation(np.array([[0.0, D(sgn * a)]]))[0])
    ok = [a for a, v in viol.items() if v <= 0.0]
    if not p.needs_action:     # seeds 2, 6, 8: only stand-on vessels: course and speed held, no manoeuvre
        assert d.action is Action.STAND_ON and np.any(p.standon)
        assert (d.delta_course_rad, d.delta_speed_mps) == (0.0, 0.0)
        return
    if d.action is Action.KEEP:     # seed 1: holding course and speed already clears every constraint
        assert p.fitness(np.zeros((1, 2)))[0] == 0.0 and (d.delta_course_rad, d.delta_speed_mps) == (0.0, 0.0)
        return
    assert d.action is Action.AVOID
    if not ok:      # seeds 128, 171: no course alteration alone of <= 60 deg clears: the speed changes too
        assert d.delta_speed_mps != 0.0 or abs(math.degrees(d.delta_course_rad)) > 60.0
        assert "eq23_x" not in d.extra
        return
    assert d.delta_speed_mps == 0.0
    if "eq23_x" in d.extra:     # the Eq 23 optimum it replaced is logged: the paper's answer
        d0 = decide(own, ts, DecisionSettings(course_alone_max_rad=0.0))
        assert d.extra["eq23_x"] == pytest.approx((d0.delta_speed_mps, d0.delta_course_rad), abs=1e-9)
    best = min(abs(a) for a in ok)
    assert abs(math.degrees(d.delta_course_rad)) <= best + 1e-6
    assert float(p.fitness.violation(np.array([[0.0, d.delta_course_rad]]))[0]) <= 0.0


def test_numpy_fallback_gives_the_same_decision(monkeypatch, numpy_path):
    ts = [Target("h", 1000.0, 30.0, math.pi, 5.0), Target("s", 500.0, 500.0, D(265), 4.0)]
    d1 = decide(OWN, ts)
    numpy_path()
    d2 = decide(OWN, ts)
    assert d2.action is d1.action
    assert d2.cost == pytest.approx(d1.cost, abs=1e-6)


@pytest.mark.parametrize("make, field", [
    (lambda: decide(OwnShip(0, 0, 0, float("nan")), []), "own_ship.speed_mps"),
    (lambda: decide(OwnShip(0, 0, 0, -1.0), []), "own_ship.speed_mps"),
    (lambda: decide(OwnShip(0, 0, float("inf"), 1.0), []), "own_ship.course_rad"),
    (lambda: decide(OWN, [Target("a", 0, 0, 0, 1), Target("b", 10, 10, 0, 1, 10.0, -2.0)]), "targets[1].beam_m"),
    (lambda: decide(OWN, [Target("a", float("nan"), 0, 0, 1)]), "targets[0].north_m"),
    (lambda: decide(OWN, [Target("a", 0, 0, 0, -3)]), "targets[0].speed_mps"),
    (lambda: decide(OWN, [], DecisionSettings(profile="navy")), "settings.profile"),
    (lambda: decide(OWN, [], DecisionSettings(constraint_model="fuzzy")), "settings.constraint_model"),
    (lambda: decide(OWN, [], DecisionSettings(safety_radius_m=-5.0)), "settings.safety_radius_m"),
    (lambda: decide(OWN, [], DecisionSettings(max_speed_mps=0.0)), "settings.max_speed_mps"),
    (lambda: decide(OWN, [], DecisionSettings(max_course_change_rad=4.0)), "settings.max_course_change_rad"),
    (lambda: decide(OWN, [], DecisionSettings(method="ga")), "settings.method"),
    (lambda: decide(OWN, [], DecisionSettings(population=2)), "settings.population"),
    (lambda: decide(OWN, [], DecisionSettings(k2=float("nan"))), "settings.k2"),
])
def test_value_error_names_the_field(make, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        make()


@pytest.mark.parametrize("method", ["cs", "pso"])
def test_other_optimizers(method):
    d = decide(OWN, [Target("h", 1000.0, 0.0, math.pi, 5.0)], DecisionSettings(method=method))
    assert d.action is Action.AVOID and d.optimizer.method == method and d.delta_course_rad > 0.0


def test_warmup_runs():
    """warmup() leaves every kernel a decision uses compiled (or loaded from the cache), for both
    the normal and the emergency path, so the first real decision compiles nothing."""
    from service.decision import warmup
    assert warmup() > 0.0
    if _kernels.HAVE_NUMBA:
        for name in ("exact_penalised", "safety", "emergency", "cuckoo_block"):
            assert getattr(_kernels, name).signatures, name
        from service.decision import _setup_kernel      # setup (assess, classify) is compiled into setup_flags
        assert _setup_kernel.setup_flags.signatures and _setup_kernel.actors.signatures
