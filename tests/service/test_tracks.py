"""Tests of service.tracks.TrackTable (pure, injected clock)."""

from __future__ import annotations

import json
import math
import os

import pyais
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from protocols.geo import LocalFrame  # noqa: E402
from protocols.nmea import KNOT_MPS, AisIngest, AisPosition, AisStatic  # noqa: E402
from protocols.schemas import ExternalTrack, TrackTableMsg  # noqa: E402
from service.decision.types import Target  # noqa: E402
from service.tracks import TrackTable  # noqa: E402

ORIGIN = LocalFrame(54.0, 10.0)
M_PER_DEG_LAT = ORIGIN._radii_m[0] * math.pi / 180.0


def pos(mmsi=244660000, north_m=0.0, east_m=0.0, sog_mps=5.0, cog_deg=90.0, hdg_deg=None, t=0.0,
        own=False, **kw):
    lat, lon = ORIGIN.to_geodetic(north_m, east_m)
    return AisPosition(mmsi=mmsi, lat_deg=lat, lon_deg=lon, sog_mps=sog_mps,
                       cog_rad=None if cog_deg is None else math.radians(cog_deg),
                       heading_rad=None if hdg_deg is None else math.radians(hdg_deg),
                       ais_class="A", msg_type=1, received_s=t, own_ship=own, **kw)


def static(mmsi=244660000, bow=None, stern=None, port=None, stbd=None, name=None, t=0.0, own=False):
    return AisStatic(mmsi=mmsi, name=name, callsign=None, ship_type=None, to_bow_m=bow, to_stern_m=stern,
                     to_port_m=port, to_starboard_m=stbd, ais_class="A", msg_type=5, received_s=t,
                     own_ship=own)


def only(table, now_s):
    (t,) = table.targets(now_s)
    return t


def test_a_target_carries_the_time_of_the_report_it_is_dead_reckoned_from():
    """``Target.report_s`` (session 21: the encounter memory confirms a vessel's stop by her next report,
    not by the same one seen cycle after cycle): the report's time, the same at every later cycle."""
    tt = TrackTable(ORIGIN)
    assert tt.update_position(pos(north_m=100.0, east_m=-50.0, sog_mps=4.0, cog_deg=45.0, t=10.0))
    assert only(tt, 12.0).report_s == only(tt, 19.0).report_s == 10.0
    assert tt.update_position(pos(north_m=120.0, east_m=-30.0, sog_mps=0.0, cog_deg=45.0, t=20.0))
    assert only(tt, 21.0).report_s == 20.0


def test_dead_reckoning_constant_velocity():
    tt = TrackTable(ORIGIN)
    assert tt.update_position(pos(north_m=100.0, east_m=-50.0, sog_mps=4.0, cog_deg=45.0, t=10.0))
    t = only(tt, 20.0)
    assert isinstance(t, Target) and t.target_id == "mmsi:244660000"
    d = 4.0 * 10.0 / math.sqrt(2)
    assert t.north_m == pytest.approx(100.0 + d, abs=0.01) and t.east_m == pytest.approx(-50.0 + d, abs=0.01)
    assert t.course_rad == pytest.approx(math.pi / 4) and t.speed_mps == 4.0
    assert (t.length_m, t.beam_m) == (0.0, 0.0)
    # a decision time before the report does not extrapolate backwards
    assert only(tt, 9.0).north_m == pytest.approx(100.0, abs=0.01)


def test_expiry_per_source_and_prune():
    tt = TrackTable(ORIGIN, stale_after_s={"nmea": 30.0, "zenoh": 5.0})
    tt.update_position(pos(mmsi=1, t=0.0))
    ext = ExternalTrack(id="radar-1", stamp_unix_s=1.0, north_m=500.0, east_m=0.0, vn_mps=0.0, ve_mps=1.0)
    assert tt.update_external(ext, report_s=0.0)
    assert [t.target_id for t in tt.targets(5.0)] == ["ext:radar-1", "mmsi:1"]
    assert [t.target_id for t in tt.targets(5.1)] == ["mmsi:1"]
    assert tt.targets(30.1) == []
    assert len(tt) == 2
    assert tt.prune(10.0) == 1 and len(tt) == 1  # the external track is stale after 5 s
    assert tt.prune(30.1) == 1 and len(tt) == 0  # the AIS one after 30 s (no static data to keep)
    assert tt.stats["pruned"] == 2


def test_prune_keeps_static_for_a_while():
    tt = TrackTable(ORIGIN, stale_after_s=10.0, static_keep_s=100.0)
    tt.update_position(pos(mmsi=5, t=0.0))
    tt.update_static(static(mmsi=5, name="KEEP", t=0.0))
    tt.prune(50.0)
    assert len(tt) == 1 and tt.targets(50.0) == []
    tt.update_position(pos(mmsi=5, t=60.0))
    (v,) = tt.tracks(60.0)
    assert v.name == "KEEP"
    tt.prune(200.0)
    assert len(tt) == 0


