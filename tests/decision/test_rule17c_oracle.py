"""Rule 17(c) on the way back to the leg (service.decision.rule17c), against an independent oracle.

The oracle is written from the rule and the documented conditions of ``port_return_waits`` (its
docstring; docs/decision.md "Session 11, second part"), not from the code: the CPA by the
cross-product formula (DCPA = |r x w| / |w| before the CPA, the present range at or after it; TCPA 0
with no relative motion), the port alteration and the own port side by the sign of a cross product
(not by wrapped angle differences), the crossing sector by the angle between the two course vectors.
Random scenes come from a seeded numpy Generator, built around the wait's geometry (a vessel's CPA at
the mission velocity placed at a chosen TCPA and DCPA), so that both answers are common.  Then each
condition is checked at its edge: a return exactly 5 deg to port, a vessel exactly at the
not-under-way speed, dead ahead, on the crossing sector's edges, at the in-extremis window's and the
TCPA gate's ends, exactly TURN_S past her CPA, exactly on the close-quarters line, passed equally close
by both courses; and a vessel that does not count listed before one that does (it must not end the
search).  Where an edge is a floating-point equality the settings are chosen so that the threshold is
exactly the computed value (the CPA itself is checked against the oracle first).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from service.decision import DecisionSettings, OwnShip, Target
from service.decision import colregs
from service.decision.rule17c import (
    CLOSE_QUARTERS_MARGIN_FRAC, CLOSE_QUARTERS_R, CROSSING_MIN_RAD, PORT_RETURN_MIN_RAD,
    TURN_S, _cpa, port_return_waits,
)

D = math.radians
S = DecisionSettings(rule8_min_course_change_rad=D(33.0), safety_radius_m=60.0)
NUW = colregs.NOT_UNDER_WAY_SPEED_MPS


# ----------------------------------------------------------------------------------------- the oracle

def _vel(course_rad: float, speed: float) -> np.ndarray:
    return np.array([speed * math.cos(course_rad), speed * math.sin(course_rad)])   # (north, east)


def _cross(a, b) -> float:
    """z of a x b in the (north, east) plane: > 0 when b is clockwise (to starboard) of a."""
    return float(a[0] * b[1] - a[1] * b[0])


def o_cpa(own: OwnShip, t: Target) -> tuple[float, float]:
    """(DCPA, TCPA) at constant velocities: the least distance over t >= 0."""
    r = np.array([t.north_m - own.north_m, t.east_m - own.east_m])
    w = _vel(t.course_rad, t.speed_mps) - _vel(own.course_rad, own.speed_mps)
    s2 = float(w @ w)
    rng = float(math.sqrt(r @ r))
    if s2 < 1e-12:
        return rng, 0.0                                   # no relative motion: the range stays
    tc = -float(r @ w) / s2
    if tc <= 0.0:
        return rng, tc                                    # at or past her CPA: now is the closest
    return abs(_cross(r, w)) / math.sqrt(s2), tc


def o_limit(settings: DecisionSettings) -> float:
    return 4.0 * 1.1 * settings.safety_radius_m           # close quarters 4 R, the wait 10 % before it


def o_waits(mission: OwnShip, back: OwnShip, targets, settings: DecisionSettings, actual=None) -> bool:
    um, ub = _vel(mission.course_rad, 1.0), _vel(back.course_rad, 1.0)
    alteration = math.atan2(_cross(um, ub), float(um @ ub))          # > 0 to starboard
    if not targets or alteration >= -D(5.0):
        return False                                                  # no port alteration of more than 5 deg
    limit = o_limit(settings)
    waits = False
    for t in targets:
        if t.speed_mps < NUW:
            continue                                                  # not under way (Rule 3(i))
        dm, tm = o_cpa(mission, t)
        db, tb = o_cpa(back, t)
        if dm < limit and dm < db and 0.0 < tm <= settings.tcpa_threshold_s:
            return False                                              # waiting brings another one nearer
        r = np.array([t.north_m - mission.north_m, t.east_m - mission.east_m])
        side = _cross(um, r)
        on_port = side < 0.0 or (side == 0.0 and float(um @ r) < 0.0)   # dead astern: relative 180
        between = math.degrees(math.acos(max(-1.0, min(1.0, float(um @ _vel(t.course_rad, 1.0))))))
        crossing = 45.0 < between                # crossing (Rule 17(c)) or meeting head-on (Rule 14(a))
        w = settings.in_extremis_tcpa_s
        before = 0.0 < tm <= w or (-TURN_S < tm <= 0.0 and 0.0 < tb <= w)
        if actual is not None and o_cpa(actual, t)[1] <= -TURN_S:
            continue
        if on_port and crossing and before and db < limit and db < dm:
            waits = True
    return waits


# ------------------------------------------------------------------------------------------ scenes

def target_for(own: OwnShip, course_rad: float, speed: float, tcpa: float, dcpa: float, side: float,
               tid: str = "t") -> Target:
    """A vessel whose CPA from ``own`` (its velocity) is ``dcpa`` m at ``tcpa`` s (side +-1: which side
    of the relative track)."""
    w = _vel(course_rad, speed) - _vel(own.course_rad, own.speed_mps)
    n = math.hypot(*w)
    if n < 1e-9:
        w, n = np.array([1.0, 0.0]), 1.0
    perp = np.array([-w[1], w[0]]) / n
    r = -w * tcpa + side * dcpa * perp
    return Target(tid, own.north_m + float(r[0]), own.east_m + float(r[1]), course_rad % (2 * math.pi), speed)


def scene(rng: np.random.Generator, n_targets: int | None = None, port_only: bool = False):
    own = OwnShip(float(rng.uniform(-2000, 2000)), float(rng.uniform(-2000, 2000)),
                  float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(2.0, 6.0)))
    alter = -rng.uniform(6.0, 70.0) if (port_only or rng.random() < 0.75) else rng.uniform(-4.9, 40.0)
    back = dataclasses.replace(own, course_rad=(own.course_rad + D(alter)) % (2 * math.pi))
    targets = []
    for i in range(n_targets or int(rng.integers(1, 4))):
        rel = rng.uniform(30.0, 180.0) * (1 if rng.random() < 0.5 else -1)
        speed = float(rng.choice([rng.uniform(0.5, 7.0), rng.uniform(0.0, 0.5)], p=[0.9, 0.1]))
        targets.append(target_for(own, own.course_rad + D(rel), speed, float(rng.uniform(-40.0, 90.0)),
                                  float(rng.uniform(0.0, 420.0)), float(rng.choice([-1.0, 1.0])), f"t{i}"))
    actual = None
    if rng.random() < 0.3:
        actual = dataclasses.replace(own, course_rad=(own.course_rad + D(rng.uniform(-10.0, 80.0))) % (2 * math.pi))
    return own, back, targets, actual


def find(seed: int, pred, n_targets=1, port_only=True, tries=200000):
    """The first seeded scene for which ``pred(own, back, targets, actual)`` holds (by the oracle)."""
    rng = np.random.default_rng(seed)
    for _ in range(tries):
        sc = scene(rng, n_targets, port_only)
        if pred(*sc):
            return sc
    raise AssertionError("no scene found")


def waiter(own, back, ts, actual):
    return actual is None and o_waits(own, back, ts, S)


def _rot(sc, ang: float, dn: float, de: float):
    """The same scene turned by ``ang`` about the origin and moved by (dn, de)."""
    c, s = math.cos(ang), math.sin(ang)

    def p(n, e):
        return c * n - s * e + dn, s * n + c * e + de

    def own(o):
        if o is None:
            return None
        n, e = p(o.north_m, o.east_m)
        return dataclasses.replace(o, north_m=n, east_m=e, course_rad=(o.course_rad + ang) % (2 * math.pi))

    mission, back, ts, actual = sc
    ts2 = []
    for t in ts:
        n, e = p(t.north_m, t.east_m)
        ts2.append(dataclasses.replace(t, north_m=n, east_m=e, course_rad=(t.course_rad + ang) % (2 * math.pi)))
    return own(mission), own(back), ts2, own(actual)


# ----------------------------------------------------------------------------------- the CPA oracle

def test_cpa_matches_the_cross_product_oracle_on_random_geometry():
    rng = np.random.default_rng(17)
    seen_past = seen_slow = 0
    for i in range(3000):
        own = OwnShip(float(rng.uniform(-3000, 3000)), float(rng.uniform(-3000, 3000)),
                      float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(0.0, 8.0)))
        if i % 3 == 0:       # slow relative motion (|w| below 1 m/s)
            c = own.course_rad + rng.uniform(-0.2, 0.2)
            t = Target("t", own.north_m + rng.uniform(-800, 800), own.east_m + rng.uniform(-800, 800), c % (2 * math.pi),
                       max(0.0, own.speed_mps + float(rng.uniform(-0.6, 0.6))))
        else:
            t = Target("t", own.north_m + rng.uniform(-800, 800), own.east_m + rng.uniform(-800, 800),
                       float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(0.0, 8.0)))
        d, tc = _cpa(own, t)
        od, otc = o_cpa(own, t)
        assert d == pytest.approx(od, abs=1e-6, rel=1e-9)
        assert tc == pytest.approx(otc, abs=1e-6, rel=1e-9)
        seen_past += otc < 0
        seen_slow += float(np.hypot(*(_vel(t.course_rad, t.speed_mps) - _vel(own.course_rad, own.speed_mps)))) < 1.0
    assert seen_past > 500 and seen_slow > 500


def test_cpa_is_the_least_distance_over_the_future():
    """By sampling: the DCPA is the least distance at t >= 0, reached at max(TCPA, 0)."""
    rng = np.random.default_rng(18)
    ts = np.linspace(0.0, 600.0, 60001)
    for _ in range(200):
        own = OwnShip(float(rng.uniform(-500, 500)), float(rng.uniform(-500, 500)), float(rng.uniform(0, 7)), float(rng.uniform(0, 6)))
        t = Target("t", float(rng.uniform(-500, 500)), float(rng.uniform(-500, 500)), float(rng.uniform(0, 7)), float(rng.uniform(0, 6)))
        r = np.array([t.north_m - own.north_m, t.east_m - own.east_m])
        w = _vel(t.course_rad, t.speed_mps) - _vel(own.course_rad, own.speed_mps)
        dist = np.hypot(r[0] + w[0] * ts, r[1] + w[1] * ts)
        d, tc = _cpa(own, t)
        if tc > 550.0:
            continue
        assert d <= dist.min() + 1e-9 and d == pytest.approx(dist.min(), abs=0.05)
        if tc < 0:
            assert d == pytest.approx(math.hypot(*r))        # past her CPA: the present range


def test_cpa_without_relative_motion_is_the_range_now():
    own = OwnShip(120.0, -340.0, D(33.0), 4.0)
    t = Target("same", 420.0, -40.0, D(33.0), 4.0)           # same course and speed: no relative motion
    d, tc = _cpa(own, t)
    assert d == pytest.approx(math.hypot(300.0, 300.0)) and tc == 0.0
    # two vessels stopped
    d, tc = _cpa(dataclasses.replace(own, speed_mps=0.0), dataclasses.replace(t, speed_mps=0.0))
    assert d == pytest.approx(math.hypot(300.0, 300.0)) and tc == 0.0


def test_cpa_past_is_the_range_now():
    own = OwnShip(50.0, 70.0, 0.0, 5.0)
    t = Target("astern", -150.0, 70.0, 0.0, 2.0)             # dead astern, slower: drawing away
    d, tc = _cpa(own, t)
    assert tc == pytest.approx(-200.0 / 3.0) and d == pytest.approx(200.0)
    t = Target("abeam", 50.0, -30.0, D(90.0), 0.2)           # 0.8 s before her CPA: almost the range
    d, tc = _cpa(own, t)
    od, otc = o_cpa(own, t)
    assert 0.0 < tc < 1.0 and d == pytest.approx(od) and tc == pytest.approx(otc)


# ------------------------------------------------------------------------- the rule, on random scenes

def test_port_return_waits_matches_the_oracle_on_random_scenes():
    rng = np.random.default_rng(1717)
    yes = no = 0
    for _ in range(6000):
        sc = scene(rng)
        exp = o_waits(*sc[:3], S, sc[3])
        got = port_return_waits(sc[0], sc[1], sc[2], S, sc[3])
        assert got is exp, sc
        yes += exp
        no += not exp
    assert yes > 300 and no > 3000


def test_no_port_alteration_never_waits():
    """Rule 17(c) is about altering course to port: a return to starboard, or within 5 deg of the
    mission course, never waits, whatever the vessels (the same scenes with a port return do)."""
    rng = np.random.default_rng(5)
    hits = 0
    for _ in range(4000):
        own, back, ts, actual = scene(rng, port_only=True)
        if not o_waits(own, back, ts, S):
            continue
        hits += 1
        for alter in (-4.9, -2.0, 0.0, 3.0, 4.9, 5.1, 30.0, 90.0):
            b = dataclasses.replace(own, course_rad=(own.course_rad + D(alter)) % (2 * math.pi))
            assert port_return_waits(own, b, ts, S) is False
    assert hits > 100
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    assert port_return_waits(own, dataclasses.replace(own, course_rad=D(300.0)), [], S) is False


def test_the_answer_does_not_depend_on_the_frame():
    """Turned and moved as a whole, the scene gives the same answer."""
    rng = np.random.default_rng(6)
    yes = 0
    for _ in range(1500):
        sc = scene(rng)
        exp = port_return_waits(sc[0], sc[1], sc[2], S, sc[3])
        yes += exp
        for _k in range(2):
            sc2 = _rot(sc, float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(-5e3, 5e3)), float(rng.uniform(-5e3, 5e3)))
            assert port_return_waits(sc2[0], sc2[1], sc2[2], S, sc2[3]) is exp
    assert yes > 50


# --------------------------------------------------------------- one vessel that does not count first

def _skip_then_wait(make_skipped):
    own, back, ts, _ = find(101, waiter)
    w = ts[0]
    skipped = make_skipped(own, back, w)
    assert not o_waits(own, back, [skipped], S)
    assert o_waits(own, back, [skipped, w], S)
    return own, back, skipped, w


def test_a_vessel_not_under_way_listed_first_does_not_end_the_search():
    own, back, sk, w = _skip_then_wait(lambda own, back, w: dataclasses.replace(w, target_id="nuw", speed_mps=0.1))
    assert port_return_waits(own, back, [sk, w], S) is True


def test_a_vessel_on_the_starboard_side_listed_first_does_not_end_the_search():
    def stbd(own, back, w):      # abeam to starboard, far, on the mission course: no nearer pass
        return Target("stbd", own.north_m + 3000.0 * math.cos(own.course_rad + D(90)),
                      own.east_m + 3000.0 * math.sin(own.course_rad + D(90)), own.course_rad, own.speed_mps)
    own, back, sk, w = _skip_then_wait(stbd)
    assert port_return_waits(own, back, [sk, w], S) is True


def test_a_vessel_on_a_parallel_course_listed_first_does_not_end_the_search():
    def par(own, back, w):       # abeam to port, far, same course and speed: not crossing
        return Target("par", own.north_m + 3000.0 * math.cos(own.course_rad - D(90)),
                      own.east_m + 3000.0 * math.sin(own.course_rad - D(90)), own.course_rad, own.speed_mps)
    own, back, sk, w = _skip_then_wait(par)
    assert port_return_waits(own, back, [sk, w], S) is True


def test_a_vessel_long_before_her_cpa_listed_first_does_not_end_the_search():
    def early(own, back, w):     # crossing from port, on the port beam, 5 min off her CPA
        return target_for(own, own.course_rad + D(90.0), 4.0, 250.0, 2000.0, -1.0, "early")
    own, back, sk, w = _skip_then_wait(early)
    assert port_return_waits(own, back, [sk, w], S) is True


def test_a_vessel_past_on_the_course_steered_listed_first_does_not_end_the_search():
    """``actual``: one vessel whose CPA on the course being steered is long past is skipped, the next
    one (still before it) is waited for."""
    rng = np.random.default_rng(7)
    for _ in range(200000):
        own, back, ts, _ = scene(rng, 2, True)
        actual = dataclasses.replace(own, course_rad=(own.course_rad + D(float(rng.uniform(20, 80)))) % (2 * math.pi))
        a, b = ts
        if (o_waits(own, back, [a], S) and o_waits(own, back, [b], S)
                and o_cpa(actual, a)[1] < -TURN_S - 1 and o_cpa(actual, b)[1] > -TURN_S + 1
                and o_waits(own, back, [a, b], S, actual)):
            break
    else:
        raise AssertionError("no scene")
    assert port_return_waits(own, back, [a], S, actual) is False
    assert port_return_waits(own, back, [a, b], S, actual) is True
    assert port_return_waits(own, back, [b, a], S, actual) is True


# ------------------------------------------------------------------------------------------ the edges

def test_a_return_of_5_deg_to_port_is_no_port_alteration():
    """More than 5 deg to port is a port alteration; 4.99 deg is not (exactly 5 deg is not a value
    wrap_pi can give for a course difference: fl(x + pi) - pi never equals -radians(5))."""
    own, _, ts, _ = find(102, lambda o, b, ts, a: a is None and all(
        o_waits(o, dataclasses.replace(o, course_rad=(o.course_rad - D(x)) % (2 * math.pi)), ts, S) for x in (5.01, 5.5)))
    for deg, exp in ((5.01, True), (5.5, True), (4.99, False), (0.0, False)):
        b = dataclasses.replace(own, course_rad=(own.course_rad - D(deg)) % (2 * math.pi))
        assert port_return_waits(own, b, ts, S) is exp


def test_a_vessel_at_the_not_under_way_speed_is_under_way():
    """Rule 3(i) as colregs classifies it: below NOT_UNDER_WAY_SPEED_MPS is not under way."""
    own, back, ts, _ = find(103, lambda o, b, ts, a: a is None and o_waits(o, b, [dataclasses.replace(ts[0], speed_mps=NUW)], S)
                            and ts[0].speed_mps < 1.0)
    # rebuilt at exactly that speed with the same CPA geometry
    t = dataclasses.replace(ts[0], speed_mps=NUW)
    assert port_return_waits(own, back, [t], S) is True
    assert port_return_waits(own, back, [dataclasses.replace(t, speed_mps=math.nextafter(NUW, 0.0))], S) is False


def test_a_vessel_dead_ahead_is_not_on_the_port_side():
    """Relative bearing 0 is ahead, not 180-360: a vessel crossing from starboard dead ahead is Rule 15's."""
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    back = dataclasses.replace(own, course_rad=D(319.0))
    t = Target("ahead", 300.0, 0.0, D(270.0), 3.28)          # dead ahead, crossing to port
    dm, tm = o_cpa(own, t)
    db, tb = o_cpa(back, t)
    assert 0.0 < tm <= S.in_extremis_tcpa_s and db < dm and db < o_limit(S)
    assert port_return_waits(own, back, [t], S) is False
    # a hair to port of ahead she is on the port side (and the return towards her track waits)
    assert port_return_waits(own, back, [dataclasses.replace(t, east_m=-0.5)], S) is True


