"""Tests of protocols.schemas and protocols.schema_gen."""

from __future__ import annotations

import functools
import json
import math

import jsonschema
import pytest
from pydantic import ValidationError

from protocols import schema_gen
from protocols.schemas import (
    SCHEMA_MODELS,
    ActionName,
    DecisionMsg,
    EncounterName,
    ExternalTrack,
    RoleName,
    SideName,
    StatusMsg,
    TrackMsg,
    TrackTableMsg,
    decision_msg_from,
    json_schema,
    parse_external_tracks,
)
from service.decision import types as T


@functools.cache
def _validator(name):
    schema = json_schema(name)
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def _decision():
    a = T.TargetAssessment(
        target_id="mmsi:244660000", encounter=T.Encounter.HEAD_ON, role=T.Role.GIVE_WAY,
        required_side=T.Side.PORT, range_m=1200.0, bearing_rad=math.radians(5.0),
        relative_bearing_rad=math.radians(355.0) + 2 * math.pi, dcpa_m=20.0, tcpa_s=120.0,
        risk=True, in_cone=True, binding=True, dcpa_after_m=80.0, tcpa_after_s=110.0)
    b = T.TargetAssessment(
        target_id="ext:radar-1", encounter=T.Encounter.NO_RISK, role=T.Role.NONE,
        required_side=T.Side.ANY, range_m=3000.0, bearing_rad=-0.1, relative_bearing_rad=0.0,
        dcpa_m=math.inf, tcpa_s=math.nan, risk=False, in_cone=False)
    d = T.Decision(action=T.Action.AVOID, course_rad=math.radians(35.0), speed_mps=5.0,
                   delta_course_rad=math.radians(35.0), delta_speed_mps=0.0, cost=1.22, feasible=True,
                   assessments=(a, b), optimizer=T.OptimizerReport("ics", 100, 3000, 1.22),
                   compute_time_s=0.012, reason="give-way head-on")
    own = T.OwnShip(north_m=1.0, east_m=2.0, course_rad=0.0, speed_mps=5.0, heading_rad=-0.01)
    return d, own


def test_enums_mirror_decision_types():
    for mine, theirs in ((EncounterName, T.Encounter), (RoleName, T.Role), (SideName, T.Side),
                         (ActionName, T.Action)):
        assert [m.value for m in mine] == [m.value for m in theirs]


def test_committed_schema_files_are_current():
    assert schema_gen.check() == [], "run: python -m protocols.schema_gen"
    for name in SCHEMA_MODELS:
        on_disk = json.loads((schema_gen.DEFAULT_OUT / f"{name}.schema.json").read_text())
        assert on_disk == json_schema(name)


def test_schema_gen_writes_files(tmp_path):
    paths = schema_gen.generate(tmp_path)
    assert sorted(p.name for p in paths) == sorted(f"{n}.schema.json" for n in SCHEMA_MODELS)
    assert schema_gen.check(tmp_path) == []
    paths[0].write_text("{}")
    assert schema_gen.check(tmp_path) == [paths[0].name.split(".")[0]]
    assert schema_gen.main([str(tmp_path), "--check"]) == 1


def test_decision_from_core_types_validates():
    d, own = _decision()
    msg = decision_msg_from(d, own, vessel="alpha", seq=7, autopilot_time_s=123.4, state="avoid",
                            utc_iso="2026-12-14T18:00:00Z", own_lat_deg=59.0, own_lon_deg=10.0)
    data = json.loads(msg.to_json_bytes())
    _validator("decision").validate(data)
    assert data["action"] == "avoid" and data["course_deg"] == pytest.approx(35.0)
    assert data["compute_time_ms"] == pytest.approx(12.0)
    assert data["own"]["heading_deg"] == pytest.approx(360 - math.degrees(0.01))
    t0, t1 = data["targets"]
    assert t0["encounter"] == "head_on" and t0["role"] == "give_way" and t0["required_side"] == "port"
    assert t0["relative_bearing_deg"] == pytest.approx(355.0) and t0["binding"] is True
    assert t1["dcpa_m"] is None and t1["tcpa_s"] is None  # inf / NaN -> null
    assert t1["bearing_deg"] == pytest.approx(360 - math.degrees(0.1))
    assert data["optimizer"] == {"method": "ics", "nit": 100, "nfev": 3000, "fun": 1.22, "seeded": True}
    assert DecisionMsg.model_validate_json(msg.to_json_bytes()) == msg