def test_static_merge_by_mmsi_and_ellipse_selection():
    tt = TrackTable(ORIGIN, ellipse_min_ratio=3.0, antenna_offset=False)
    tt.update_position(pos(mmsi=7, t=0.0))
    assert only(tt, 0.0).length_m == 0.0
    tt.update_static(static(mmsi=7, bow=80.0, stern=20.0, port=10.0, stbd=10.0, name="LONG"))
    t = only(tt, 0.0)
    assert (t.length_m, t.beam_m) == (100.0, 20.0)  # 100/20 = 5 >= 3: ellipse
    (v,) = tt.tracks(0.0)
    assert v.shape == "ellipse" and v.name == "LONG"
    # a later class B part A (name only) must not wipe the dimensions
    tt.update_static(static(mmsi=7, name="RENAMED", t=1.0))
    (v,) = tt.tracks(1.0)
    assert v.name == "RENAMED" and v.length_m == 100.0
    # compact hull: circle, length/beam 0 for the decision core, known values kept in the view
    tt.update_static(static(mmsi=8, bow=5.0, stern=3.0, port=2.0, stbd=2.0))
    tt.update_position(pos(mmsi=8, north_m=10.0, t=0.0))
    t8 = next(t for t in tt.targets(0.0) if t.target_id == "mmsi:8")
    assert (t8.length_m, t8.beam_m) == (0.0, 0.0)
    v8 = next(v for v in tt.tracks(0.0) if v.mmsi == 8)
    assert (v8.shape, v8.length_m, v8.beam_m) == ("circle", 8.0, 4.0)
    # unknown beam (dimension 0 = n/a -> None): circle
    tt.update_static(static(mmsi=9, bow=50.0, stern=50.0))
    tt.update_position(pos(mmsi=9, north_m=20.0, t=0.0))
    v9 = next(v for v in tt.tracks(0.0) if v.mmsi == 9)
    assert v9.shape == "circle" and v9.length_m == 100.0 and v9.beam_m == 0.0


def test_antenna_offset_to_hull_centre():
    tt = TrackTable(ORIGIN)
    tt.update_static(static(mmsi=3, bow=90.0, stern=10.0, port=4.0, stbd=16.0))
    tt.update_position(pos(mmsi=3, sog_mps=0.0, cog_deg=10.0, hdg_deg=90.0, t=0.0))
    t = only(tt, 0.0)
    # heading east: centre is 40 m ahead (east) and 6 m to starboard (south) of the antenna
    assert t.east_m == pytest.approx(40.0, abs=0.01) and t.north_m == pytest.approx(-6.0, abs=0.01)


def test_own_ship_excluded_by_config_and_by_vdo():
    """Own-ship reports are ignored only where the own ship is (issue 10 finding 1)."""
    tt = TrackTable(ORIGIN, own_mmsi=[111111111])
    tt.set_own_ship(0.0, 0.0, 0.0, 0.0, 5.0)          # at the origin, 5 m/s east (cog 90)
    assert not tt.update_position(pos(mmsi=111111111))
    assert not tt.update_static(static(mmsi=111111111, name="ME"))
    tt.update_position(pos(mmsi=222222222, north_m=800.0, cog_deg=270.0, t=0.0))
    assert [t.target_id for t in tt.targets(0.0)] == ["mmsi:222222222"]
    # a !AIVDO report where the own ship is teaches the table the own MMSI; VDM echoes then ignored
    assert not tt.update_position(pos(mmsi=333333333, east_m=5.0, own=True, t=1.0))
    assert 333333333 in tt.own_mmsi and tt.stats["own_ship_learned"] == 1
    assert not tt.update_position(pos(mmsi=333333333, east_m=10.0, t=2.0))
    assert tt.stats["own_ship_ignored"] == 4
    no_learn = TrackTable(ORIGIN, learn_own_mmsi=False)
    no_learn.set_own_ship(0.0, 0.0, 0.0, 0.0, 5.0)
    no_learn.update_position(pos(mmsi=5, own=True))
    assert no_learn.update_position(pos(mmsi=5, north_m=500.0, t=1.0))


def test_vdo_with_a_targets_mmsi_never_deletes_it():
    """Finding 1: one !AIVDO carrying a target's MMSI made it the own ship and deleted the track."""
    tt = TrackTable(ORIGIN)
    tt.update_position(pos(mmsi=222222222, north_m=800.0, cog_deg=180.0, t=0.0))
    # no own-ship state yet: the VDO cannot be checked, it is refused (and nothing learnt)
    assert not tt.update_position(pos(mmsi=222222222, north_m=800.0, own=True, t=1.0))
    assert tt.stats["own_ship_unverified"] == 1 and not tt.own_mmsi
    tt.set_own_ship(1.0, 0.0, 0.0, 5.0, 0.0)
    # a VDO at the target's position does not agree with the own ship: rejected
    assert not tt.update_position(pos(mmsi=222222222, north_m=795.0, cog_deg=180.0, own=True, t=2.0))
    assert tt.stats["own_ship_mismatch"] == 1 and not tt.own_mmsi
    # a VDO at the own ship's position with the target's MMSI: learnt, but the target moves
    # independently of the own ship, so its track stays and its reports keep coming in
    assert not tt.update_position(pos(mmsi=222222222, north_m=5.0, sog_mps=5.0, cog_deg=0.0, own=True, t=3.0))
    assert 222222222 in tt.own_mmsi
    assert [t.target_id for t in tt.targets(3.0)] == ["mmsi:222222222"]
    assert tt.update_position(pos(mmsi=222222222, north_m=780.0, cog_deg=180.0, t=4.0))
    assert tt.stats["own_mmsi_elsewhere"] == 1
    (t,) = tt.targets(4.0)
    assert t.north_m == pytest.approx(780.0, abs=0.1)