def test_a_vessel_on_the_starboard_bow_is_not_waited_for():
    """Otherwise every condition holds (a port turn, crossing, near her CPA, nearer on the return,
    within close quarters), but she is on the starboard bow."""
    def pred(o, b, ts, a):
        t = ts[0]
        r = np.array([t.north_m - o.north_m, t.east_m - o.east_m])
        rel = math.degrees(math.atan2(_cross(_vel(o.course_rad, 1.0), r), float(_vel(o.course_rad, 1.0) @ r)))
        if a is not None or not 2.0 < rel < 50.0:
            return False
        # every other condition of the wait holds
        dm, tm = o_cpa(o, t)
        db, tb = o_cpa(b, t)
        ang = math.degrees(math.acos(max(-1, min(1, float(_vel(o.course_rad, 1) @ _vel(t.course_rad, 1))))))
        return (t.speed_mps >= NUW and 45 < ang and 0 < tm <= 60 and db < dm
                and db < o_limit(S) and not (dm < o_limit(S) and dm < db))
    own, back, ts, _ = find(104, pred)
    assert port_return_waits(own, back, ts, S) is False


def _crossing_edge(course_rad: float, seed: int):
    """A scene on mission course 0 where a vessel on exactly ``course_rad`` would be waited for, were
    the sector's edge inside it."""
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    rng = np.random.default_rng(seed)
    for _ in range(200000):
        back = dataclasses.replace(own, course_rad=D(-float(rng.uniform(6.0, 70.0))) % (2 * math.pi))
        t = target_for(own, course_rad, float(rng.uniform(0.5, 7.0)), float(rng.uniform(0.5, 60.0)),
                       float(rng.uniform(0.0, 260.0)), float(rng.choice([-1.0, 1.0])))
        t = dataclasses.replace(t, course_rad=course_rad)
        dm, tm = o_cpa(own, t)
        db, tb = o_cpa(back, t)
        if (_cross(_vel(0.0, 1.0), np.array([t.north_m, t.east_m])) < 0 and 0 < tm <= 60
                and db < dm and db < o_limit(S) and not (dm < o_limit(S) and dm < db)):
            return own, back, t
    raise AssertionError("no scene")