def test_outputs_are_frozen_and_strict():
    s = StatusMsg(vessel="alpha", state="standby", link_up=False)
    with pytest.raises(ValidationError):
        s.link_up = True  # type: ignore[misc]
    with pytest.raises(ValidationError):
        StatusMsg(vessel="alpha", state="standby", link_up=False, bogus=1)
    with pytest.raises(ValidationError):
        StatusMsg(vessel="a/b", state="standby", link_up=False)
    with pytest.raises(ValidationError):
        TrackMsg(target_id="x", source="nmea", north_m=math.nan, east_m=0, course_deg=0,
                 speed_mps=0, shape="circle", age_s=0)
    with pytest.raises(ValidationError):
        TrackMsg(target_id="x", source="nmea", north_m=0, east_m=0, course_deg=360.0,
                 speed_mps=0, shape="circle", age_s=0)


def test_track_table_and_status_validate_with_jsonschema():
    tt = TrackTableMsg(vessel="alpha", autopilot_time_s=10.0, origin_lat_deg=59.0, origin_lon_deg=10.0,
                       tracks=[TrackMsg(target_id="mmsi:1", source="ais_vessel", mmsi=1, name="X",
                                        lat_deg=59.0, lon_deg=10.0, north_m=0, east_m=0, course_deg=90,
                                        speed_mps=3, length_m=100, beam_m=20, shape="ellipse", age_s=1.5)])
    _validator("track_table").validate(json.loads(tt.to_json_bytes()))
    st = StatusMsg(vessel="alpha", autopilot_time_s=3.0, state="transit", link_up=True,
                   autopilot_mode="AUTO", armed=True, counters={"nmea_bad_checksum": 3}, n_tracks=1)
    _validator("status").validate(json.loads(st.to_json_bytes()))
    bad = json.loads(st.to_json_bytes())
    bad["counters"]["x"] = -1
    with pytest.raises(jsonschema.ValidationError):
        _validator("status").validate(bad)


GOOD_EXTERNAL = [
    {"id": "r1", "stamp_unix_s": 1.7e9, "lat_deg": 59.1, "lon_deg": 10.2, "course_deg": 90, "speed_mps": 3},
    [{"id": "r1", "stamp_unix_s": 1.7e9, "north_m": 5, "east_m": 3, "vn_mps": 1, "ve_mps": -1,
      "length_m": 20, "beam_m": 5, "source": "radar"}],
    {"schema_version": 1, "tracks": [
        {"id": "cam.3", "stamp_unix_s": 1.7e9, "north_m": 5, "east_m": 3, "vn_mps": 1, "ve_mps": 1},
        {"id": "r:2", "stamp_unix_s": 1.7e9, "lat_deg": 0, "lon_deg": 0, "course_deg": 0, "speed_mps": 0,
         "mmsi": 244660000}]},
]