def test_not_available_values():
    tt = TrackTable(ORIGIN)
    # no position: dropped
    na = AisPosition(mmsi=4, lat_deg=None, lon_deg=None, sog_mps=None, cog_rad=None, heading_rad=None,
                     ais_class="A", msg_type=1, received_s=0.0)
    assert not tt.update_position(na) and len(tt) == 0 and tt.stats["position_not_available"] == 1
    # no SOG and no COG, no history: held where reported, its region growing from the report time
    # at the speed ceiling (it may be going anywhere it can reach)
    tt.update_position(pos(mmsi=4, sog_mps=None, cog_deg=None, t=0.0))
    t = only(tt, 10.0)
    assert t.speed_mps == 0.0 and t.north_m == pytest.approx(0.0, abs=1e-6)
    (v,) = tt.tracks(10.0)
    assert v.uncertainty_m == pytest.approx(10.0 * tt.max_target_speed_mps)
    # a full report (3 m/s south), then one without SOG/COG 10 s later and 50 m further south: not
    # extrapolated from the older value (it was 3 m/s) but moving as its two positions say, 5 m/s
    # south; its region grows from the report time
    tt.update_position(pos(mmsi=4, sog_mps=3.0, cog_deg=180.0, t=10.0))
    tt.update_position(pos(mmsi=4, north_m=-50.0, sog_mps=None, cog_deg=None, t=20.0))
    t = only(tt, 30.0)
    assert t.speed_mps == pytest.approx(5.0, abs=0.01) and t.north_m == pytest.approx(-100.0, abs=0.1)
    assert math.degrees(t.course_rad) == pytest.approx(180.0, abs=0.01)
    (v,) = tt.tracks(30.0)
    assert v.uncertainty_m == pytest.approx(10.0 * tt.uncertainty_growth_mps)
    assert (t.length_m, t.beam_m) == (2 * v.uncertainty_m, 2 * v.uncertainty_m)   # a grown circle
    # SOG n/a but COG known: uncertain too (speed unknown); it did not move in 11 s: speed 0
    tt.update_position(pos(mmsi=4, north_m=-50.0, sog_mps=None, cog_deg=180.0, t=31.0))
    assert only(tt, 41.0).north_m == pytest.approx(-50.0, abs=0.01)
    # COG n/a but heading known: heading used as the course
    tt.update_position(pos(mmsi=6, sog_mps=2.0, cog_deg=None, hdg_deg=270.0, t=0.0))
    t6 = next(t for t in tt.targets(10.0) if t.target_id == "mmsi:6")
    assert t6.course_rad == pytest.approx(3 * math.pi / 2) and t6.east_m == pytest.approx(-20.0, abs=0.01)


def test_out_of_order_report_from_same_source_ignored():
    tt = TrackTable(ORIGIN)
    tt.update_position(pos(mmsi=1, north_m=100.0, sog_mps=0.0, t=10.0))
    assert not tt.update_position(pos(mmsi=1, north_m=0.0, sog_mps=0.0, t=5.0))
    assert only(tt, 10.0).north_m == pytest.approx(100.0, abs=0.01)


def _ais_vessel(mmsi, lat, lon, cog_cdeg=9000, hdg_cdeg=9000, vel_cms=500, tslc=0, flags=2 | 4 | 64 | 2048 | 4096,
                dims=(50, 10, 5, 5)):
    return mav.MAVLink_ais_vessel_message(mmsi, int(round(lat * 1e7)), int(round(lon * 1e7)), cog_cdeg, hdg_cdeg,
                                          vel_cms, 0, 0, 70, *dims, b"CALL1", b"SHIP ONE", tslc, flags)


def test_ais_vessel_message_and_merge_with_nmea_by_priority():
    tt = TrackTable(ORIGIN, antenna_offset=False)
    lat, lon = ORIGIN.to_geodetic(0.0, 0.0)
    assert tt.update_ais_vessel_msg(_ais_vessel(244660000, lat, lon, tslc=2), now_s=10.0)
    (v,) = tt.tracks(10.0)
    assert v.source == "ais_vessel" and v.age_s == pytest.approx(2.0)  # report_s = now - tslc
    assert (v.name, v.callsign, v.ship_type, v.length_m, v.beam_m) == ("SHIP ONE", "CALL1", 70, 60.0, 10.0)
    assert v.speed_mps == 5.0 and v.course_rad == pytest.approx(math.pi / 2)
    assert v.east_m == pytest.approx(10.0, abs=0.01)
    # NMEA report of the same vessel, fresher and agreeing: one entry, one track, AIS_VESSEL
    # (higher priority) kinematics used, both sources named
    tt.update_position(pos(mmsi=244660000, north_m=0.0, east_m=20.0, sog_mps=5.0, cog_deg=90.0, t=11.0))
    (v,) = tt.tracks(12.0)
    assert len(tt) == 1 and v.source == "ais_vessel" and v.sources == ("ais_vessel", "nmea")
    assert v.east_m == pytest.approx(20.0, abs=0.01) and v.name == "SHIP ONE"
    # a fresher NMEA report that disagrees (50 m north, 1 m/s north): it does not replace the
    # higher-priority track; both are threats, the disagreement counted once
    tt.update_position(pos(mmsi=244660000, north_m=250.0, sog_mps=1.0, cog_deg=0.0, t=12.0))
    views = tt.tracks(13.0)
    assert [x.target_id for x in views] == ["mmsi:244660000", "mmsi:244660000:nmea"]
    assert views[0].source == "ais_vessel" and views[1].north_m == pytest.approx(251.0, abs=0.01)
    tt.tracks(14.0)
    assert tt.stats["disagreements"] == 1