def test_the_crossing_sector_edge_is_not_crossing_and_head_on_is_waited_for():
    """Within 45 deg of the own course is overtaking / overtaken: a vessel on exactly that edge is not
    on a crossing course; just inside it she is.  A vessel meeting us head-on on our port bow (165-180
    deg from the mission course) is waited for too (Rule 14(a): each alters to starboard), up to the
    reciprocal course itself."""
    from service.decision.frames import wrap_pi
    own, back, t = _crossing_edge(CROSSING_MIN_RAD, 41)
    assert abs(wrap_pi(CROSSING_MIN_RAD - 0.0)) == CROSSING_MIN_RAD
    assert port_return_waits(own, back, [t], S) is False
    assert port_return_waits(own, back, [dataclasses.replace(t, course_rad=CROSSING_MIN_RAD + 1e-6)], S) is True
    for k, course_deg in enumerate((-165.0, 170.0, 179.9, 180.0, -179.9)):
        own, back, t = _crossing_edge(D(course_deg) % (2 * math.pi), 42 + k)
        assert port_return_waits(own, back, [t], S) is True, course_deg


def _settings_exact(value: float, field: str) -> DecisionSettings:
    return dataclasses.replace(S, **{field: value})


def test_near_her_cpa_a_fraction_of_a_second_before_it_waits():
    """0 < TCPA: half a second before her CPA at the mission course she is still before it."""
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    rng = np.random.default_rng(43)
    for _ in range(200000):
        back = dataclasses.replace(own, course_rad=D(-float(rng.uniform(6.0, 80.0))) % (2 * math.pi))
        t = target_for(own, D(float(rng.uniform(50, 160))) * rng.choice([-1, 1]), float(rng.uniform(0.5, 7.0)), 0.5,
                       float(rng.uniform(50.0, 260.0)), float(rng.choice([-1.0, 1.0])))
        if o_waits(own, back, [t], S):
            break
    else:
        raise AssertionError("no scene")
    dm, tm = _cpa(own, t)
    db, tb = _cpa(back, t)
    assert 0.0 < tm <= 1.0
    assert port_return_waits(own, back, [t], S) is True


