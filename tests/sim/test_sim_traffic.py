"""Kinematic traffic: constant velocity, routes, turn-rate limit, COLREGS give-way target."""

import math

import pytest

from sim.scenario import TargetConfig, Waypoint
from sim.traffic import Traffic, TrafficVessel, cpa


def cfg(**kw):
    base = dict(name="T", mmsi=200000001, north_m=0.0, east_m=0.0, course_deg=0.0, speed_mps=5.0)
    base.update(kw)
    return TargetConfig(**base)


def test_constant_velocity():
    v = TrafficVessel(cfg(course_deg=45.0, speed_mps=4.0))
    for _ in range(200):
        v.step(0.5)
    s = v.state()
    assert s.north_m == pytest.approx(400.0 * math.cos(math.radians(45)), abs=1e-6)
    assert s.east_m == pytest.approx(400.0 * math.sin(math.radians(45)), abs=1e-6)
    assert math.degrees(s.course_rad) == pytest.approx(45.0)


def test_route_is_followed():
    wps = [Waypoint(north_m=300.0, east_m=0.0), Waypoint(north_m=300.0, east_m=300.0), Waypoint(north_m=0.0, east_m=300.0)]
    v = TrafficVessel(cfg(waypoints=wps, length_m=10.0, speed_mps=5.0))
    assert v.cfg.behaviour == "route"
    visited, max_rate = set(), 0.0
    for _ in range(int(400 / 0.1)):
        v.step(0.1)
        max_rate = max(max_rate, abs(v.turn_rate_rps))
        for i, w in enumerate(wps):
            if math.hypot(w.north_m - v.north_m, w.east_m - v.east_m) < 25.0:
                visited.add(i)
    assert visited == {0, 1, 2}
    assert v.route_done
    assert math.degrees(v.course_rad) == pytest.approx(180.0, abs=15.0)  # keeps its last course
    assert math.degrees(max_rate) <= 3.0 + 1e-9


def test_route_loop():
    wps = [Waypoint(north_m=200.0, east_m=0.0), Waypoint(north_m=0.0, east_m=0.0)]
    v = TrafficVessel(cfg(waypoints=wps, loop=True, speed_mps=5.0))
    for _ in range(int(400 / 0.2)):
        v.step(0.2)
    assert not v.route_done
    assert -60.0 < v.north_m < 260.0


def test_speed_change_is_rate_limited():
    v = TrafficVessel(cfg(speed_mps=0.0))
    v.cmd_speed_mps = 4.0
    v.step(1.0)
    assert v.speed_mps == pytest.approx(0.2)


def test_cpa():
    t, d = cpa(100.0, 0.0, -10.0, 0.0)
    assert (t, d) == (pytest.approx(10.0), pytest.approx(0.0))
    t, d = cpa(100.0, 30.0, -10.0, 0.0)
    assert d == pytest.approx(30.0)


def run_encounter(target, own_pos, own_course_deg, own_speed, t_s=200.0):
    v = TrafficVessel(target)
    on, oe = own_pos
    oc = math.radians(own_course_deg)
    min_d, gave_way = 1e9, False
    for _ in range(int(t_s / 0.5)):
        v.step(0.5, (on, oe, oc, own_speed))
        on += own_speed * math.cos(oc) * 0.5
        oe += own_speed * math.sin(oc) * 0.5
        gave_way |= v.giving_way
        min_d = min(min_d, math.hypot(on - v.north_m, oe - v.east_m))
    return v, min_d, gave_way


def test_colregs_target_gives_way_head_on():
    t = cfg(north_m=1000.0, course_deg=180.0, behaviour="colregs")
    v, min_d, gave_way = run_encounter(t, (0.0, 0.0), 0.0, 5.0)
    assert gave_way and min_d > 100.0
    assert not v.giving_way  # resumed after the CPA
    assert math.degrees(v.course_rad) == pytest.approx(180.0, abs=1.0)


def test_colregs_target_gives_way_to_vessel_on_its_starboard():
    # target heading east from the north-west: the own ship (heading north) is on its starboard (Rule 15)
    t = cfg(north_m=600.0, east_m=-600.0, course_deg=90.0, behaviour="colregs")  # own ship at its starboard
    _, min_d, gave_way = run_encounter(t, (0.0, 0.0), 0.0, 5.0)
    assert gave_way and min_d > 50.0


def test_colregs_target_stands_on_when_own_ship_on_its_port():
    t = cfg(north_m=600.0, east_m=600.0, course_deg=270.0, behaviour="colregs")  # own ship on its port
    _, min_d, gave_way = run_encounter(t, (0.0, 0.0), 0.0, 5.0)
    assert not gave_way and min_d < 10.0


def test_traffic_container():
    tr = Traffic([cfg(mmsi=200000001, name="A"), cfg(mmsi=200000002, name="B", course_deg=90.0)])
    tr.step(10.0)
    s = tr.states()
    assert [x.name for x in s] == ["A", "B"]
    assert s[0].north_m == pytest.approx(50.0) and s[1].east_m == pytest.approx(50.0)