def test_ais_vessel_flags_and_unknown_values():
    tt = TrackTable(ORIGIN)
    lat, lon = ORIGIN.to_geodetic(100.0, 0.0)
    # no VALID_COG / VALID_VELOCITY / VALID_DIMENSIONS / names: heading used, speed unknown -> 0
    tt.update_ais_vessel_msg(_ais_vessel(5, lat, lon, cog_cdeg=36000, hdg_cdeg=18000, vel_cms=65535, flags=0),
                             now_s=0.0)
    (v,) = tt.tracks(10.0)
    assert v.speed_mps == 0.0 and v.course_rad == pytest.approx(math.pi)
    assert (v.name, v.callsign, v.length_m) == (None, None, 0.0)
    # lat/lon 0/0 is the MAVLink "no position"
    assert not tt.update_ais_vessel_msg(_ais_vessel(6, 0.0, 0.0), now_s=0.0)
    assert not tt.update_ais_vessel_msg(object(), now_s=0.0) and tt.stats["invalid"] == 1


def test_external_tracks_ned_geodetic_and_mmsi_merge():
    tt = TrackTable(ORIGIN)
    a = ExternalTrack(id="radar-1", stamp_unix_s=1.0, north_m=200.0, east_m=100.0, vn_mps=-1.0, ve_mps=0.0,
                      length_m=30.0, beam_m=6.0)
    lat, lon = ORIGIN.to_geodetic(-300.0, 0.0)
    b = ExternalTrack(id="cam-2", stamp_unix_s=1.0, lat_deg=lat, lon_deg=lon, course_deg=90.0, speed_mps=2.0)
    assert tt.update_external(a, report_s=0.0) and tt.update_external(b, report_s=0.0)
    ta, tb = tt.targets(5.0)
    assert ta.target_id == "ext:cam-2" and ta.north_m == pytest.approx(-300.0, abs=0.01)
    assert ta.east_m == pytest.approx(10.0, abs=0.01)
    assert tb.target_id == "ext:radar-1" and tb.north_m == pytest.approx(195.0) and tb.course_rad == pytest.approx(math.pi)
    assert (tb.length_m, tb.beam_m) == (30.0, 6.0)
    # an external track carrying an MMSI joins the AIS entry of that vessel
    tt.update_position(pos(mmsi=244660000, north_m=1000.0, t=0.0))
    c = ExternalTrack(id="radar-9", stamp_unix_s=1.0, north_m=1010.0, east_m=0.0, vn_mps=0.0, ve_mps=5.0,
                      mmsi=244660000)
    tt.update_external(c, report_s=1.0)
    ids = [t.target_id for t in tt.targets(1.0)]
    assert ids.count("mmsi:244660000") == 1 and len(ids) == 3
    v = next(v for v in tt.tracks(1.0) if v.mmsi == 244660000)
    # AIS has priority over the fresher external track; they agree, so one track
    assert v.source == "nmea" and v.sources == ("nmea", "zenoh")
    # with the external source first in the priority, it is the one used
    tz = TrackTable(ORIGIN, source_priority=("zenoh", "ais_vessel", "nmea"))
    tz.update_position(pos(mmsi=244660000, north_m=1000.0, t=0.0))
    tz.update_external(c, report_s=1.0)
    (v,) = tz.tracks(1.0)
    assert v.source == "zenoh" and v.north_m == pytest.approx(1010.0, abs=0.01)


def test_frame_set_later_and_changed():
    tt = TrackTable()
    tt.update_position(pos(mmsi=1, north_m=100.0, sog_mps=0.0, t=0.0))
    tt.update_external(ExternalTrack(id="r", stamp_unix_s=1.0, north_m=10.0, east_m=0.0, vn_mps=0.0,
                                     ve_mps=0.0), report_s=0.0)
    assert tt.targets(0.0) == [] and tt.stats["no_frame"] == 1
    tt.set_frame(ORIGIN)
    assert only_id(tt, "mmsi:1").north_m == pytest.approx(100.0, abs=0.01)
    moved = LocalFrame(*ORIGIN.to_geodetic(100.0, 0.0))
    tt.set_frame(moved)
    assert only_id(tt, "mmsi:1").north_m == pytest.approx(0.0, abs=0.01)
    assert only_id(tt, "ext:r").north_m == pytest.approx(-90.0, abs=0.01)  # same place on earth


def only_id(tt, target_id):
    return next(t for t in tt.targets(0.0) if t.target_id == target_id)