def test_the_in_extremis_window_includes_its_end():
    """TCPA within the window: at exactly ``in_extremis_tcpa_s`` she is within it (at the mission
    velocity, and at the return velocity just past her CPA)."""
    own, back, ts, _ = find(105, waiter)
    t = ts[0]
    tm = _cpa(own, t)[1]
    assert 0.0 < tm
    assert port_return_waits(own, back, [t], _settings_exact(tm, "in_extremis_tcpa_s")) is True
    assert port_return_waits(own, back, [t], _settings_exact(math.nextafter(tm, 0.0), "in_extremis_tcpa_s")) is False
    # just past her CPA at the mission course, before it at the return velocity
    own, back, ts, _ = find(106, lambda o, b, ts, a: waiter(o, b, ts, a) and o_cpa(o, ts[0])[1] < -0.5)
    t = ts[0]
    tb = _cpa(back, t)[1]
    assert -TURN_S < _cpa(own, t)[1] < 0.0 < tb
    assert port_return_waits(own, back, [t], _settings_exact(tb, "in_extremis_tcpa_s")) is True
    assert port_return_waits(own, back, [t], _settings_exact(math.nextafter(tb, 0.0), "in_extremis_tcpa_s")) is False


def test_just_past_her_cpa_at_the_mission_course_and_just_before_it_on_the_return():
    """Within TURN_S past her CPA at the mission velocity, half a second before it at the return
    velocity: the port turn still closes her, wait."""
    rng = np.random.default_rng(44)
    for _ in range(400000):
        own, back, ts, _ = scene(rng, 1, True)
        t = target_for(back, ts[0].course_rad, ts[0].speed_mps, float(rng.uniform(0.05, 1.0)),
                       float(rng.uniform(0.0, 260.0)), float(rng.choice([-1.0, 1.0])))
        tm = o_cpa(own, t)[1]
        if -TURN_S < tm <= 0.0 and o_waits(own, back, [t], S):
            break
    else:
        raise AssertionError("no scene")
    assert 0.0 < _cpa(back, t)[1] <= 1.0
    assert port_return_waits(own, back, [t], S) is True


