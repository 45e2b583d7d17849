"""Scenario sources: the seeded generator is reproducible and draws what it says; trafficgen converts."""

from __future__ import annotations

import json
import math
import tomllib

import pytest

from campaign.score import classify
from campaign.sources import (KINDS, SINGLE_KINDS, TG_SCALE, TRAFFICGEN_DIR, random_scenario, resolve,
                              to_toml, trafficgen_scenario)
from protocols.geo import LocalFrame
from sim.scenario import parse_scenario


def test_same_seed_same_cases_and_a_case_does_not_depend_on_the_count():
    a = resolve("random:6", seed=3)
    b = resolve("random:12", seed=3)
    assert [c.data for c in a] == [c.data for c in b[:6]]
    other = resolve("random:6", seed=4)
    assert [c.data for c in a] != [c.data for c in other]


def test_every_generated_case_is_a_valid_scenario_with_1_to_5_targets():
    cases = resolve("random:120", seed=0)
    kinds = {c.kind for c in cases}
    assert kinds == set(KINDS)
    for c in cases:
        sc = parse_scenario(tomllib.loads(to_toml(c.data)), c.case_id)   # the TOML round-trip is valid
        assert 1 <= len(sc.targets) <= 5
        assert sc.own_ship.mode == "AUTO" and sc.own_ship.waypoints


@pytest.mark.parametrize("kind", [k for k in SINGLE_KINDS if k != "converging"])
def test_single_threat_is_of_its_kind_at_the_start_and_on_a_collision_course(kind):
    for i in range(8):
        _, d = random_scenario(11, i, kind=kind)
        own = d["own_ship"]
        t = d["targets"][0]
        oc = math.radians(own["course_deg"])
        brg = math.atan2(t["east_m"], t["north_m"])
        assert classify(oc, own["speed_mps"], brg, math.radians(t["course_deg"]), t["speed_mps"]) == kind
        # constant-velocity CPA of the threat: within 0.8 R (it is a threat), between 90 and 220 s
        vn = t["speed_mps"] * math.cos(math.radians(t["course_deg"])) - own["speed_mps"] * math.cos(oc)
        ve = t["speed_mps"] * math.sin(math.radians(t["course_deg"])) - own["speed_mps"] * math.sin(oc)
        tc = -(t["north_m"] * vn + t["east_m"] * ve) / (vn * vn + ve * ve)
        dc = math.hypot(t["north_m"] + vn * tc, t["east_m"] + ve * tc)
        assert dc <= 0.8 * 50.0 + 0.2 and 89.0 <= tc <= 221.0


def test_converging_traffic_is_near_parallel_and_manoeuvres_appear():
    conv = [random_scenario(5, i, kind="converging")[1]["targets"][0] for i in range(10)]
    owns = [random_scenario(5, i, kind="converging")[1]["own_ship"]["course_deg"] for i in range(10)]
    for t, oc in zip(conv, owns):
        diff = abs((t["course_deg"] - oc + 180.0) % 360.0 - 180.0)
        assert 5.0 - 0.01 <= diff <= 20.0 + 0.01
    cases = resolve("random:200", seed=0)
    tg = [t for c in cases for t in c.data["targets"]]
    assert any(t.get("behaviour") == "colregs" for t in tg)
    assert any(m.get("speed_mps") == 0.0 for t in tg for m in t.get("manoeuvres", []))
    assert any(m.get("course_change_deg", 0) < 0 for t in tg for m in t.get("manoeuvres", []))
    assert any(t["length_m"] < 15 for t in tg) and any(t["length_m"] > 30 for t in tg)
    assert {t["ais_class"] for t in tg} == {"A", "B"}


def test_trafficgen_baseline_converts_scaled_to_our_boat():
    cases = resolve("trafficgen")
    assert len(cases) == 55
    counts = sorted(len(c.data["targets"]) for c in cases)
    assert counts.count(1) == 5 and counts.count(2) == 15 and counts.count(3) == 35
    for c in cases:
        parse_scenario(tomllib.loads(to_toml(c.data)), c.case_id)
    # one situation checked by hand: positions x0.2 about the own start, speeds x (5 m/s / own SOG)
    p = TRAFFICGEN_DIR / "traffic_situation_21.json"
    raw = json.loads(p.read_text())
    d = trafficgen_scenario(p)
    o = raw["ownShip"]["waypoints"][0]["position"]
    f = LocalFrame(o["lat"], o["lon"])
    ts = raw["targetShips"][0]
    n, e = f.to_ned(ts["waypoints"][0]["position"]["lat"], ts["waypoints"][0]["position"]["lon"])
    t0 = d["targets"][0]
    assert t0["north_m"] == pytest.approx(n * TG_SCALE, abs=0.2) and t0["east_m"] == pytest.approx(e * TG_SCALE, abs=0.2)
    own_sog = raw["ownShip"]["waypoints"][0]["leg"]["sog"]
    assert t0["speed_mps"] == pytest.approx(ts["waypoints"][0]["leg"]["sog"] * 5.0 / own_sog, abs=0.02)
    assert t0["length_m"] == pytest.approx(ts["static"]["dimensions"]["length"] * TG_SCALE, abs=0.1)
    assert d["own_ship"]["speed_mps"] == 5.0
    assert 170.0 < t0["course_deg"] < 190.0            # "HO, HO, HO": a head-on target


def test_canonical_folder_resolves_to_its_files():
    cases = resolve("config/scenarios")
    names = {c.case_id for c in cases}
    assert {"head_on", "crossing_port", "table3"} <= names
    assert all(c.source == "canonical" and c.path.is_file() for c in cases)