def test_max_tracks_evicts_far_and_stale_first_never_near_for_far():
    """Finding 3: capacity by threat.  The table never evicts a nearer track to admit a farther one."""
    tt = TrackTable(ORIGIN, max_tracks=3)
    tt.set_own_ship(0.0, 0.0, 0.0, 0.0, 0.0)
    for i in range(3):
        tt.update_position(pos(mmsi=100 + i, north_m=1000.0 + i * 100.0, sog_mps=0.0, t=0.0))
    # a farther newcomer is refused
    assert not tt.update_position(pos(mmsi=200, north_m=3000.0, sog_mps=0.0, t=1.0))
    assert tt.stats["table_full"] == 1
    # a nearer one evicts the farthest
    assert tt.update_position(pos(mmsi=201, north_m=500.0, sog_mps=0.0, t=1.0))
    assert [t.target_id for t in tt.targets(1.0)] == ["mmsi:100", "mmsi:101", "mmsi:201"]
    assert tt.stats["evicted"] == 1
    # a stale entry goes first, even if it is near
    tt.update_position(pos(mmsi=100, north_m=1000.0, sog_mps=0.0, t=30.0))
    tt.update_position(pos(mmsi=201, north_m=500.0, sog_mps=0.0, t=30.0))
    assert tt.update_position(pos(mmsi=202, north_m=4000.0, sog_mps=0.0, t=70.0))   # 101 went stale
    assert "mmsi:101" not in {t.target_id for t in tt.targets(70.0)}
    # a threat is never evicted
    tt.note_assessments([_Assess("mmsi:202", risk=True)], 100.0, 70.0)
    tt.update_position(pos(mmsi=100, north_m=1000.0, sog_mps=0.0, t=71.0))
    tt.update_position(pos(mmsi=201, north_m=500.0, sog_mps=0.0, t=71.0))
    assert tt.update_position(pos(mmsi=203, north_m=200.0, sog_mps=0.0, t=72.0))
    assert {t.target_id for t in tt.targets(72.0)} == {"mmsi:202", "mmsi:201", "mmsi:203"}


class _Assess:
    def __init__(self, target_id, risk=False, tcpa_s=10.0, range_m=1000.0):
        self.target_id, self.risk, self.tcpa_s, self.range_m = target_id, risk, tcpa_s, range_m


def test_max_range():
    tt = TrackTable(ORIGIN, max_range_m=1000.0)
    tt.update_position(pos(mmsi=1, north_m=999.0, sog_mps=0.0))
    tt.update_position(pos(mmsi=2, north_m=1001.0, sog_mps=0.0))
    assert [t.target_id for t in tt.targets(0.0)] == ["mmsi:1"]
    assert len(tt.tracks(0.0)) == 2


def test_bad_settings_rejected():
    for kw in ({"stale_after_s": 0.0}, {"stale_after_s": {"radar": 1.0}}, {"ellipse_min_ratio": 1.0},
               {"max_tracks": 0}):
        with pytest.raises(ValueError):
            TrackTable(ORIGIN, **kw)


def test_to_msg_schema():
    tt = TrackTable(ORIGIN)
    tt.update_static(static(mmsi=7, bow=80.0, stern=20.0, port=10.0, stbd=10.0, name="LONG"))
    tt.update_position(pos(mmsi=7, cog_deg=359.99999, t=0.0))
    msg = tt.to_msg(2.0, vessel="alpha", utc_iso="2026-12-14T18:00:00Z")
    data = json.loads(msg.to_json_bytes())
    assert TrackTableMsg.model_validate(data) == msg
    (tr,) = data["tracks"]
    assert (tr["target_id"], tr["source"], tr["shape"], tr["name"], tr["age_s"]) == ("mmsi:7", "nmea", "ellipse", "LONG", 2.0)
    assert 0.0 <= tr["course_deg"] < 360.0 and data["origin_lat_deg"] == 54.0


def test_end_to_end_from_nmea_sentences():
    """pyais-encoded sentences -> AisIngest -> TrackTable -> Target."""
    lat, lon = ORIGIN.to_geodetic(1000.0, 500.0)
    lines = pyais.encode_dict({"type": 1, "mmsi": 244123456, "lat": lat, "lon": lon, "speed": 10.0,
                               "course": 180.0, "heading": 180}, talker_id="AI", sentence_type="VDM")
    lines += pyais.encode_dict({"type": 5, "mmsi": 244123456, "shipname": "TANKER", "to_bow": 150,
                                "to_stern": 50, "to_port": 15, "to_starboard": 15},
                               talker_id="AI", sentence_type="VDM")
    lines += pyais.encode_dict({"type": 1, "mmsi": 999000111, "lat": lat, "lon": lon}, talker_id="AI",
                               sentence_type="VDO")
    ing = AisIngest()
    tt = TrackTable(ORIGIN)
    tt.set_own_ship(100.0, *ORIGIN.to_ned(lat, lon), 0.0, 0.0)   # the VDO agrees with the own ship
    tt.feed(ing.feed_datagram("\r\n".join(lines) + "\r\n", 100.0))
    (t,) = tt.targets(110.0)
    assert t.target_id == "mmsi:244123456" and (t.length_m, t.beam_m) == (200.0, 30.0)
    # antenna 50 m forward of the centre... centre = antenna + (150-50)/2 ahead (south); 10 kn south for 10 s
    assert t.north_m == pytest.approx(1000.0 - 50.0 - 10 * KNOT_MPS * 10.0, abs=0.5)
    assert t.east_m == pytest.approx(500.0, abs=0.5)
    assert 999000111 in tt.own_mmsi