def test_exactly_turn_s_past_her_cpa_is_past():
    """-TURN_S < TCPA: a vessel exactly a turn's time past her CPA at the mission course is past it
    (the intercept test's (trafficgen 48) allowance is strictly less than TURN_S); on the course
    steered (``actual``) exactly TURN_S past is past too."""
    # exact arithmetic: own north at 5 m/s; the vessel's velocity components are whole numbers
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    vt = None
    for a, b in ((2.0, -3.0), (1.0, 4.0), (2.0, 3.0), (0.0, 4.0), (3.0, -4.0), (1.0, -4.0)):
        c0, s0 = math.atan2(b, a), math.hypot(a, b)
        for i in range(-40, 41):
            c = c0 + i * 1e-16 * max(1.0, abs(c0))
            for j in range(-8, 9):
                s = s0 + j * 2e-16 * s0
                if s * math.cos(c) == a and s * math.sin(c) == b:
                    vt = (c, s, a, b)
                    break
            if vt:
                break
        if vt:
            break
    assert vt is not None
    c, s, a, b = vt
    wn, we = a - 5.0, b
    def scenes():   # placed so that TCPA (mission) = -15 exactly: r = 15 w + k perp(w)
        for k in np.linspace(-30.0, 30.0, 241):
            r = (15.0 * wn - k * we, 15.0 * we + k * wn)
            t = Target("x", r[0], r[1], c, s)
            if _cpa(own, t)[1] != -TURN_S:
                continue
            t_in = dataclasses.replace(t, north_m=r[0] - 0.3 * wn, east_m=r[1] - 0.3 * we)   # 14.7 s past
            for back_deg in range(6, 90):
                back = dataclasses.replace(own, course_rad=D(360.0 - back_deg))
                if o_waits(own, back, [t_in], S) and abs(o_cpa(own, t_in)[1] + 14.7) < 1e-9:
                    yield back, t, t_in

    found = next(scenes(), None)
    assert found is not None
    back, t, t_in = found
    assert port_return_waits(own, back, [t_in], S) is True
    assert port_return_waits(own, back, [t], S) is False


