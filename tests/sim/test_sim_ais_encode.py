"""AIS output: sentences decode with pyais back to the scenario's values; AIS_VESSEL fields; schedule."""

import math
import os

import numpy as np
import pytest
from pyais import decode

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

from protocols.geo import LocalFrame  # noqa: E402
from sim import ais_encode as ae  # noqa: E402
from sim.plant import Plant  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.traffic import TargetState  # noqa: E402

FRAME = LocalFrame(59.9, 10.7)


def state(**kw):
    base = dict(name="NORTHERN STAR", mmsi=257123450, north_m=1234.0, east_m=-567.0,
                course_rad=math.radians(123.4), speed_mps=6.0, heading_rad=math.radians(123.4),
                length_m=30.0, beam_m=8.0, ais_class="A", callsign="LA1234", ship_type=70)
    base.update(kw)
    return TargetState(**base)


def test_class_a_position_decodes():
    s = state()
    sentences = ae.position_sentences(s, FRAME, t_s=75.0)
    assert len(sentences) == 1 and sentences[0].startswith("!AIVDM,1,1,,A,")
    m = decode(*sentences).asdict()
    lat, lon = FRAME.to_geodetic(s.north_m, s.east_m)
    assert m["msg_type"] == 1 and m["mmsi"] == 257123450
    assert m["lat"] == pytest.approx(lat, abs=2e-6) and m["lon"] == pytest.approx(lon, abs=2e-6)
    assert m["speed"] == pytest.approx(6.0 * 3600 / 1852, abs=0.06)
    assert m["course"] == pytest.approx(123.4, abs=0.05)
    assert m["heading"] == 123 and m["second"] == 15
    assert int(m["status"]) == 0 and m["turn"] == 0.0


def test_type3_and_na_values():
    s = state(turn_rate_rps=math.radians(2.0))
    m = decode(*ae.position_sentences(s, FRAME, msg_type=3, heading_available=False, t_s=-1)).asdict()
    assert m["msg_type"] == 3
    assert m["heading"] == ae.HEADING_NA and m["second"] == ae.SECOND_NA
    assert m["turn"] == pytest.approx(120.0, rel=0.1)  # deg/min
    with pytest.raises(ValueError):
        ae.position_sentences(s, FRAME, msg_type=5)


def test_class_a_static_two_parts_with_sequential_ids():
    seq = ae._SeqIds()
    s = state()
    first = ae.static_sentences(s, seq=seq)
    second = ae.static_sentences(s, seq=seq)
    assert len(first) == 2 and first[0].startswith("!AIVDM,2,1,0,") and first[1].startswith("!AIVDM,2,2,0,")
    assert second[0].startswith("!AIVDM,2,1,1,")
    m = decode(*first).asdict()
    assert m["msg_type"] == 5 and m["mmsi"] == s.mmsi
    assert m["shipname"] == "NORTHERN STAR" and m["callsign"] == "LA1234" and int(m["ship_type"]) == 70
    assert m["to_bow"] + m["to_stern"] == 30 and m["to_port"] + m["to_starboard"] == 8
    assert m["imo"] == 0 and m["month"] == 0 and m["day"] == 0 and m["hour"] == 24 and m["minute"] == 60
    assert m["draught"] == 0 and m["destination"] == ""


def test_class_b_position_and_static():
    s = state(ais_class="B", name="LITTLE ONE", mmsi=257999000, length_m=9.0, beam_m=3.0, callsign="LB99",
              ship_type=37)
    m = decode(*ae.position_sentences(s, FRAME, t_s=10.0)).asdict()
    assert m["msg_type"] == 18 and m["mmsi"] == 257999000 and m["cs"]
    assert m["speed"] == pytest.approx(11.7, abs=0.06) and m["course"] == pytest.approx(123.4, abs=0.05)
    parts = ae.static_sentences(s)
    assert len(parts) == 2
    a, b = decode(parts[0]).asdict(), decode(parts[1]).asdict()
    assert a["msg_type"] == 24 and a["partno"] == 0 and a["shipname"] == "LITTLE ONE"
    assert b["partno"] == 1 and b["callsign"] == "LB99" and int(b["ship_type"]) == 37
    assert b["to_bow"] + b["to_stern"] == 9 and b["to_port"] + b["to_starboard"] == 3