def test_no_antenna_offset_without_orientation():
    tt = TrackTable(ORIGIN)
    tt.update_static(static(mmsi=3, bow=90.0, stern=10.0, port=10.0, stbd=10.0))
    tt.update_position(pos(mmsi=3, sog_mps=0.0, cog_deg=None, hdg_deg=None, t=0.0))
    t = only(tt, 0.0)
    assert t.north_m == pytest.approx(0.0, abs=0.01) and t.east_m == pytest.approx(0.0, abs=0.01)
    # moving with a course but no heading: offset along the course
    tt.update_position(pos(mmsi=3, sog_mps=2.0, cog_deg=180.0, hdg_deg=None, t=1.0))
    assert only(tt, 1.0).north_m == pytest.approx(-40.0, abs=0.01)


def test_clock_going_backwards_ignores_future_reports():
    tt = TrackTable(ORIGIN, future_tolerance_s=2.0)
    tt.update_position(pos(mmsi=1, t=1000.0))
    assert len(tt.targets(999.0)) == 1
    assert tt.targets(10.0) == []  # autopilot rebooted: time_boot restarted
    tt.prune(10.0)
    assert len(tt) == 0
    tt.update_position(pos(mmsi=2, t=5.0))
    tt.reset()
    assert len(tt) == 0


def test_external_stamped_age():
    tt = TrackTable(ORIGIN)
    ext = ExternalTrack(id="r", stamp_unix_s=1_700_000_000.0, north_m=0.0, east_m=0.0, vn_mps=1.0, ve_mps=0.0)
    assert tt.update_external_stamped(ext, now_s=50.0, wall_now_unix_s=1_700_000_003.0)
    (v,) = tt.tracks(50.0)
    assert v.age_s == pytest.approx(3.0) and v.north_m == pytest.approx(3.0)


def test_future_stamps_rejected_and_priority_holds():
    """Finding 2: a Zenoh track with a real target's MMSI and a future stamp replaced the AIS track."""
    tt = TrackTable(ORIGIN)
    tt.update_position(pos(mmsi=9, north_m=500.0, sog_mps=0.0, t=50.0))
    spoof = ExternalTrack(id="s", stamp_unix_s=1e12, north_m=-800.0, east_m=0.0, vn_mps=0.0, ve_mps=0.0, mmsi=9)
    assert not tt.update_external_stamped(spoof, now_s=50.0, wall_now_unix_s=1_700_000_000.0)
    assert tt.stats["future_stamp"] == 1
    ok = ExternalTrack(id="s", stamp_unix_s=1_700_000_001.0, north_m=-800.0, east_m=0.0, vn_mps=0.0,
                       ve_mps=0.0, mmsi=9)                         # 1 s ahead: within the tolerance
    assert tt.update_external_stamped(ok, now_s=50.0, wall_now_unix_s=1_700_000_000.0)
    views = tt.tracks(50.0)
    assert [(v.target_id, v.source) for v in views] == [("mmsi:9", "nmea"), ("mmsi:9:zenoh", "zenoh")]


_maybe = lambda s: st.none() | s  # noqa: E731


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(
    st.integers(1, 6),                                   # mmsi
    _maybe(st.floats(-0.05, 0.05)), _maybe(st.floats(-0.05, 0.05)),   # lat/lon offsets
    _maybe(st.floats(0, 50)), _maybe(st.floats(0, 2 * math.pi - 1e-9)), _maybe(st.floats(0, 2 * math.pi - 1e-9)),
    st.floats(0, 500), st.booleans(),                     # time, own ship
    _maybe(st.floats(1, 300)), _maybe(st.floats(1, 60)),  # bow / port dims
), max_size=40), st.floats(0, 600))
def test_random_reports_keep_invariants(reports, now_s):
    tt = TrackTable(ORIGIN, max_tracks=4)
    for mmsi, dlat, dlon, sog, cog, hdg, t, own, bow, port in reports:
        lat = None if dlat is None else 54.0 + dlat
        lon = None if dlon is None else 10.0 + dlon
        tt.update_position(AisPosition(mmsi=mmsi, lat_deg=lat, lon_deg=lon, sog_mps=sog, cog_rad=cog,
                                       heading_rad=hdg, ais_class="A", msg_type=1, received_s=t, own_ship=own))
        tt.update_static(AisStatic(mmsi=mmsi, name=None, callsign=None, ship_type=None, to_bow_m=bow,
                                   to_stern_m=bow, to_port_m=port, to_starboard_m=port, ais_class="A",
                                   msg_type=5, received_s=t))
    tt.prune(now_s)
    targets = tt.targets(now_s)
    assert len(tt) <= 4 and len({t.target_id for t in targets}) == len(targets)
    views = {v.target_id: v for v in tt.tracks(now_s, geodetic=False)}
    for t in targets:
        assert int(t.target_id.split(":")[1]) not in tt.own_mmsi
        assert all(math.isfinite(x) for x in (t.north_m, t.east_m, t.course_rad, t.speed_mps))
        assert 0.0 <= t.course_rad < 2 * math.pi and t.speed_mps >= 0.0
        assert (t.length_m == 0.0) == (t.beam_m == 0.0)
        # the hull if an ellipse (length / beam >= ellipse_min_ratio), else none, grown by the uncertainty
        v = views[t.target_id]
        assert v.shape == "circle" or v.length_m / v.beam_m >= tt.ellipse_min_ratio
        hull = (v.length_m, v.beam_m) if v.shape == "ellipse" else (0.0, 0.0)
        assert (t.length_m, t.beam_m) == pytest.approx((hull[0] + 2 * v.uncertainty_m, hull[1] + 2 * v.uncertainty_m))
    TrackTableMsg.model_validate_json(tt.to_msg(now_s, "alpha").to_json_bytes())