BAD_EXTERNAL = [
    ({"id": "r1", "stamp_unix_s": 1.7e9, "north_m": 5, "east_m": 3, "vn_mps": 1}, "ve_mps"),
    ({"id": "r1", "stamp_unix_s": 1.7e9, "north_m": 5, "east_m": 3, "lat_deg": 1, "lon_deg": 1,
      "vn_mps": 1, "ve_mps": 1}, "exactly one position"),
    ({"id": "r1", "stamp_unix_s": 1.7e9, "vn_mps": 1, "ve_mps": 1}, "exactly one position"),
    ({"id": "r1", "stamp_unix_s": 1.7e9, "north_m": 5, "east_m": 3}, "exactly one velocity"),
    ({"id": "r1", "stamp_unix_s": 1.7e9, "north_m": 5, "east_m": 3, "vn_mps": 1, "ve_mps": 1, "x": 1}, "x"),
    ({"id": "r1", "stamp_unix_s": 1.7e9, "north_m": "5", "east_m": 3, "vn_mps": 1, "ve_mps": 1}, "north_m"),
    ({"id": "r1", "stamp_unix_s": 1.7e9, "north_m": 5, "east_m": 3, "vn_mps": True, "ve_mps": 1}, "vn_mps"),
    ({"id": "r1", "stamp_unix_s": 1.7e9, "lat_deg": 95, "lon_deg": 3, "vn_mps": 1, "ve_mps": 1}, "lat_deg"),
    ({"id": "r1", "stamp_unix_s": 1.7e9, "lat_deg": 5, "lon_deg": 3, "course_deg": 360, "speed_mps": 1}, "course_deg"),
    ({"id": "a/b", "stamp_unix_s": 1.7e9, "north_m": 5, "east_m": 3, "vn_mps": 1, "ve_mps": 1}, "id"),
    ({"stamp_unix_s": 1.7e9, "north_m": 5, "east_m": 3, "vn_mps": 1, "ve_mps": 1}, "id"),
    ({"id": "r1", "north_m": 5, "east_m": 3, "vn_mps": 1, "ve_mps": 1}, "stamp_unix_s"),
    ({"id": "r1", "stamp_unix_s": 1.7e9, "north_m": 5, "east_m": 3, "vn_mps": 1, "ve_mps": 1,
      "schema_version": 2}, "schema_version"),
    ({"tracks": []}, "tracks"),
]


@pytest.mark.parametrize("payload", GOOD_EXTERNAL)
def test_external_track_accepted(payload):
    r = parse_external_tracks(json.dumps(payload).encode())
    assert r.ok and r.reason is None and r.tracks
    _validator("external_track").validate(payload)


@pytest.mark.parametrize("payload,needle", BAD_EXTERNAL)
def test_external_track_rejected_with_reason(payload, needle):
    r = parse_external_tracks(json.dumps(payload))
    assert not r.ok and r.reason == "invalid_schema" and r.tracks == ()
    assert needle in r.detail
    with pytest.raises(jsonschema.ValidationError):
        _validator("external_track").validate(payload)


@pytest.mark.parametrize("raw,reason", [
    (b"\xff\xfe", "not_utf8"), (b"{not json", "invalid_json"), (b"[]", "empty"), (b"3", "invalid_schema"),
    (b"null", "invalid_schema"), (b"[" * 100000, "invalid_json"), (b" " * 300000, "too_large"),
    (b'{"id": "r1", "stamp_unix_s": 1.7e9, "north_m": NaN, "east_m": 3, "vn_mps": 1, "ve_mps": 1}',
     "invalid_schema"),
])
def test_external_track_bad_payloads_never_raise(raw, reason):
    r = parse_external_tracks(raw)
    assert r.reason == reason and not r.ok


def test_external_track_velocity_forms_agree():
    a = ExternalTrack(id="a", stamp_unix_s=1.0, north_m=0.0, east_m=0.0, course_deg=90.0, speed_mps=2.0)
    b = ExternalTrack(id="b", stamp_unix_s=1.0, north_m=0.0, east_m=0.0, vn_mps=0.0, ve_mps=2.0)
    assert a.velocity_ne_mps() == pytest.approx(b.velocity_ne_mps())
    ca, sa = a.course_speed()
    cb, sb = b.course_speed()
    assert ca == pytest.approx(math.pi / 2) and cb == pytest.approx(math.pi / 2) and sa == sb == 2.0
    c = ExternalTrack(id="c", stamp_unix_s=1.0, north_m=0.0, east_m=0.0, vn_mps=-1.0, ve_mps=-1e-9)
    assert c.course_speed()[0] == pytest.approx(math.pi, abs=1e-6) and 0 <= c.course_speed()[0] < 2 * math.pi