def test_exactly_turn_s_past_on_the_course_steered_is_past():
    actual = OwnShip(0.0, 0.0, 0.0, 5.0)                     # steering 000 at 5 m/s

    def scenes():   # a vessel steering 000 at 2 m/s, 45 m astern: exactly 15 s past her CPA on the course steered
        for mission_deg in range(200, 340):
            m = dataclasses.replace(actual, course_rad=D(mission_deg))
            for east in np.linspace(-300.0, 300.0, 121):
                t = Target("x", -45.0, float(east), 0.0, 2.0)
                assert _cpa(actual, t)[1] == -TURN_S
                for alter in (10, 20, 30, 40, 50):
                    back = dataclasses.replace(m, course_rad=D(mission_deg - alter))
                    if o_waits(m, back, [t], S) and o_waits(m, back, [t], S, dataclasses.replace(actual, north_m=-0.3)):
                        yield m, back, t

    found = next(scenes(), None)
    assert found is not None
    m, back, t = found
    assert port_return_waits(m, back, [t], S) is True
    assert port_return_waits(m, back, [t], S, actual) is False                                    # exactly 15 s past
    assert port_return_waits(m, back, [t], S, dataclasses.replace(actual, north_m=-0.3)) is True  # 14.9 s past


def test_the_close_quarters_line_with_its_margin():
    """The wait is for a return that would bring her within close quarters (4 R) + 10 %: DCPA below
    that line waits, on it or beyond does not; the line is 4.4 R (not 4 R / 1.1, 4 R x 0.9, 8.4 R)."""
    own, back, ts, _ = find(107, waiter)
    t = ts[0]
    db = _cpa(back, t)[0]

    def with_r(r):
        return dataclasses.replace(S, safety_radius_m=r)

    assert port_return_waits(own, back, [t], with_r(db / (4.0 * 1.05))) is True    # 4.4 R > DCPA > 4 R
    assert port_return_waits(own, back, [t], with_r(db / (4.0 * 1.5))) is False    # DCPA 6 R: far
    # exactly on the line: not below it
    r = db / (CLOSE_QUARTERS_R * (1.0 + CLOSE_QUARTERS_MARGIN_FRAC))
    for _ in range(50):
        lim = CLOSE_QUARTERS_R * r * (1.0 + CLOSE_QUARTERS_MARGIN_FRAC)
        if lim == db:
            break
        r = math.nextafter(r, math.inf if lim < db else 0.0)
    assert CLOSE_QUARTERS_R * r * (1.0 + CLOSE_QUARTERS_MARGIN_FRAC) == db
    assert port_return_waits(own, back, [t], with_r(r)) is False
    assert port_return_waits(own, back, [t], with_r(math.nextafter(r, math.inf))) is True


def _nearer_on_the_leg(seed, pred_extra=lambda dm, tm, db: True):
    """(own, back, waiter, other): ``other`` is a vessel that the parallel leg passes nearer than the
    return does, within close quarters and the TCPA gate."""
    def pred(o, b, ts, a):
        if a is not None or not o_waits(o, b, [ts[0]], S):
            return False
        dm, tm = o_cpa(o, ts[1])
        db, _ = o_cpa(b, ts[1])
        return dm < db and 0.0 < tm <= S.tcpa_threshold_s and pred_extra(dm, tm, db)
    own, back, ts, _ = find(seed, pred, n_targets=2)
    return own, back, ts[0], ts[1]


def test_the_nearer_pass_on_the_leg_for_another_vessel_cancels_the_wait():
    own, back, w, other = _nearer_on_the_leg(108, lambda dm, tm, db: dm < o_limit(S) - 1.0)
    assert port_return_waits(own, back, [w], S) is True
    assert port_return_waits(own, back, [w, other], S) is False
    assert port_return_waits(own, back, [other, w], S) is False


def _exact_r(d: float) -> float | None:
    """A safety radius whose close-quarters line (4 R x 1.1, as the settings make it) is exactly ``d``."""
    r0 = d / (CLOSE_QUARTERS_R * (1.0 + CLOSE_QUARTERS_MARGIN_FRAC))
    r = r0
    for _ in range(8):
        r = math.nextafter(r, 0.0)
    for _ in range(17):
        if CLOSE_QUARTERS_R * r * (1.0 + CLOSE_QUARTERS_MARGIN_FRAC) == d:
            return r
        r = math.nextafter(r, math.inf)
    return None


def _second_vessel(own, seed: int, tcpa_s: tuple[float, float], dcpa_max_m: float, accept, tries: int = 400000):
    """(o2, answer): the first drawn vessel ``o2`` (any course, 0.5-7 m/s, TCPA in ``tcpa_s``, DCPA up
    to ``dcpa_max_m`` on either side of the own ship) that ``accept(o2)`` answers truthily."""
    rng = np.random.default_rng(seed)
    for _ in range(tries):
        o2 = target_for(own, float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(0.5, 7.0)), float(rng.uniform(*tcpa_s)),
                        float(rng.uniform(0.0, dcpa_max_m)), float(rng.choice([-1.0, 1.0])), "o2")
        answer = accept(o2)
        if answer:
            return o2, answer
    raise AssertionError("no scene")


def test_the_nearer_pass_on_the_leg_counts_within_close_quarters_only():
    own, back, w, other = _nearer_on_the_leg(109, lambda dm, tm, db: dm > o_limit(S) + 1.0)
    assert port_return_waits(own, back, [other, w], S) is True
    # the line exactly (R such that 4.4 R is her DCPA on the leg): not within, the wait stands
    def exact_line(o2):
        dm, tm2 = _cpa(own, o2)
        db, _ = _cpa(back, o2)
        r = _exact_r(dm) if dm < db and 0 < tm2 <= S.tcpa_threshold_s else None
        return r if r is not None and o_waits(own, back, [w], dataclasses.replace(S, safety_radius_m=r)) else None

    o2, r = _second_vessel(own, 113, (1.0, 250.0), 280.0, exact_line)
    st = dataclasses.replace(S, safety_radius_m=r)
    assert port_return_waits(own, back, [o2, w], st) is True
    assert port_return_waits(own, back, [o2, w], dataclasses.replace(st, safety_radius_m=math.nextafter(r, math.inf))) is False