def test_ais_vessel_fields_pack_and_flags():
    s = state(turn_rate_rps=math.radians(0.5))
    f = ae.ais_vessel_fields(s, FRAME, tslc_s=2.4)
    lat, lon = FRAME.to_geodetic(s.north_m, s.east_m)
    assert f["MMSI"] == s.mmsi and f["lat"] == round(lat * 1e7) and f["lon"] == round(lon * 1e7)
    assert f["COG"] == 12340 and f["heading"] == 12340 and f["velocity"] == 600 and f["turn_rate"] == 50
    assert f["dimension_bow"] + f["dimension_stern"] == 30 and f["tslc"] == 2
    assert f["callsign"] == b"LA1234" and f["name"] == b"NORTHERN STAR"
    for flag in (ae.AIS_FLAGS_VALID_COG, ae.AIS_FLAGS_VALID_VELOCITY, ae.AIS_FLAGS_VALID_TURN_RATE,
                 ae.AIS_FLAGS_VALID_DIMENSIONS, ae.AIS_FLAGS_VALID_CALLSIGN, ae.AIS_FLAGS_VALID_NAME):
        assert f["flags"] & flag
    assert not f["flags"] & ae.AIS_FLAGS_HIGH_VELOCITY
    assert ae.AIS_FLAGS_VALID_DIMENSIONS == mavlink2.AIS_FLAGS_VALID_DIMENSIONS
    assert ae.AIS_FLAGS_VALID_NAME == mavlink2.AIS_FLAGS_VALID_NAME
    msg = mavlink2.MAVLink_ais_vessel_message(**f)
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    buf = msg.pack(mav)
    back = mav.parse_char(buf)
    assert back.MMSI == s.mmsi and back.COG == 12340 and back.name == "NORTHERN STAR"
    fast = ae.ais_vessel_fields(state(speed_mps=60.0, turn_rate_rps=math.radians(5.0), callsign=""), FRAME)
    assert fast["flags"] & ae.AIS_FLAGS_HIGH_VELOCITY and fast["flags"] & ae.AIS_FLAGS_TURN_RATE_SIGN_ONLY
    assert not fast["flags"] & ae.AIS_FLAGS_VALID_CALLSIGN and fast["turn_rate"] == 127


def test_reporting_intervals():
    kn = 1852 / 3600
    assert ae.position_interval_s(state(speed_mps=10 * kn)) == 10.0
    assert ae.position_interval_s(state(speed_mps=10 * kn, turn_rate_rps=math.radians(2))) == pytest.approx(10 / 3)
    assert ae.position_interval_s(state(speed_mps=18 * kn)) == 6.0
    assert ae.position_interval_s(state(speed_mps=25 * kn)) == 2.0
    assert ae.position_interval_s(state(speed_mps=0.5, nav_status=1)) == 180.0
    assert ae.position_interval_s(state(ais_class="B", speed_mps=5.0)) == 30.0
    assert ae.position_interval_s(state(ais_class="B", speed_mps=0.5)) == 180.0


def run_schedule(sched, states, t_end, dt=0.5):
    reports = []
    t = 0.0
    while t <= t_end + 1e-9:
        reports += sched.due(t, states)
        t += dt
    return reports