def test_admission_by_range_and_rate_limits():
    tt = TrackTable(ORIGIN, admit_range_m=5000.0, new_tracks_per_s={"zenoh": 2.0}, rate_burst_s=1.0)
    tt.set_own_ship(0.0, 1000.0, 0.0, 0.0, 0.0)
    assert not tt.update_position(pos(mmsi=1, north_m=7000.0, t=0.0))      # 6 km from the own ship
    assert tt.stats["out_of_range"] == 1 and len(tt) == 0
    assert tt.update_position(pos(mmsi=1, north_m=5500.0, t=1.0))          # 4.5 km: admitted
    assert not tt.update_position(pos(mmsi=1, north_m=5500.0, t=1.2))      # the same report again
    assert tt.stats["duplicate"] == 1 and tt.stats["rate_limited"] == 0
    assert not tt.update_position(pos(mmsi=1, north_m=5501.0, t=1.3))      # 0.3 s later: rate-limited
    assert tt.stats["rate_limited"] == 1
    # it leaves the range: that source's report is dropped (nothing stale stays in the decision set)
    assert not tt.update_position(pos(mmsi=1, north_m=6500.0, t=5.0))
    assert tt.targets(5.0) == []
    # a flood of new identities: at most the bucket's burst, then its rate
    ok = [tt.update_external(ExternalTrack(id=f"f{i}", stamp_unix_s=1.0, north_m=100.0 + i, east_m=0.0,
                                           vn_mps=0.0, ve_mps=0.0), report_s=10.0) for i in range(10)]
    assert sum(ok) == 2 and tt.stats["new_rate_limited"] == 8
    assert tt.update_external(ExternalTrack(id="f99", stamp_unix_s=1.0, north_m=100.0, east_m=0.0,
                                            vn_mps=0.0, ve_mps=0.0), report_s=10.6)


def test_plausibility_speed_ceiling():
    tt = TrackTable(ORIGIN)
    assert not tt.update_position(pos(mmsi=1, sog_mps=600.0))
    lat, lon = ORIGIN.to_geodetic(100.0, 0.0)
    assert not tt.update_ais_vessel_msg(_ais_vessel(2, lat, lon, vel_cms=60000), now_s=0.0)
    assert tt.stats["implausible_speed"] == 2 and len(tt) == 0
    assert tt.rejections() == {"implausible_speed": 2}


def test_navigational_status_at_anchor_and_moored():
    tt = TrackTable(ORIGIN, anchor_swing_m=50.0)
    # at anchor, SOG noise 0.8 m/s: a stationary obstacle with its swing circle
    tt.update_position(pos(mmsi=1, north_m=300.0, sog_mps=0.8, cog_deg=90.0, t=0.0, nav_status=1))
    (v,) = tt.tracks(10.0)
    assert v.speed_mps == 0.0 and v.east_m == pytest.approx(0.0, abs=0.01) and v.uncertainty_m == 50.0
    t = only(tt, 10.0)
    assert (t.length_m, t.beam_m) == (100.0, 100.0)
    # "moored" and reporting 8 kn, within its circle: stationary (SOG noise / a stale status)...
    tt.update_position(pos(mmsi=2, north_m=-300.0, sog_mps=4.0, cog_deg=0.0, t=0.0, nav_status=5))
    tt.update_position(pos(mmsi=2, north_m=-290.0, sog_mps=4.0, cog_deg=0.0, t=10.0, nav_status=5))
    v2 = next(v for v in tt.tracks(10.0) if v.mmsi == 2)
    assert v2.speed_mps == 0.0
    # ... until it leaves it: then it is moving whatever its status says
    tt.update_position(pos(mmsi=2, north_m=-200.0, sog_mps=4.0, cog_deg=0.0, t=30.0, nav_status=5))
    v2 = next(v for v in tt.tracks(30.0) if v.mmsi == 2)
    assert v2.speed_mps == 4.0 and tt.stats["status_contradicted"] == 1


