"""service.config: embedded defaults, TOML file, USV_COLAV__ env overrides, errors naming the field."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from service.config import ColavConfig, ConfigError, dump_toml, load_config

SHIPPED = Path(__file__).resolve().parents[2] / "config" / "usv-colav.toml"


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch):
    import os

    for k in list(os.environ):
        if k.startswith("USV_COLAV"):
            monkeypatch.delenv(k)


def test_defaults_without_file():
    c = load_config()
    assert c.vessel.name == "usv1"
    assert c.mavlink.url == "tcp:127.0.0.1:5760"
    assert (c.mavlink.system_id, c.mavlink.component_id) == (1, 191)
    assert c.guidance.engage_modes == ["AUTO"] and c.guidance.engage_mode_numbers == {10}
    assert c.zenoh.multicast_scouting is False and c.zenoh.gossip_scouting is False
    assert c.key("decision") == "usv/usv1/colav/decision"
    assert c.zenoh.tracks_in_key("usv1") == "usv/usv1/colav/tracks_in"
    s = c.decision.to_settings()
    assert s.max_course_change_rad == pytest.approx(math.pi / 2) and s.profile == "colregs"
    assert "AIS_VESSEL" in c.mavlink.stream_rates_hz


def test_the_own_hull_is_in_the_clearance_the_decision_keeps(tmp_path):
    # vessel.length_m / beam_m did nothing (a newcomer's review): the decision now keeps the safety
    # radius from the circle around the hull's plan, its half-diagonal
    c = load_config()
    assert c.decision_settings().safety_radius_m == pytest.approx(50.0 + 0.5 * math.hypot(8.0, 3.0))
    f = tmp_path / "hull.toml"
    f.write_text("[vessel]\nlength_m = 30.0\nbeam_m = 16.0\n[decision]\nsafety_radius_m = 40.0\n")
    c = load_config(f)
    assert c.vessel.hull_radius_m == pytest.approx(17.0)
    assert c.decision_settings().safety_radius_m == pytest.approx(57.0)
    assert c.decision.to_settings().safety_radius_m == 40.0      # the configured value, unchanged
    f.write_text("[vessel]\nlength_m = 0\nbeam_m = 0\n")
    assert load_config(f).decision_settings().safety_radius_m == 50.0   # a point: the paper's USV
    assert load_config(f).decision_settings() == load_config(f).decision.to_settings()


def test_the_service_decides_with_the_hull_in_the_clearance(tmp_path):
    from service.app import ColavService

    f = tmp_path / "hull.toml"
    f.write_text("[vessel]\nlength_m = 24.0\nbeam_m = 7.0\n")
    svc = ColavService(load_config(f), warm_up=False)
    assert svc.settings.safety_radius_m == pytest.approx(62.5)


def test_shipped_config_loads_and_equals_defaults():
    c = load_config(SHIPPED)
    assert c.model_dump() == ColavConfig().model_dump() | {"records": c.records.model_dump()}


def test_file_and_env_overrides(tmp_path, monkeypatch):
    f = tmp_path / "c.toml"
    f.write_text('[vessel]\nname = "boaty"\nmmsi = 257000001\n'
                 '[decision]\nsafety_radius_m = 80.0\nmax_course_change_deg = 60\n'
                 '[mavlink.stream_rates_hz]\nATTITUDE = 8.0\n'
                 '[zenoh]\nconnect = ["tcp/127.0.0.1:7447"]\n')
    monkeypatch.setenv("USV_COLAV__DECISION__K2", "3.5")
    monkeypatch.setenv("USV_COLAV__DECISION__SAFETY_RADIUS_M", "90")      # env beats file
    monkeypatch.setenv("USV_COLAV__GUIDANCE__ENGAGE_MODES", '["auto", "RTL"]')
    c = load_config(f)
    assert c.vessel.name == "boaty" and c.vessel.mmsi == 257000001
    assert c.decision.safety_radius_m == 90.0 and c.decision.k2 == 3.5
    assert c.decision.to_settings().max_course_change_rad == pytest.approx(math.radians(60))
    assert c.guidance.engage_modes == ["AUTO", "RTL"]
    # a partial stream table is merged over the defaults
    assert c.mavlink.stream_rates_hz["ATTITUDE"] == 8.0
    assert c.mavlink.stream_rates_hz["GLOBAL_POSITION_INT"] == 10.0
    assert c.key("status") == "usv/boaty/colav/status"
    # the config file from the environment
    monkeypatch.setenv("USV_COLAV_CONFIG", str(f))
    assert load_config().vessel.name == "boaty"


@pytest.mark.parametrize("toml, field", [
    ("[decision]\nsafety_radius_m = -5\n", "decision.safety_radius_m"),
    ("[mavlink]\nurl = \"carrier-pigeon\"\n", "mavlink.url"),
    ("[mavlink]\nsystem_id = 0\n", "mavlink.system_id"),
    ("[guidance]\nengage_modes = [\"GUIDED\"]\n", "guidance.engage_modes"),
    ("[guidance]\nengage_modes = [\"SAIL\"]\n", "guidance.engage_modes"),
    ("[vessel]\nname = \"a/b\"\n", "vessel.name"),
    ("[decision]\nprofile = \"pirate\"\n", "decision.profile"),
    # the optimizer name was a plain string: check-config passed it and run failed at the first decide()
    ("[decision]\nmethod = \"bogus\"\n", "decision.method"),
    ("[decision]\nmin_speed_mps = 12\n", "decision"),
    ("[zenoh]\nconnect = [\"127.0.0.1:7447\"]\n", "zenoh.connect"),
    ("[mavlink.stream_rates_hz]\nNOT_A_MESSAGE = 1\n", "mavlink.stream_rates_hz"),
    ("[ais]\nnmea_udp = \"nowhere\"\n", "ais.nmea_udp"),
    ("[vesel]\nname = \"x\"\n", "vesel"),
    ("[decision]\nsafety_radius = 5\n", "decision.safety_radius"),
    # removed in session 7: "ignore targets slower than this" dropped anchored, moored and lost vessels
    ("[tracks]\nmin_speed_mps = 0.5\n", "tracks.min_speed_mps"),
])
def test_bad_field_named(tmp_path, toml, field):
    f = tmp_path / "bad.toml"
    f.write_text(toml)
    with pytest.raises(ConfigError) as ei:
        load_config(f)
    assert field in str(ei.value)


def test_bad_env_named(monkeypatch):
    monkeypatch.setenv("USV_COLAV__MAVLINK__COMPONENT_ID", "300")
    with pytest.raises(ConfigError, match="mavlink.component_id"):
        load_config()


def test_missing_and_broken_file(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.toml")
    f = tmp_path / "broken.toml"
    f.write_text("[vessel\nname=")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(f)


def test_dump_round_trips(tmp_path):
    c = load_config(None, vessel={"name": "rt", "origin_lat_deg": 59.9, "origin_lon_deg": 10.7})
    f = tmp_path / "rt.toml"
    f.write_text(dump_toml(c))
    assert load_config(f).model_dump() == c.model_dump()


@pytest.mark.parametrize("overrides,field", [
    ({"vessel": {"name": "a" * 65}}, "vessel.name"),                       # a Zenoh chunk is 1-64 chars
    ({"zenoh": {"prefix": "usv/{vessel}/co*lav"}}, "invalid key prefix"),   # no wildcards in keys
    ({"zenoh": {"listen": ["tcp/127.0.0.1 7447"]}}, "zenoh.listen"),
])
def test_config_refuses_what_the_zenoh_publisher_would_refuse(overrides, field):
    """The config applies protocols.zenoh_cfg's checks, so a bad key or endpoint is a ConfigError at
    load time (exit 2 with the field), not a ValueError from the publisher at start-up."""
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_config(None, **overrides)