def test_schedule_class_a_and_b():
    a = state(speed_mps=5.0)
    b = state(ais_class="B", mmsi=257999001, name="B", speed_mps=5.0)
    reps = run_schedule(ae.AisSchedule(FRAME), [a, b], 400.0)
    pa = [r.t_s for r in reps if r.mmsi == a.mmsi and r.kind == "position"]
    pb = [r.t_s for r in reps if r.mmsi == b.mmsi and r.kind == "position"]
    sa = [r.t_s for r in reps if r.mmsi == a.mmsi and r.kind == "static"]
    sb = [r for r in reps if r.mmsi == b.mmsi and r.kind == "static"]
    assert np.allclose(np.diff(pa), 10.0, atol=0.5) and len(pa) >= 39
    assert np.allclose(np.diff(pb), 30.0, atol=0.5)
    assert len(sa) == 2 and sa[1] - sa[0] == pytest.approx(360.0, abs=0.5)
    assert sa[0] == pa[0]  # static goes out with the first position report
    assert len(sb) == 2 and sb[0].msg_type == 24 and len(sb[0].sentences) == 2
    assert all(r.mavlink is not None for r in reps if r.kind == "position")


def test_schedule_noise_and_drops_are_seeded():
    s = state(speed_mps=5.0)
    r1 = run_schedule(ae.AisSchedule(FRAME, rng=np.random.default_rng(7), noise_m=10.0, drop_prob=0.3), [s], 2000.0)
    r2 = run_schedule(ae.AisSchedule(FRAME, rng=np.random.default_rng(7), noise_m=10.0, drop_prob=0.3), [s], 2000.0)
    assert [x.sentences for x in r1] == [x.sentences for x in r2]
    n_pos = sum(1 for x in r1 if x.kind == "position")
    assert 100 < n_pos < 180  # ~200 slots, ~30 % dropped
    offs = []
    for x in r1:
        if x.kind == "position":
            m = decode(*x.sentences).asdict()
            n, e = FRAME.to_ned(m["lat"], m["lon"])
            offs.append(math.hypot(n - s.north_m, e - s.east_m))
    assert 5.0 < float(np.mean(offs)) < 20.0  # Rayleigh mean of sigma=10 m is 12.5 m
    with pytest.raises(ValueError):
        ae.AisSchedule(FRAME, drop_prob=1.5)


def test_plant_ais_decodes_to_scenario_values():
    sc = load_scenario("crossing_port")
    plant = Plant(sc)
    reps = []
    for _ in range(40):
        plant.step(0.5)
        reps += plant.ais_due()
    t = sc.targets[0]
    pos = [r for r in reps if r.kind == "position"]
    st = [r for r in reps if r.kind == "static"]
    assert pos and st
    m = decode(*pos[0].sentences).asdict()
    assert m["mmsi"] == t.mmsi and m["course"] == pytest.approx(t.course_deg, abs=0.1)
    assert m["speed"] == pytest.approx(t.speed_mps * 3600 / 1852, abs=0.06)
    n, e = plant.frame.to_ned(m["lat"], m["lon"])
    expected_e = t.east_m + t.speed_mps * pos[0].t_s
    assert n == pytest.approx(t.north_m, abs=0.5) and e == pytest.approx(expected_e, abs=0.5)
    s5 = decode(*st[0].sentences).asdict()
    assert s5["shipname"] == t.name and s5["to_bow"] + s5["to_stern"] == round(t.length_m)


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(north=st.floats(-20000, 20000), east=st.floats(-20000, 20000), course=st.floats(0, 359.9),
       speed=st.floats(0, 25), cls=st.sampled_from(["A", "B"]), mmsi=st.integers(200000000, 799999999))
def test_position_roundtrip_property(north, east, course, speed, cls, mmsi):
    s = state(north_m=north, east_m=east, course_rad=math.radians(course), heading_rad=math.radians(course),
              speed_mps=speed, ais_class=cls, mmsi=mmsi)
    m = decode(*ae.position_sentences(s, FRAME, t_s=1.0)).asdict()
    n, e = FRAME.to_ned(m["lat"], m["lon"])
    assert m["mmsi"] == mmsi
    assert math.hypot(n - north, e - east) < 2.0   # 1/10000 arc-minute resolution (+ decode rounding)
    assert m["speed"] == pytest.approx(round(speed * 3600 / 1852, 1), abs=0.051)
    assert abs((m["course"] - course + 180.0) % 360.0 - 180.0) <= 0.051