def test_the_nearer_pass_on_the_leg_counts_within_the_tcpa_gate():
    """Before her CPA and within the TCPA gate (0 < TCPA <= tcpa_threshold_s): at the gate's end
    she counts, a fraction of a second before her CPA she counts; past it (or beyond the gate) not."""
    own, back, w, other = _nearer_on_the_leg(110, lambda dm, tm, db: dm < o_limit(S) - 1.0 and tm > 1.0)
    tm = _cpa(own, other)[1]
    assert port_return_waits(own, back, [other, w], _settings_exact(tm, "tcpa_threshold_s")) is False
    assert port_return_waits(own, back, [other, w], _settings_exact(math.nextafter(tm, 0.0), "tcpa_threshold_s")) is True
    # half a second before her CPA on the leg
    def just_before_cpa(o2):
        dm, tm2 = o_cpa(own, o2)
        db, _ = o_cpa(back, o2)
        return dm < db and dm < o_limit(S) and 0 < tm2 <= 1.0

    o2, _ = _second_vessel(own, 111, (0.05, 1.0), 250.0, just_before_cpa)
    assert port_return_waits(own, back, [o2, w], S) is False


def test_passed_equally_close_by_both_courses_is_no_nearer():
    """Mirror geometry (mission 060, return 300, a vessel on the 000 line steering 000): both courses
    pass her exactly equally close.  The return is not nearer (no wait for her), and the parallel
    leg is not the nearer pass either (no cancelling of another vessel's wait)."""
    own = OwnShip(0.0, 0.0, D(60.0), 5.0)
    back = dataclasses.replace(own, course_rad=D(-60.0))
    t = Target("eq", 200.0, 0.0, 0.0, 1.0)
    dm, tm = _cpa(own, t)
    db, tb = _cpa(back, t)
    assert dm == db and tm == tb and 0.0 < tm <= S.in_extremis_tcpa_s and dm < o_limit(S)
    assert port_return_waits(own, back, [t], S) is False
    # a waiter for the same mission and return
    rng = np.random.default_rng(112)
    for _ in range(400000):
        w = target_for(own, own.course_rad + D(float(rng.uniform(30, 180)) * rng.choice([-1, 1])), float(rng.uniform(0.5, 7.0)),
                       float(rng.uniform(-15.0, 60.0)), float(rng.uniform(0.0, 260.0)), float(rng.choice([-1.0, 1.0])), "w")
        if o_waits(own, back, [w], S) and o_waits(own, back, [t, w], S):
            break
    else:
        raise AssertionError("no scene")
    assert port_return_waits(own, back, [t, w], S) is True


def _exact_velocities():
    """(course, speed, a, b) with speed*cos(course) == a and speed*sin(course) == b exactly (whole
    numbers, crossing course 000): with the own ship on 000 at 5 m/s the CPA arithmetic is exact."""
    out = []
    for a, b in ((2.0, -3.0), (1.0, 4.0), (2.0, 3.0), (3.0, -4.0), (1.0, -4.0), (3.0, 4.0), (1.0, -3.0), (2.0, -4.0)):
        c0, s0 = math.atan2(b, a), math.hypot(a, b)
        for i in range(-40, 41):
            c = c0 + i * 1e-16 * max(1.0, abs(c0))
            hit = next((s0 + j * 2e-16 * s0 for j in range(-8, 9)
                        if (s0 + j * 2e-16 * s0) * math.cos(c) == a and (s0 + j * 2e-16 * s0) * math.sin(c) == b), None)
            if hit is not None:
                out.append((c % (2 * math.pi), hit, a, b))
                break
    return out


def _at_her_cpa_on_the_leg(extra):
    """A vessel crossing from port exactly at her CPA for the mission course (TCPA 0: r . w == 0
    exactly), still before it at the return velocity."""
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    for c, s, a, b in _exact_velocities():
        wn, we = a - 5.0, b
        for k in range(1, 80):
            t = Target("cpa", -float(k) * we, float(k) * wn, c, s)      # r = k perp(w): r . w == 0
            if _cpa(own, t)[1] != 0.0 or t.east_m >= 0.0:
                continue
            for back_deg in range(6, 120):
                back = dataclasses.replace(own, course_rad=D(360.0 - back_deg))
                db, tb = o_cpa(back, t)
                if db < o_limit(S) and db < math.hypot(t.north_m, t.east_m) and extra(tb):
                    return own, back, t
    raise AssertionError("no scene")


def test_at_her_cpa_on_the_leg_the_return_velocity_decides():
    """TCPA exactly 0 at the mission velocity: she is at her CPA, not before it; within TURN_S past it,
    so the return's own TCPA decides - within the in-extremis window: wait; beyond it: no wait."""
    own, back, t = _at_her_cpa_on_the_leg(lambda tb: 1.0 < tb <= S.in_extremis_tcpa_s)
    tb = _cpa(back, t)[1]
    assert _cpa(own, t)[1] == 0.0 and 0.0 < tb <= S.in_extremis_tcpa_s
    assert port_return_waits(own, back, [t], S) is True
    short = dataclasses.replace(S, in_extremis_tcpa_s=tb / 2.0)     # her TCPA on the return beyond the window
    assert port_return_waits(own, back, [t], short) is False