def test_lost_threat_is_held_with_growing_uncertainty_until_past_and_clear():
    """Finding 5: a threat whose AIS stops is not dropped (nor 'clear') before its CPA."""
    tt = TrackTable(ORIGIN, stale_after_s=20.0, uncertainty_growth_mps=1.0, uncertainty_grace_s=10.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    tt.update_position(pos(mmsi=8, north_m=-2000.0, sog_mps=0.0, t=0.0))
    tt.note_assessments([_Assess("mmsi:7", risk=True), _Assess("mmsi:8")], 100.0, 0.0)
    assert tt.threat_ids == {"mmsi:7"}
    tt.prune(30.0)
    assert [v.target_id for v in tt.tracks(30.0)] == ["mmsi:7"]          # 8 stale and dropped; 7 held
    (v,) = tt.tracks(30.0)
    assert v.lost and v.north_m == pytest.approx(850.0, abs=0.01) and v.uncertainty_m == pytest.approx(20.0)
    assert tt.pop_notices() == [("lost", "mmsi:7")] and tt.stats["lost"] == 1
    (v,) = tt.tracks(100.0)
    assert v.uncertainty_m == pytest.approx(90.0)
    # decide() still sees it closing: held
    tt.note_assessments([_Assess("mmsi:7", risk=False, tcpa_s=50.0, range_m=500.0)], 100.0, 100.0)
    tt.prune(150.0)
    assert len(tt.tracks(150.0)) == 1
    # past its CPA and beyond the gate plus its uncertainty: released, then dropped
    tt.note_assessments([_Assess("mmsi:7", risk=False, tcpa_s=-10.0, range_m=400.0)], 100.0, 250.0)
    assert tt.pop_notices() == [("released", "mmsi:7")]
    tt.prune(251.0)
    assert tt.tracks(251.0) == [] and len(tt) == 0


def test_a_zenoh_track_with_an_mmsi_alone_is_that_vessel():
    """An external track that carries an MMSI, before any AIS report of that vessel: its entry is the
    vessel's (target id and the MMSI on the track table's view, as published), so AIS joins it later."""
    tt = TrackTable(ORIGIN)
    c = ExternalTrack(id="radar-9", stamp_unix_s=1.0, north_m=1010.0, east_m=0.0, vn_mps=0.0, ve_mps=5.0,
                      mmsi=244660000)
    assert tt.update_external(c, report_s=1.0)
    (v,) = tt.tracks(1.0)
    assert v.target_id == "mmsi:244660000" and v.mmsi == 244660000 and v.source == "zenoh"
    tt.update_position(pos(mmsi=244660000, north_m=1000.0, t=1.5))
    (v,) = tt.tracks(1.5)
    assert v.mmsi == 244660000 and set(v.sources) == {"nmea", "zenoh"}


def test_forged_stopped_reports_through_the_table_do_not_release_a_latched_encounter():
    """Session 21 review, end to end through the table and decide(): a vessel crossing from starboard
    under way (NMEA, class A every 10 s); a spoofer sends two "SOG 0" reports in her name 0.6 s apart
    (past the 0.5 s rate limit) between two of her genuine reports.  Her latched encounter is never
    released: the stop is confirmed only by more than memory.STOP_CONFIRM_S of stopped reports *and* a
    later one, and her next genuine report says she is under way.  A genuine stop (every report from
    then on says so) is released once both hold."""
    import numpy as np

    from service.decision import DecisionSettings, Encounter, OwnShip, decide
    from service.decision.memory import STOP_CONFIRM_S, EncounterMemory

    settings = DecisionSettings(rule8_min_course_change_rad=math.radians(33.0))
    own = OwnShip(0.0, 0.0, 0.0, 5.0)

    def run(reports, until_s):
        tt, mem, classes = TrackTable(ORIGIN), EncounterMemory(), []
        for t in np.arange(0.0, until_s, 0.2):
            t = round(float(t), 1)
            for r in [r for r in reports if r[0] == t]:
                tt.update_position(pos(mmsi=1, north_m=r[1], east_m=r[2], sog_mps=r[3], cog_deg=250.0, t=t))
            d = decide(own, tt.targets(t), settings, memory=mem, now_s=t)
            mem = d.memory
            m = mem.get("mmsi:1")
            classes.append(None if m is None else m.encounter)
        return classes

    # she sails 250 deg at 3 m/s from (300, 200); the own ship is held at the origin (own-ship fixed)
    def at(t, v=3.0):
        return (t, 300.0 + v * math.cos(math.radians(250.0)) * t, 200.0 + v * math.sin(math.radians(250.0)) * t, v)

    genuine = [at(float(t)) for t in range(0, 60, 10)]
    forged = [(21.0, *at(21.0)[1:3], 0.0), (21.6, *at(21.0)[1:3], 0.0)]
    classes = run(sorted(genuine + forged), 60.0)
    assert classes[0] is Encounter.CROSSING_GIVE_WAY
    assert Encounter.NOT_UNDER_WAY not in classes, classes
    # a genuine stop at 20 s, reported every 10 s from then on: released only after STOP_CONFIRM_S
    stop = [at(float(t)) for t in (0, 10)] + [(float(t), *at(20.0)[1:3], 0.0) for t in range(20, 120, 10)]
    classes = run(stop, 20.0 + STOP_CONFIRM_S + 12.0)
    released = [i * 0.2 for i, c in enumerate(classes) if c is not Encounter.CROSSING_GIVE_WAY]
    assert released and 20.0 + STOP_CONFIRM_S < released[0] <= 20.0 + STOP_CONFIRM_S + 0.5, released[:3]
