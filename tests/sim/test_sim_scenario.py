"""Scenario files: shipped ones load and are real collision risks; bad ones fail clearly."""

import math
import textwrap

import pytest

from sim.plant import Plant
from sim.records import GroundTruthRecorder
from sim.scenario import ScenarioError, list_scenarios, load_scenario, parse_scenario

CANONICAL = ["head_on", "crossing_starboard", "crossing_port", "overtaking", "being_overtaken", "table3",
             "mixed_traffic"]

GOOD = """
[scenario]
name = "x"
duration_s = 100
safety_radius_m = 40
origin_lat_deg = 59.9
origin_lon_deg = 10.7

[own_ship]
north_m = 0
east_m = 0
course_deg = 0
speed_mps = 3
cruise_speed_mps = 4
length_m = 8
beam_m = 3
armed = true
mode = "AUTO"
waypoints = [{north_m = 100, east_m = 0}]

[[targets]]
name = "T"
mmsi = 123456789
north_m = 100
east_m = 100
course_deg = 270
speed_mps = 2
length_m = 20
beam_m = 5
ais_class = "B"
"""


def test_shipped_scenarios_present_and_load():
    names = {p.stem for p in list_scenarios()}
    assert set(CANONICAL) <= names
    for p in list_scenarios():
        sc = load_scenario(p)
        assert sc.scenario.duration_s <= 600.0          # a bounded run (e2e at 25x: <= 24 s)
        assert sc.targets
        if p.stem in CANONICAL:
            # room to avoid and get back: the straight mission takes at most 75 % of the scenario
            o = sc.own_ship
            pts = [(o.north_m, o.east_m)] + [(w.north_m, w.east_m) for w in o.waypoints]
            path = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(pts, pts[1:]))
            assert path / o.cruise_speed_mps <= 0.75 * sc.scenario.duration_s, p.stem


@pytest.mark.parametrize("name", CANONICAL)
def test_doing_nothing_is_a_collision(name):
    """Own ship flies its mission and ignores the traffic: CPA below the safety radius."""
    sc = load_scenario(name)
    plant = Plant(sc)
    rec = GroundTruthRecorder(plant, None)
    for _ in range(int(sc.scenario.duration_s / 0.5)):
        plant.step(0.5)
        rec.update()
    summary = rec.summary()
    assert summary["collisions"] >= 1
    if name == "mixed_traffic":
        coaster = next(t for t in summary["targets"] if t["name"] == "COASTER")
        assert coaster["min_separation_m"] > 100.0  # it gave way by itself
    assert min(t["min_separation_m"] for t in summary["targets"]) < sc.scenario.safety_radius_m
    assert summary["path_length_m"] > 300.0


def test_table3_reading():
    sc = load_scenario("table3")
    assert (sc.own_ship.north_m, sc.own_ship.east_m) == (280.0, 0.0)
    assert (sc.own_ship.waypoints[0].north_m, sc.own_ship.waypoints[0].east_m) == (800.0, 900.0)
    kn = 1852 / 3600
    speeds = {t.name: (t.course_deg, t.speed_mps / kn) for t in sc.targets}
    assert speeds["OBSTACLE 1"] == pytest.approx((270.0, 17.0), abs=1e-3)
    assert speeds["OBSTACLE 2"] == pytest.approx((0.0, 10.0), abs=1e-3)
    assert speeds["OBSTACLE 3"] == pytest.approx((270.0, 12.0), abs=1e-3)
    assert speeds["OBSTACLE 4"] == pytest.approx((180.0, 10.0), abs=1e-3)