def test_before_her_cpa_but_outside_a_short_window_no_wait():
    """The window bounds the mission-course TCPA too: with an in-extremis window of half a second, a
    vessel 0.5-1 s before her CPA at the mission course is outside it (even though the return's TCPA
    is inside): no wait."""
    short = dataclasses.replace(S, in_extremis_tcpa_s=0.5)
    rng = np.random.default_rng(114)
    for _ in range(400000):
        own, back, ts, _ = scene(rng, 1, True)
        t = target_for(back, ts[0].course_rad, max(ts[0].speed_mps, 0.5), float(rng.uniform(0.05, 0.5)),
                       float(rng.uniform(0.0, 260.0)), float(rng.choice([-1.0, 1.0])))
        tm = o_cpa(own, t)[1]
        if 0.55 < tm <= 0.95 and o_waits(own, back, [t], dataclasses.replace(S, in_extremis_tcpa_s=1.0)):
            break
    else:
        raise AssertionError("no scene")
    assert 0.0 < _cpa(back, t)[1] <= 0.5
    assert port_return_waits(own, back, [t], dataclasses.replace(S, in_extremis_tcpa_s=1.0)) is True
    assert port_return_waits(own, back, [t], short) is False


# ------------------------------------------------------------ port_vessel_before_cpa (session 17)

def o_port_vessel_before_cpa(own: OwnShip, targets, s: DecisionSettings, turn: OwnShip | None = None) -> bool:
    """From its docstring: some vessel under way on the own port side (by the cross product of the own
    course and the line of sight) before her CPA (0 < TCPA <= the TCPA gate) with a DCPA inside close
    quarters, at the own velocity or at ``turn``'s."""
    limit = CLOSE_QUARTERS_R * s.safety_radius_m * (1.0 + CLOSE_QUARTERS_MARGIN_FRAC)
    for t in targets:
        if t.speed_mps < NUW:
            continue
        los = np.array([t.north_m - own.north_m, t.east_m - own.east_m])
        if _cross(_vel(own.course_rad, 1.0), los) >= 0.0:
            continue                                      # dead ahead or to starboard
        for v in [own] + ([turn] if turn is not None else []):
            d, tc = o_cpa(v, t)
            if 0.0 < tc <= s.tcpa_threshold_s and d < limit:
                return True
    return False


def test_port_vessel_before_cpa_matches_the_oracle_on_random_scenes():
    from service.decision.rule17c import port_vessel_before_cpa
    rng = np.random.default_rng(17)
    hits = 0
    for _ in range(3000):
        c = rng.uniform(0.0, 2.0 * math.pi)
        own = OwnShip(rng.uniform(-500.0, 500.0), rng.uniform(-500.0, 500.0), c, rng.uniform(0.5, 6.0))
        turn = dataclasses.replace(own, course_rad=c + rng.uniform(-math.pi, math.pi)) if rng.random() < 0.5 else None
        ts = []
        for _k in range(int(rng.integers(0, 3))):
            r, b = rng.uniform(20.0, 800.0), c + rng.uniform(-math.pi, math.pi)
            ts.append(Target("t", own.north_m + r * math.cos(b), own.east_m + r * math.sin(b),
                             rng.uniform(0.0, 2.0 * math.pi), float(rng.choice([0.2, rng.uniform(0.3, 7.0)]))))
        want = o_port_vessel_before_cpa(own, ts, S, turn)
        assert port_vessel_before_cpa(own, ts, S, turn) == want, (own, ts, turn)
        hits += want
    assert hits > 200


def test_port_vessel_before_cpa_at_its_edges():
    """random-0-0232 in its own words: abeam to port at 149 m, at her CPA for the slowed own ship, before
    it at the course back; and each condition exactly at its edge."""
    from service.decision.rule17c import port_vessel_before_cpa
    s = DecisionSettings(safety_radius_m=50.0)           # close quarters 4 x 50 x 1.1 = 220 m
    own = OwnShip(0.0, 0.0, 0.0, 1.25)
    beam = Target("b", 0.0, -149.0, 0.0, 1.25)           # alongside, same velocity: no relative motion
    assert not port_vessel_before_cpa(own, [beam], s)
    back = OwnShip(0.0, 0.0, D(270.0), 5.0)              # the turn to port back towards her
    assert port_vessel_before_cpa(own, [beam], s, back)
    assert not port_vessel_before_cpa(own, [dataclasses.replace(beam, east_m=149.0)], s,
                                      dataclasses.replace(back, course_rad=D(90.0)))   # to starboard: not hers
    ahead = Target("a", 100.0, 0.0, D(180.0), 2.0)       # dead ahead: not on the port side
    assert not port_vessel_before_cpa(own, [ahead], s)
    # she comes up from astern on the port side at 1 m/s, 220 m abeam of the track: DCPA exactly the line
    lim = CLOSE_QUARTERS_R * s.safety_radius_m * (1.0 + CLOSE_QUARTERS_MARGIN_FRAC)   # 220 m, as computed
    w = Target("w", -300.0, -lim, 0.0, 1.0)              # relative velocity (+1, 0) exactly
    still = OwnShip(0.0, 0.0, 0.0, 0.0)
    assert _cpa(still, w) == (lim, 300.0)
    assert not port_vessel_before_cpa(still, [w], s)                      # on the line: not inside
    inside = dataclasses.replace(w, east_m=-219.9)
    assert port_vessel_before_cpa(still, [inside], dataclasses.replace(s, tcpa_threshold_s=300.0))   # TCPA = the gate
    assert not port_vessel_before_cpa(still, [inside], dataclasses.replace(s, tcpa_threshold_s=299.9))
    assert not port_vessel_before_cpa(still, [dataclasses.replace(inside, speed_mps=NUW - 1e-9)], s)
    slow = dataclasses.replace(inside, north_m=-10.0, speed_mps=NUW)       # 0.25 m/s: under way
    assert port_vessel_before_cpa(still, [slow], s)
    abeam = dataclasses.replace(inside, north_m=0.0)                       # at her CPA now (TCPA 0): past
    assert not port_vessel_before_cpa(still, [abeam], s)
    assert port_vessel_before_cpa(still, [abeam, slow], s)                 # the second one counts