def test_good_file_and_defaults(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(GOOD)
    sc = load_scenario(f)
    t = sc.targets[0]
    assert t.behaviour == "constant" and t.ais_class == "B"
    assert sc.frame.origin_lat_deg == 59.9


def bad(tmp_path, text):
    f = tmp_path / "bad.toml"
    f.write_text(textwrap.dedent(text))
    with pytest.raises(ScenarioError) as ei:
        load_scenario(f)
    return str(ei.value)


def test_missing_key_is_named(tmp_path):
    msg = bad(tmp_path, GOOD.replace("duration_s = 100\n", ""))
    assert "bad.toml" in msg and "scenario.duration_s" in msg and "Field required" in msg


def test_wrong_type_and_range(tmp_path):
    msg = bad(tmp_path, GOOD.replace("speed_mps = 2", 'speed_mps = "fast"'))
    assert "targets.0.speed_mps" in msg
    msg = bad(tmp_path, GOOD.replace("safety_radius_m = 40", "safety_radius_m = -1"))
    assert "scenario.safety_radius_m" in msg and "greater than 0" in msg
    msg = bad(tmp_path, GOOD.replace("mmsi = 123456789", "mmsi = 42"))
    assert "targets.0.mmsi" in msg


def test_bad_enum_and_unknown_key(tmp_path):
    msg = bad(tmp_path, GOOD.replace('mode = "AUTO"', 'mode = "ACRO"'))
    assert "own_ship.mode" in msg
    msg = bad(tmp_path, GOOD.replace('ais_class = "B"', 'ais_class = "C"'))
    assert "targets.0.ais_class" in msg
    msg = bad(tmp_path, GOOD.replace("beam_m = 5", "beam_m = 5\ncolour = 'red'"))
    assert "targets.0.colour" in msg and "Extra inputs" in msg


def test_semantic_errors(tmp_path):
    msg = bad(tmp_path, GOOD.replace("waypoints = [{north_m = 100, east_m = 0}]", ""))
    assert "needs at least one waypoint" in msg
    dup = GOOD + GOOD[GOOD.index("[[targets]]"):].replace('name = "T"', 'name = "U"')
    msg = bad(tmp_path, dup)
    assert "MMSIs must be unique" in msg


def test_not_toml_and_missing_file(tmp_path):
    msg = bad(tmp_path, "[scenario\nname=")
    assert "not valid TOML" in msg
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nope.toml")


def test_parse_scenario_dict():
    with pytest.raises(ScenarioError, match="own_ship"):
        parse_scenario({"scenario": {"name": "a", "duration_s": 1, "safety_radius_m": 1,
                                     "origin_lat_deg": 0, "origin_lon_deg": 0}})


# ---------------------------------------------------------------- plant + records on scenarios
def test_plant_time_carry_and_determinism():
    import numpy as np

    sc = load_scenario("table3")
    a = Plant(sc, rng=np.random.default_rng(3), ais_noise_m=5.0, ais_drop_prob=0.2)
    b = Plant(sc, rng=np.random.default_rng(3), ais_noise_m=5.0, ais_drop_prob=0.2)
    ra, rb = [], []
    for _ in range(300):
        a.step(0.13)  # not a multiple of step_s: the remainder is carried
        ra += a.ais_due()
    for _ in range(39):
        b.step(1.0)
        rb += b.ais_due()
    b.run_until(a.t_s)
    assert a.steps == b.steps == int(round(39.0 / 0.05))
    assert a.own == b.own
    assert a.targets == b.targets
    assert len(ra) > 10
    with pytest.raises(ValueError):
        a.step(-1.0)


def test_plant_views():
    sc = load_scenario("head_on")
    p = Plant(sc)
    p.step(10.0)
    o = p.own
    assert o.t_s == pytest.approx(10.0)
    lat, lon = p.frame.to_geodetic(o.north_m, o.east_m)
    assert (o.lat_deg, o.lon_deg) == (pytest.approx(lat), pytest.approx(lon))
    assert (o.u, o.v, o.r) == (o.u_mps, o.v_mps, o.r_rps)
    assert 0.0 < p.throttle_pct <= 100.0
    items = p.mission_items()
    assert items[0].seq == 0 and items[1].north_m == 1100.0
    assert list(p.autopilot.mission) == items
    t = p.targets[0]
    assert t.north_m == pytest.approx(1200.0 - 50.0) and t.mmsi == 257100001


def test_records_jsonl_and_summary():
    import io
    import json

    sc = load_scenario("overtaking")
    p = Plant(sc)
    buf = io.StringIO()
    rec = GroundTruthRecorder(p, buf, rate_hz=1.0)
    for _ in range(int(200 / 0.05)):
        p.step(0.05)
        rec.update()
    lines = [json.loads(x) for x in buf.getvalue().splitlines()]
    assert 195 <= len(lines) <= 201
    first = lines[0]
    assert set(first) >= {"t_s", "mode", "armed", "own", "setpoint", "targets", "current_seq"}
    assert first["targets"][0]["name"] == "SLOW AHEAD"
    s = rec.summary()
    tgt = s["targets"][0]
    assert tgt["collision"] and tgt["min_separation_m"] < 1.0
    assert tgt["t_min_separation_s"] == pytest.approx(100.0, abs=1.0)
    assert tgt["intrusions"] == 1 and tgt["time_inside_safety_radius_s"] > 20.0
    assert s["mission_complete"] and s["time_to_final_waypoint_s"] == pytest.approx(200.0, abs=15.0)
    assert s["path_length_m"] == pytest.approx(1000.0, abs=10.0)
    out = io.StringIO()
    rec.write_summary(out)
    assert json.loads(out.getvalue())["collisions"] == 1


def test_environment_section(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text(GOOD + "\n[environment]\ncurrent_mps = 0.5\ncurrent_to_deg = 180\n")
    sc = load_scenario(f)
    n, e = sc.environment.current_ned_mps
    assert n == pytest.approx(-0.5) and abs(e) < 1e-12
    assert load_scenario("head_on").environment.current_mps == 0.0
    msg = bad(tmp_path, GOOD + "\n[environment]\ncurrent_mps = 9\n")
    assert "environment.current_mps" in msg


def test_plant_whole_step_fast_path_is_the_general_path():
    """``step(step_s)`` with nothing carried (every lockstep step) takes a short path: the same states,
    times and carry as the general path (two half steps: the first carried, the second completing
    it), step after step; after a carried remainder the general path is taken again."""
    import numpy as np

    sc = load_scenario("mixed_traffic")
    a = Plant(sc, rng=np.random.default_rng(1))
    b = Plant(sc, rng=np.random.default_rng(1))
    h = a.step_s
    for _ in range(400):
        a.step(h)
        b.step(h / 2)
        b.step(h / 2)
        assert (a.t_s, a.steps, a._carry_s) == (b.t_s, b.steps, b._carry_s) == (a.steps * h, a.steps, 0.0)
        assert a.own == b.own and a.targets == b.targets
        assert a.ais_due() == b.ais_due()
    a.step(0.013)
    a.step(h)                         # carried: the general path
    assert a.steps == 401 and a._carry_s == pytest.approx(0.013)
    with pytest.raises(ValueError):
        a.step(math.nan)
