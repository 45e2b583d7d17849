"""Track table: the own ship is never a target, whatever the source; a full table never drops the
track that was just heard from; an old report never overwrites a newer one (issue 12)."""

from __future__ import annotations

import math
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from test_tracks import ORIGIN, _ais_vessel, pos  # noqa: E402

from protocols.schemas import ExternalTrack  # noqa: E402
from service.tracks import TrackTable  # noqa: E402

OWN = 244000001
OTHER = 244000002


def ids(tt, now_s):
    return sorted(t.target_id for t in tt.targets(now_s))


# -- eviction ---------------------------------------------------------------------------------

def test_full_table_never_evicts_the_track_just_updated():
    """Three vessels at the same range fill the table; two fall silent, the first one created is
    heard from again; a fourth vessel appears.  Whatever the eviction policy (least recently
    updated, or far and stale first), the vessel just heard from stays and a silent one makes room."""
    tt = TrackTable(ORIGIN, max_tracks=3, stale_after_s=30.0)
    for i, t in enumerate((0.0, 1.0, 2.0)):
        tt.update_position(pos(mmsi=100 + i, north_m=1000.0, east_m=10.0 * i, sog_mps=0.0, t=t))
    tt.update_position(pos(mmsi=100, north_m=1000.0, east_m=0.0, sog_mps=0.0, t=50.0))   # heard again
    assert tt.update_position(pos(mmsi=103, north_m=1000.0, east_m=30.0, sog_mps=0.0, t=51.0))
    assert tt.stats["evicted"] == 1 and len(tt) == 3
    live = ids(tt, 51.0)
    assert "mmsi:100" in live and "mmsi:103" in live
    # the one that made room is the one silent the longest (both policies agree on a silent table)
    assert sorted(tt._entries) == ["mmsi:100", "mmsi:102", "mmsi:103"]


def test_eviction_keeps_every_fresh_track_over_many_arrivals():
    """Vessels keep appearing farther out while two near vessels report every second: the two
    are never evicted (the table stays bounded)."""
    tt = TrackTable(ORIGIN, max_tracks=4)
    for k in range(20):
        t = float(k)
        for m in (1, 2):
            tt.update_position(pos(mmsi=m, north_m=300.0, east_m=50.0 * m, sog_mps=0.0, t=t + 0.1))
        tt.update_position(pos(mmsi=1000 + k, north_m=800.0, east_m=-100.0, sog_mps=0.0, t=t + 0.5))
        now = ids(tt, t + 0.5)
        assert "mmsi:1" in now and "mmsi:2" in now, (k, now)
        assert len(tt) <= 4


# -- the own ship is never a target -------------------------------------------------------------

def test_own_mmsi_via_ais_vessel_is_not_a_target():
    """The autopilot's AIS receiver hears the own transponder: AIS_VESSEL with the own MMSI."""
    tt = TrackTable(ORIGIN, own_mmsi=[OWN])
    lat, lon = ORIGIN.to_geodetic(0.0, 0.0)
    assert not tt.update_ais_vessel_msg(_ais_vessel(OWN, lat, lon), now_s=1.0)
    assert not tt.update_ais_vessel(mmsi=OWN, lat_deg=lat, lon_deg=lon, cog_rad=0.0, sog_mps=5.0,
                                    heading_rad=None, report_s=1.0)
    assert tt.update_ais_vessel_msg(_ais_vessel(OTHER, lat, lon), now_s=1.0)
    assert ids(tt, 1.0) == [f"mmsi:{OTHER}"]
    assert tt.stats["own_ship_ignored"] == 2


def test_own_mmsi_via_zenoh_is_not_a_target():
    """A fused radar track tagged with the own MMSI (the radar sees its own ship's AIS): ignored,
    by the configured MMSI and by one learnt from !AIVDO."""
    tt = TrackTable(ORIGIN, own_mmsi=[OWN])
    me = ExternalTrack(id="radar-1", stamp_unix_s=1.0, north_m=0.0, east_m=0.0, vn_mps=0.0, ve_mps=5.0,
                       mmsi=OWN)
    assert not tt.update_external(me, report_s=1.0)
    assert not tt.update_external_stamped(me, now_s=1.0, wall_now_unix_s=2.0)
    assert ids(tt, 1.0) == [] and tt.stats["own_ship_ignored"] == 2
    # an untagged track and a tagged other vessel are targets
    assert tt.update_external(ExternalTrack(id="radar-3", stamp_unix_s=1.0, north_m=500.0, east_m=0.0,
                                            vn_mps=0.0, ve_mps=0.0), report_s=1.5)
    assert tt.update_external(ExternalTrack(id="radar-4", stamp_unix_s=1.0, north_m=-500.0, east_m=0.0,
                                            vn_mps=0.0, ve_mps=0.0, mmsi=244000003), report_s=1.5)
    assert ids(tt, 1.5) == ["ext:radar-3", "mmsi:244000003"]


# -- out of order ---------------------------------------------------------------------------------

def test_out_of_order_external_track_is_ignored():
    """A late-delivered Zenoh sample older than the one held must not move the target back."""
    tt = TrackTable(ORIGIN)
    new = ExternalTrack(id="r", stamp_unix_s=1.0, north_m=300.0, east_m=0.0, vn_mps=0.0, ve_mps=0.0)
    old = ExternalTrack(id="r", stamp_unix_s=1.0, north_m=100.0, east_m=0.0, vn_mps=0.0, ve_mps=0.0)
    assert tt.update_external(new, report_s=10.0)
    assert not tt.update_external(old, report_s=8.0)
    assert tt.stats["stale_report"] == 1
    (t,) = tt.targets(10.0)
    assert t.north_m == pytest.approx(300.0)
    # a newer one is taken
    assert tt.update_external(old, report_s=11.0)
    (t,) = tt.targets(11.0)
    assert t.north_m == pytest.approx(100.0)


# -- published counters and fields (mutation survivors, docs/testing.md) -----------------------------

def test_counters_name_what_was_received():
    from test_tracks import static
    tt = TrackTable(ORIGIN)
    tt.update_position(pos(mmsi=1, t=0.0))
    tt.update_static(static(mmsi=1, name="ONE", t=0.0))
    assert (tt.stats["positions"], tt.stats["statics"]) == (1, 1)


def test_ais_vessel_cog_36000_is_unknown_even_when_flagged_valid():
    """COG 36000 cdeg is "not available": the heading is used, never north."""
    tt = TrackTable(ORIGIN)
    lat, lon = ORIGIN.to_geodetic(100.0, 0.0)
    assert tt.update_ais_vessel_msg(_ais_vessel(7, lat, lon, cog_cdeg=36000, hdg_cdeg=9000), now_s=0.0)
    (v,) = tt.tracks(0.0)
    assert v.course_rad == pytest.approx(math.pi / 2)
    assert tt.update_ais_vessel_msg(_ais_vessel(8, lat, lon, cog_cdeg=35999, hdg_cdeg=9000), now_s=0.0)
    v8 = next(v for v in tt.tracks(0.0) if v.mmsi == 8)
    assert v8.course_rad == pytest.approx(math.radians(359.99))


def test_default_range_limit_is_50_km():
    tt = TrackTable(ORIGIN)
    tt.update_position(pos(mmsi=1, north_m=49_999.0, sog_mps=0.0))
    tt.update_position(pos(mmsi=2, north_m=50_000.6, sog_mps=0.0))
    assert ids(tt, 0.0) == ["mmsi:1"]


def test_bad_staleness_setting_is_named():
    with pytest.raises(ValueError, match="stale_after_s must be > 0"):
        TrackTable(ORIGIN, stale_after_s=0.0)


def test_track_table_message_carries_the_utc_time():
    tt = TrackTable(ORIGIN)
    tt.update_position(pos(mmsi=1, t=0.0))
    m = tt.to_msg(0.0, "boat", utc_iso="2026-12-17T18:00:00Z")
    assert m.utc_iso == "2026-12-17T18:00:00Z" and m.vessel == "boat" and len(m.tracks) == 1
    assert m.origin_lat_deg == pytest.approx(54.0) and m.origin_lon_deg == pytest.approx(10.0)


def test_duck_typed_external_track_without_an_mmsi_attribute():
    """update_external takes any object with the ExternalTrack fields; one without ``mmsi`` at all
    is an untagged track, not an error."""
    from types import SimpleNamespace
    tt = TrackTable(ORIGIN)
    tr = SimpleNamespace(id="cam-1", lat_deg=None, lon_deg=None, north_m=200.0, east_m=0.0,
                         course_speed=lambda: (math.pi, 2.0))
    assert tt.update_external(tr, report_s=0.0)
    assert ids(tt, 0.0) == ["ext:cam-1"] and tt.stats["invalid"] == 0


def test_course_in_degrees_is_always_below_360():
    """A course a hair below north (rounding) is published as 0 deg, never 360 (the schema's range)."""
    from service.tracks import _deg360
    assert _deg360(-1e-20) == 0.0 and _deg360(2 * math.pi) == 0.0
    assert _deg360(math.pi) == pytest.approx(180.0)


def test_update_static_says_it_took_the_report():
    from test_tracks import static
    tt = TrackTable(ORIGIN)
    assert tt.update_static(static(mmsi=3, name="THREE")) is True


def test_out_of_order_ais_report_is_counted():
    tt = TrackTable(ORIGIN)
    assert tt.update_position(pos(mmsi=1, north_m=100.0, t=10.0))
    assert not tt.update_position(pos(mmsi=1, north_m=0.0, t=9.0))
    assert tt.stats["stale_report"] == 1


def test_implausible_ais_vessel_changes_no_static_data():
    """A refused (implausible) AIS_VESSEL does not rename or resize the vessel of its MMSI either
    (found by the closed-loop fuzz test: its name and dimensions used to be merged): a spoofed
    report could otherwise shrink a real ship's hull to a dot."""
    from test_tracks import ORIGIN as O, _ais_vessel as av

    tt = TrackTable(O, antenna_offset=False)
    lat, lon = O.to_geodetic(500.0, 0.0)
    assert tt.update_ais_vessel_msg(av(244660000, lat, lon, dims=(150, 40, 15, 15)), now_s=10.0)
    (v,) = tt.tracks(10.0)
    assert (v.length_m, v.beam_m, v.name) == (190.0, 30.0, "SHIP ONE")
    fast = av(244660000, lat, lon, vel_cms=4000, dims=(1, 1, 1, 1))      # 40 m/s > 50 kn
    fast.name = b"SPOOF"
    assert not tt.update_ais_vessel_msg(fast, now_s=11.0)
    assert tt.stats["implausible_speed"] == 1
    (v,) = tt.tracks(11.0)
    assert (v.length_m, v.beam_m, v.name) == (190.0, 30.0, "SHIP ONE")


# -- issue 12, mutation survivors (sample of the split track table) -----------------------------------

def test_an_own_mmsi_configured_later_drops_the_track_that_is_the_own_ship():
    """The own transponder was heard (and tracked) before its MMSI was known: once the MMSI is added,
    that track - where the own ship is - is no target any more; a vessel elsewhere with that MMSI
    (moving independently: someone else's transponder) is kept."""
    tt = TrackTable(ORIGIN)
    tt.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)
    tt.update_position(pos(mmsi=OWN, north_m=2.0, east_m=0.0, sog_mps=5.0, cog_deg=0.0, t=0.0))
    tt.update_position(pos(mmsi=OTHER, north_m=800.0, east_m=0.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    assert ids(tt, 0.0) == [f"mmsi:{OWN}", f"mmsi:{OTHER}"]
    tt.add_own_mmsi(OWN)
    assert ids(tt, 0.0) == [f"mmsi:{OTHER}"] and len(tt) == 1
    tt.add_own_mmsi(OTHER)                      # 800 m off, on an opposite course: not the own ship
    assert ids(tt, 0.0) == [f"mmsi:{OTHER}"]


def test_maybe_prune_drops_stale_tracks_at_most_once_per_period():
    tt = TrackTable(ORIGIN, stale_after_s=20.0)
    tt.update_position(pos(mmsi=1, north_m=500.0, sog_mps=0.0, t=0.0))
    tt.update_position(pos(mmsi=2, north_m=600.0, sog_mps=0.0, t=0.0))
    assert tt.maybe_prune(1.0) == 0 and len(tt) == 2
    tt.update_position(pos(mmsi=2, north_m=600.0, sog_mps=0.0, t=100.0))
    gone = tt.maybe_prune(100.0 + tt.static_keep_s)        # 1 silent far beyond stale and static keep
    assert gone >= 1 and "mmsi:1" not in tt._entries
    tt.update_position(pos(mmsi=3, north_m=700.0, sog_mps=0.0, t=0.0))
    assert tt.maybe_prune(100.5 + tt.static_keep_s) == 0     # within every_s (1 s) of the last prune
    assert "mmsi:3" in tt._entries
    assert tt.maybe_prune(101.0 + tt.static_keep_s) == 1     # 1 s later: pruned


def test_a_lost_ellipse_grows_in_length_and_beam_by_its_uncertainty():
    """A long hull whose reports stopped while it is a threat: the decision core sees the hull grown
    by twice the uncertainty both ways (never narrower than the reported beam)."""
    from test_tracks import _Assess, static
    tt = TrackTable(ORIGIN, stale_after_s=20.0, uncertainty_growth_mps=1.0, uncertainty_grace_s=10.0,
                    ellipse_min_ratio=3.0)
    tt.update_static(static(mmsi=7, bow=80.0, stern=20.0, port=10.0, stbd=10.0, t=0.0))
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    tt.note_assessments([_Assess("mmsi:7", risk=True)], 100.0, 0.0)
    tt.prune(30.0)
    (v,) = tt.tracks(30.0)
    (t,) = tt.targets(30.0)
    assert v.lost and v.shape == "ellipse" and v.uncertainty_m == pytest.approx(20.0)
    assert (t.length_m, t.beam_m) == pytest.approx((100.0 + 40.0, 20.0 + 40.0))


def test_the_published_track_carries_the_hull_dimensions():
    from test_tracks import static
    tt = TrackTable(ORIGIN, ellipse_min_ratio=3.0)
    tt.update_static(static(mmsi=7, bow=80.0, stern=20.0, port=4.0, stbd=6.0, name="LONG", t=0.0))
    tt.update_position(pos(mmsi=7, north_m=500.0, t=0.0))
    (tr,) = tt.to_msg(1.0, vessel="alpha", utc_iso="2026-12-17T18:00:00Z").tracks
    assert (tr.length_m, tr.beam_m) == (100.0, 10.0)


def test_a_vessel_with_the_own_mmsi_moving_otherwise_is_a_target():
    """Where the own ship is, but on another course: not the own transponder (someone else's with
    our MMSI, or a spoof) - a target, counted, whether heard by AIS or tagged on a Zenoh track."""
    tt = TrackTable(ORIGIN, own_mmsi=[OWN])
    tt.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)                      # 5 m/s north
    assert tt.update_position(pos(mmsi=OWN, north_m=3.0, sog_mps=5.0, cog_deg=180.0, t=0.0))   # 5 m/s south
    assert ids(tt, 0.0) == [f"mmsi:{OWN}"] and tt.stats["own_mmsi_elsewhere"] == 1
    tt2 = TrackTable(ORIGIN, own_mmsi=[OWN])
    tt2.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)
    far = ExternalTrack(id="radar-9", stamp_unix_s=1.0, north_m=800.0, east_m=0.0, vn_mps=-5.0, ve_mps=0.0,
                        mmsi=OWN)
    assert tt2.update_external(far, report_s=0.0)
    assert ids(tt2, 0.0) == [f"mmsi:{OWN}"] and tt2.stats["own_mmsi_elsewhere"] == 1


def test_an_external_track_beyond_the_range_or_unreadable_is_refused_and_counted():
    tt = TrackTable(ORIGIN, admit_range_m=1000.0)
    tt.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)
    assert not tt.update_external(ExternalTrack(id="far", stamp_unix_s=1.0, north_m=5000.0, east_m=0.0,
                                                vn_mps=0.0, ve_mps=0.0), report_s=0.0)
    assert tt.stats["out_of_range"] == 1

    class Broken:
        id, mmsi, lat_deg, north_m, east_m = "b", None, None, 100.0, 0.0

        def course_speed(self):
            return float("nan"), 1.0

    assert not tt.update_external(Broken(), report_s=0.0)
    assert not tt.update_external(ExternalTrack(id="fast", stamp_unix_s=1.0, north_m=500.0, east_m=0.0,
                                                vn_mps=60.0, ve_mps=0.0), report_s=0.0)
    assert ids(tt, 0.0) == [] and tt.rejections() == {"out_of_range": 1, "invalid": 1, "implausible_speed": 1}


def test_a_lost_threat_is_released_only_beyond_the_gate_plus_its_uncertainty():
    """Rule 8(d), 'finally past and clear': past its CPA, and farther than clear_range_m plus how far
    it may have gone since its reports stopped."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=20.0, uncertainty_growth_mps=1.0, uncertainty_grace_s=10.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    tt.note_assessments([_Assess("mmsi:7", risk=True)], 100.0, 0.0)
    tt.prune(30.0)
    assert tt.pop_notices() == [("lost", "mmsi:7")]
    (v,) = tt.tracks(30.0)
    assert v.uncertainty_m == pytest.approx(20.0)
    tt.note_assessments([_Assess("mmsi:7", tcpa_s=-10.0, range_m=115.0)], 100.0, 30.0)   # 115 < 100 + 20
    assert tt.threat_ids == {"mmsi:7"} and tt.pop_notices() == []
    tt.note_assessments([_Assess("mmsi:7", tcpa_s=-10.0, range_m=125.0)], 100.0, 30.0)
    assert tt.threat_ids == frozenset() and tt.pop_notices() == [("released", "mmsi:7")]
    assert tt.stats["lost_released"] == 1
    # heard again after the release: an ordinary track again, not a lost one "found"
    tt.update_position(pos(mmsi=7, north_m=-130.0, sog_mps=5.0, cog_deg=180.0, t=31.0))
    assert tt.pop_notices() == [] and not tt.tracks(31.0)[0].lost


def test_a_live_threat_that_passes_clear_is_no_threat_but_stays_tracked():
    """Not lost (its reports go on): no 'released' notice and its track stays."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN)
    tt.update_position(pos(mmsi=8, north_m=500.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    tt.note_assessments([_Assess("mmsi:8", risk=True)], 100.0, 0.0)
    assert tt.threat_ids == {"mmsi:8"}
    tt.note_assessments([_Assess("mmsi:8", tcpa_s=-10.0, range_m=500.0)], 100.0, 1.0)
    assert tt.threat_ids == frozenset() and tt.pop_notices() == []
    assert ids(tt, 1.0) == ["mmsi:8"] and tt.stats.get("lost_released", 0) == 0


def test_a_threat_named_by_its_disagreeing_sources_view_is_the_vessel():
    """decide() sees '<id>:<source>' for a source that disagrees with the fused one: it is still that
    vessel (kept as a threat); an id that only looks like one is not."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN)
    tt.update_position(pos(mmsi=8, north_m=500.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    assert tt.base_id("mmsi:8:zenoh") == "mmsi:8" and tt.base_id("mmsi:8") == "mmsi:8"
    assert tt.base_id("mmsi:9:zenoh") == "mmsi:9:zenoh" and tt.base_id("mmsi:8:bogus") == "mmsi:8:bogus"
    assert tt.base_id("ext:r") == "ext:r"
    tt.note_assessments([_Assess("mmsi:8:zenoh", risk=True)], 100.0, 0.0)
    assert tt.threat_ids == {"mmsi:8"}


def test_an_ais_name_is_cut_at_the_first_nul_and_padding_removed():
    from service.tracktable.model import _text
    assert _text(b"NORDIC STAR\0\0\0junk") == "NORDIC STAR"
    assert _text(b"AB@@@@@@") == "AB" and _text("SEA@WOLF\0x") == "SEA WOLF"
    assert _text(b"\xffABC") == "\ufffdABC"                  # not ASCII: replaced, not an exception
    assert _text(b"\0") is None and _text("  ") is None and _text(None) is None


def test_unknown_track_sources_are_a_configuration_error_naming_them():
    with pytest.raises(ValueError, match=r"unknown track sources in stale_after_s: \['sonar'\]"):
        TrackTable(ORIGIN, stale_after_s={"sonar": 1.0})


def test_a_lost_threat_expires_after_lost_hold_max_s_and_is_told():
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=20.0, lost_hold_max_s=100.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    tt.note_assessments([_Assess("mmsi:7", risk=True)], 100.0, 0.0)
    tt.prune(30.0)
    assert tt.pop_notices() == [("lost", "mmsi:7")] and tt.threat_ids == {"mmsi:7"}
    tt.prune(90.0)
    assert tt.pop_notices() == [] and [v.target_id for v in tt.tracks(90.0)] == ["mmsi:7"]
    from test_tracks import static
    tt.update_static(static(mmsi=7, name="QUIET", t=95.0))    # its static data is fresh: the entry stays
    tt.prune(101.0)                                       # 101 s after its last report
    assert len(tt) == 1
    assert tt.pop_notices() == [("expired", "mmsi:7")] and tt.threat_ids == frozenset()
    assert tt.stats["lost_expired"] == 1 and tt.tracks(101.0) == []


def test_a_lost_threat_heard_from_two_sources_is_held_from_the_preferred_one():
    """AIS and a Zenoh track of the same vessel both stop: one lost view, dead-reckoned from the
    higher-priority source's last report."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=20.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    tt.update_external(ExternalTrack(id="r7", stamp_unix_s=1.0, north_m=1010.0, east_m=0.0, vn_mps=-5.0,
                                     ve_mps=0.0, mmsi=7), report_s=0.0)
    (v,) = tt.tracks(0.0)
    assert v.sources == ("nmea", "zenoh") and tt.stats["external"] == 1 and tt.stats["positions"] == 1
    tt.note_assessments([_Assess("mmsi:7", risk=True)], 100.0, 0.0)
    tt.prune(30.0)
    (v,) = tt.tracks(30.0)
    assert v.lost and v.source == "nmea" and v.sources == () and v.north_m == pytest.approx(850.0, abs=0.01)


def test_one_source_track_names_its_source_and_keeps_the_ship_type():
    from protocols.nmea import AisStatic
    tt = TrackTable(ORIGIN)
    tt.update_position(pos(mmsi=9, north_m=300.0, t=0.0))
    tt.update_static(AisStatic(mmsi=9, name="TUG", callsign=None, ship_type=52, to_bow_m=None, to_stern_m=None,
                               to_port_m=None, to_starboard_m=None, ais_class="A", msg_type=5, received_s=0.0))
    (v,) = tt.tracks(0.0)
    assert v.sources == ("nmea",) and v.source == "nmea" and v.ship_type == 52 and v.name == "TUG"


def test_a_report_with_speed_but_no_course_is_held_and_its_region_grows_from_the_report():
    """SOG known but neither COG nor heading: not extrapolated (course unknown), counted, and its
    uncertainty grows from the report time (no grace), as fast as the vessel moves (5 m/s, any way)."""
    tt = TrackTable(ORIGIN, uncertainty_growth_mps=2.0, uncertainty_grace_s=10.0)
    tt.update_position(pos(mmsi=4, north_m=300.0, sog_mps=5.0, cog_deg=None, hdg_deg=None, t=0.0))
    (t,) = tt.targets(5.0)
    (v,) = tt.tracks(5.0)
    assert t.speed_mps == 0.0 and t.north_m == pytest.approx(300.0, abs=0.01)
    assert v.uncertainty_m == pytest.approx(25.0) and tt.stats["uncertain_motion"] == 1


def test_sources_agree_on_velocity_component_by_component():
    """A Zenoh track where the AIS one is, at the same velocity (5 m/s on 045): one track; 3.5 m/s
    more to the east: a disagreeing source, shown as its own view."""
    tt = TrackTable(ORIGIN)
    v45 = 5.0 * math.sqrt(0.5)
    for m, dve in ((5, 0.0), (6, 3.5)):
        tt.update_position(pos(mmsi=m, north_m=400.0 * m, sog_mps=5.0, cog_deg=45.0, t=0.0))
        tt.update_external(ExternalTrack(id=f"r{m}", stamp_unix_s=1.0, north_m=400.0 * m, east_m=0.0,
                                         vn_mps=v45, ve_mps=v45 + dve, mmsi=m), report_s=0.0)
    assert [v.target_id for v in tt.tracks(0.0)] == ["mmsi:5", "mmsi:6", "mmsi:6:zenoh"]
    assert tt.stats["disagreements"] == 1


def test_a_short_stale_time_is_a_valid_setting():
    tt = TrackTable(ORIGIN, stale_after_s=0.5)
    tt.update_position(pos(mmsi=1, north_m=100.0, sog_mps=0.0, t=0.0))
    assert ids(tt, 0.4) == ["mmsi:1"] and ids(tt, 0.6) == []


def test_a_threat_whose_reports_went_stale_between_prunes_is_still_a_target():
    """decide() must not lose a threat because the periodic prune has not run yet: stale but
    holdable, it is shown as lost (dead-reckoned) at once."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=20.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    tt.update_position(pos(mmsi=8, north_m=-1000.0, sog_mps=0.0, t=0.0))
    tt.note_assessments([_Assess("mmsi:7", risk=True), _Assess("mmsi:8")], 100.0, 0.0)
    views = tt.tracks(30.0)                         # no prune since t = 0
    assert [v.target_id for v in views] == ["mmsi:7"] and views[0].lost
    assert ids(tt, 30.0) == ["mmsi:7"] and views[0].north_m == pytest.approx(850.0, abs=0.01)
    assert tt.tracks(30.0 + tt.lost_hold_max_s + 1.0) == []     # not beyond the hold


def test_a_second_report_with_the_same_stamp_is_not_an_older_one():
    """'stale_report' is for a report older than the one held; one with the same stamp is only too
    soon (rate limit), and with no interval configured it is taken."""
    tt = TrackTable(ORIGIN)
    assert tt.update_external(ExternalTrack(id="r", stamp_unix_s=1.0, north_m=300.0, east_m=0.0, vn_mps=0.0,
                                            ve_mps=0.0), report_s=5.0)
    assert not tt.update_external(ExternalTrack(id="r", stamp_unix_s=1.0, north_m=310.0, east_m=0.0, vn_mps=0.0,
                                                ve_mps=0.0), report_s=5.0)
    assert tt.stats.get("stale_report", 0) == 0 and tt.stats["rate_limited"] == 1
    tt0 = TrackTable(ORIGIN, min_report_interval_s={"zenoh": 0.0})
    tt0.update_external(ExternalTrack(id="r", stamp_unix_s=1.0, north_m=300.0, east_m=0.0, vn_mps=0.0,
                                      ve_mps=0.0), report_s=5.0)
    assert tt0.update_external(ExternalTrack(id="r", stamp_unix_s=1.0, north_m=310.0, east_m=0.0, vn_mps=0.0,
                                             ve_mps=0.0), report_s=5.0)
    assert tt0.targets(5.0)[0].north_m == pytest.approx(310.0)


# -- issue 12, session 8: survivors of the seed-23 sample ---------------------------------------

def test_a_vessel_reporting_sog_zero_is_not_moving():
    """SOG 0 with a course: moored or stopped - it stays where it reported, at 0 m/s."""
    tt = TrackTable(ORIGIN)
    tt.update_position(pos(mmsi=1, north_m=500.0, sog_mps=0.0, cog_deg=90.0, t=0.0))
    (t,) = tt.targets(30.0)
    assert t.speed_mps == 0.0 and (t.north_m, t.east_m) == pytest.approx((500.0, 0.0), abs=0.01)


def test_class_b_reporting_and_lost_times_switch_at_2_knots():
    """ITU-R M.1371 Table 1 / IEC 62388: a class B vessel at <= 2 kn reports every 3 min (lost after
    18 min), above 2 kn every 30 s (lost after 3 min)."""
    from service.tracktable.model import KNOT_MPS, ais_timing
    assert ais_timing("B", False, 2.0 * KNOT_MPS) == (1080.0, 180.0)
    assert ais_timing("B", False, 2.01 * KNOT_MPS) == (180.0, 30.0)
    assert ais_timing("B", False, 2.5 * KNOT_MPS) == (180.0, 30.0)
    assert ais_timing("B", False, 1.0 * KNOT_MPS) == (1080.0, 180.0)


def test_a_circle_grows_by_any_uncertainty_however_small():
    """A report 0.3 s beyond the grace: 0.3 m of uncertainty, a circle 0.6 m across for decide()."""
    tt = TrackTable(ORIGIN, uncertainty_growth_mps=1.0, uncertainty_grace_s=12.0)
    tt.update_position(pos(mmsi=1, north_m=500.0, sog_mps=0.0, t=0.0))
    (t,) = tt.targets(12.3)
    assert (t.length_m, t.beam_m) == pytest.approx((0.6, 0.6))


def test_a_lost_threat_at_its_cpa_or_exactly_at_the_gate_is_not_released():
    """Released only once *past* the CPA (TCPA < 0, not = 0) and *farther* than the gate plus its
    uncertainty (100 + 20 m: 120 m is not farther)."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=20.0, uncertainty_growth_mps=1.0, uncertainty_grace_s=10.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    tt.note_assessments([_Assess("mmsi:7", risk=True)], 100.0, 0.0)
    tt.prune(30.0)
    assert tt.pop_notices() == [("lost", "mmsi:7")]
    tt.note_assessments([_Assess("mmsi:7", tcpa_s=0.0, range_m=500.0)], 100.0, 30.0)
    assert tt.threat_ids == {"mmsi:7"}
    tt.note_assessments([_Assess("mmsi:7", tcpa_s=-10.0, range_m=120.0)], 100.0, 30.0)
    assert tt.threat_ids == {"mmsi:7"} and tt.pop_notices() == []


def test_a_lost_threat_is_held_for_lost_hold_max_s_from_its_last_report_whatever_the_clock():
    """At autopilot time 1000 s (not 0): held up to and including lost_hold_max_s after its last
    report, expired just after."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=20.0, lost_hold_max_s=100.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=5.0, cog_deg=180.0, t=1000.0))
    tt.note_assessments([_Assess("mmsi:7", risk=True)], 100.0, 1000.0)
    tt.prune(1030.0)
    assert tt.pop_notices() == [("lost", "mmsi:7")]
    tt.prune(1100.0)                                   # exactly lost_hold_max_s after
    assert tt.pop_notices() == [] and tt.threat_ids == {"mmsi:7"}
    tt.prune(1100.5)
    assert tt.pop_notices() == [("expired", "mmsi:7")] and tt.threat_ids == frozenset()


def test_static_data_is_kept_for_static_keep_s_inclusive():
    from test_tracks import static
    tt = TrackTable(ORIGIN, stale_after_s=10.0, static_keep_s=100.0)
    tt.update_position(pos(mmsi=3, north_m=300.0, t=0.0))
    tt.update_static(static(mmsi=3, name="THREE", t=0.0))
    assert tt.prune(100.0) == 0 and len(tt) == 1       # 100 s: not more than static_keep_s
    assert tt.prune(100.5) == 1 and len(tt) == 0


def test_an_own_mmsi_report_without_a_position_is_own_data_not_a_missing_position():
    tt = TrackTable(ORIGIN, own_mmsi=[OWN])
    assert not tt.update_ais_vessel(mmsi=OWN, lat_deg=None, lon_deg=None, cog_rad=0.0, sog_mps=5.0,
                                    heading_rad=None, report_s=1.0)
    assert tt.stats["own_ship_ignored"] == 1 and tt.stats.get("position_not_available", 0) == 0
    assert not tt.update_ais_vessel(mmsi=OTHER, lat_deg=None, lon_deg=None, cog_rad=0.0, sog_mps=5.0,
                                    heading_rad=None, report_s=1.0)
    assert tt.stats["own_ship_ignored"] == 1 and tt.stats["position_not_available"] == 1


def test_a_report_with_a_non_finite_value_is_refused():
    tt = TrackTable(ORIGIN)
    assert tt.update_position(pos(mmsi=1, north_m=300.0, sog_mps=float("nan"), t=0.0)) is False
    assert tt.update_position(pos(mmsi=2, north_m=300.0, cog_deg=float("inf"), t=0.0)) is False
    assert len(tt) == 0 and tt.stats["invalid"] == 2


def test_static_reports_before_the_first_position_are_merged():
    """Class B static data comes in two parts (24A name, 24B call sign and dimensions), maybe before
    any position: the track gets both."""
    from protocols.nmea import AisStatic
    tt = TrackTable(ORIGIN)
    tt.update_static(AisStatic(mmsi=9, name="SKIFF", callsign=None, ship_type=None, to_bow_m=None, to_stern_m=None,
                               to_port_m=None, to_starboard_m=None, ais_class="B", msg_type=24, received_s=0.0))
    tt.update_static(AisStatic(mmsi=9, name=None, callsign="CS9", ship_type=37, to_bow_m=4.0, to_stern_m=2.0,
                               to_port_m=1.0, to_starboard_m=1.0, ais_class="B", msg_type=24, received_s=1.0))
    tt.update_position(pos(mmsi=9, north_m=300.0, t=2.0))
    (v,) = tt.tracks(2.0)
    assert (v.name, v.callsign, v.ship_type, v.length_m, v.beam_m) == ("SKIFF", "CS9", 37, 6.0, 2.0)


def test_an_ais_vessel_report_without_a_position_still_gives_the_vessels_name():
    """AIS_VESSEL without a valid position: no track yet, but its static data is kept for the track
    its next position makes (not so for an own MMSI: test_implausible...)."""
    tt = TrackTable(ORIGIN, antenna_offset=False)
    assert not tt.update_ais_vessel_msg(_ais_vessel(OTHER, 0.0, 0.0), now_s=0.0)     # 0/0: not available
    assert tt.stats["position_not_available"] == 1
    tt.update_position(pos(mmsi=OTHER, north_m=300.0, t=1.0))
    (v,) = tt.tracks(1.0)
    assert v.name == "SHIP ONE" and v.callsign == "CALL1"


def test_an_ais_vessel_report_just_heard_is_dated_now():
    """tslc 0: the report is of now (age 0), not a second old."""
    tt = TrackTable(ORIGIN, antenna_offset=False)
    lat, lon = ORIGIN.to_geodetic(300.0, 0.0)
    assert tt.update_ais_vessel_msg(_ais_vessel(OTHER, lat, lon, tslc=0), now_s=10.0)
    (v,) = tt.tracks(10.0)
    assert v.age_s == 0.0


def _zenoh(id_, n, e, t, mmsi=None, vn=0.0, ve=0.0):
    return ExternalTrack(id=id_, stamp_unix_s=1.0, north_m=n, east_m=e, vn_mps=vn, ve_mps=ve, mmsi=mmsi), t


def test_sources_agree_within_the_fusion_gate_widened_by_each_ones_uncertainty():
    """Same vessel by AIS and Zenoh, 160 m apart (gate 150 m): one track when either report is old
    enough to be 18 m uncertain (150 + 18 > 160), a disagreeing view when 200 m apart; anywhere in
    the frame (here 1 km east)."""
    tt = TrackTable(ORIGIN, stale_after_s=60.0, uncertainty_growth_mps=1.0, uncertainty_grace_s=12.0)
    # vessel 5: the AIS report is the old one; vessel 6: the Zenoh one; vessel 7: too far apart
    for m, t_ais, t_zen, gap in ((5, 0.0, 30.0, 160.0), (6, 30.0, 0.0, 160.0), (7, 0.0, 30.0, 200.0)):
        tt.update_position(pos(mmsi=m, north_m=1000.0 * m, east_m=1000.0, sog_mps=0.0, t=t_ais))
        tt.update_external(*_zenoh(f"r{m}", 1000.0 * m, 1000.0 + gap, t_zen, mmsi=m))
    views = tt.tracks(30.0)
    assert [v.target_id for v in views] == ["mmsi:5", "mmsi:6", "mmsi:7", "mmsi:7:zenoh"]
    assert tt.stats["disagreements"] == 1
    # the disagreeing view is a full track: placed on the chart too
    dis = views[-1]
    assert (dis.lat_deg, dis.lon_deg) == pytest.approx(ORIGIN.to_geodetic(7000.0, 1200.0), abs=1e-9)


def test_the_decision_range_limit_counts_east_as_well_as_north():
    tt = TrackTable(ORIGIN, max_range_m=1000.0)
    tt.update_position(pos(mmsi=1, north_m=0.0, east_m=999.0, sog_mps=0.0))
    tt.update_position(pos(mmsi=2, north_m=0.0, east_m=1001.0, sog_mps=0.0))
    tt.update_position(pos(mmsi=3, north_m=800.0, east_m=800.0, sog_mps=0.0))
    assert ids(tt, 0.0) == ["mmsi:1"]


def test_the_published_track_has_its_latitude_and_longitude():
    tt = TrackTable(ORIGIN)
    tt.update_position(pos(mmsi=1, north_m=300.0, east_m=-200.0, sog_mps=0.0))
    (m,) = tt.to_msg(0.0, "boat").tracks
    assert (m.lat_deg, m.lon_deg) == pytest.approx(ORIGIN.to_geodetic(300.0, -200.0), abs=1e-9)


def test_the_staleness_error_says_what_is_wrong():
    with pytest.raises(ValueError, match=r"^stale_after_s must be > 0$"):
        TrackTable(ORIGIN, stale_after_s=-1.0)


def test_the_own_ship_is_not_extrapolated_more_than_10_s():
    """Own-ship agreement of a report 20 s older than the own fix: the own ship is taken back 10 s
    only (50 m at 5 m/s), so an own-MMSI report 50 m behind, on the same course, is the own ship."""
    tt = TrackTable(ORIGIN, own_mmsi=[OWN], own_ship_gate_m=3.0)
    tt.set_own_ship(100.0, 0.0, 0.0, 5.0, 0.0)
    assert not tt.update_position(pos(mmsi=OWN, north_m=-50.0, sog_mps=5.0, cog_deg=0.0, t=80.0))
    assert tt.stats["own_ship_ignored"] == 1 and ids(tt, 100.0) == []


def test_a_full_table_evicts_the_vessel_farthest_now_dead_reckoned():
    """Table of 2: A reported at the own ship at t=0 moving 10 m/s on 030 (1000 m off at t=100),
    B 2000 m north, stopped.  A newcomer at 1500 m at t=100: B, the farthest now, makes room."""
    tt = TrackTable(ORIGIN, max_tracks=2, stale_after_s=300.0)
    tt.update_position(pos(mmsi=1, north_m=0.0, east_m=0.0, sog_mps=10.0, cog_deg=30.0, t=0.0))
    tt.update_position(pos(mmsi=2, north_m=2000.0, east_m=0.0, sog_mps=0.0, cog_deg=90.0, t=0.0))
    assert tt.update_position(pos(mmsi=3, north_m=-1500.0, sog_mps=0.0, t=100.0))
    assert sorted(tt._entries) == ["mmsi:1", "mmsi:3"] and tt.stats["evicted_far"] == 1


def test_range_admission_gate_for_the_nmea_ingest():
    """``admits``: a new vessel beyond admit_range_m of the own ship is refused before decoding
    (counted), one within it, an own MMSI or a vessel already tracked always pass."""
    tt = TrackTable(ORIGIN, admit_range_m=1000.0, own_mmsi=[OWN])
    tt.set_own_ship(0.0, 3000.0, 0.0, 0.0, 0.0)
    near, far = ORIGIN.to_geodetic(3500.0, 0.0), ORIGIN.to_geodetic(0.0, 0.0)
    assert tt.admits(1, *near, 0.0) is True
    assert tt.admits(2, *far, 0.0) is False and tt.stats["out_of_range"] == 1
    assert tt.admits(OWN, *far, 0.0) is True
    tt.update_position(pos(mmsi=1, north_m=3500.0, sog_mps=0.0, t=0.0))
    tt.set_own_ship(1.0, 0.0, 0.0, 0.0, 0.0)
    assert tt.admits(1, *near, 1.0) is True               # in the table: always
    # no own-ship fix: range from the frame origin
    tt.clear_own_ship()
    assert tt.admits(3, *near, 2.0) is False and tt.admits(4, *far, 2.0) is True
    assert not tt.update_position(pos(mmsi=5, north_m=3500.0, sog_mps=0.0, t=2.0))


def test_an_external_track_in_latitude_and_longitude_beyond_the_range_is_refused():
    tt = TrackTable(ORIGIN, admit_range_m=1000.0)
    tt.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)
    lat, lon = ORIGIN.to_geodetic(5000.0, 0.0)
    far = ExternalTrack(id="far", stamp_unix_s=1.0, lat_deg=lat, lon_deg=lon, vn_mps=0.0, ve_mps=0.0, mmsi=OTHER)
    assert not tt.update_external(far, report_s=0.0)
    assert tt.stats["out_of_range"] == 1 and len(tt) == 0


def test_a_zenoh_track_with_the_own_mmsi_where_the_own_ship_is_but_moving_otherwise_is_a_target():
    tt = TrackTable(ORIGIN, own_mmsi=[OWN])
    tt.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)                      # 5 m/s north
    other = ExternalTrack(id="radar-9", stamp_unix_s=1.0, north_m=5.0, east_m=0.0, vn_mps=-5.0, ve_mps=0.0,
                          mmsi=OWN)
    assert tt.update_external(other, report_s=0.0)
    assert ids(tt, 0.0) == [f"mmsi:{OWN}"] and tt.stats["own_mmsi_elsewhere"] == 1
    me = ExternalTrack(id="radar-1", stamp_unix_s=1.0, north_m=5.0, east_m=0.0, vn_mps=5.0, ve_mps=0.0, mmsi=OWN)
    tt2 = TrackTable(ORIGIN, own_mmsi=[OWN])
    tt2.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)
    assert not tt2.update_external(me, report_s=0.0) and tt2.stats["own_ship_ignored"] == 1


def test_external_stamps_up_to_the_future_tolerance_are_taken_and_a_bad_one_is_refused():
    from types import SimpleNamespace
    tt = TrackTable(ORIGIN, future_tolerance_s=2.0)
    ok = ExternalTrack(id="r", stamp_unix_s=1002.0, north_m=300.0, east_m=0.0, vn_mps=0.0, ve_mps=0.0)
    assert tt.update_external_stamped(ok, now_s=10.0, wall_now_unix_s=1000.0) is True    # 2.0 s ahead
    late = ExternalTrack(id="s", stamp_unix_s=1002.5, north_m=300.0, east_m=0.0, vn_mps=0.0, ve_mps=0.0)
    assert tt.update_external_stamped(late, now_s=10.0, wall_now_unix_s=1000.0) is False
    bad = SimpleNamespace(id="b", stamp_unix_s="soon", lat_deg=None, north_m=1.0, east_m=1.0,
                          course_speed=lambda: (0.0, 0.0))
    assert tt.update_external_stamped(bad, now_s=10.0, wall_now_unix_s=1000.0) is False
    assert tt.rejections() == {"future_stamp": 1, "invalid": 1} and ids(tt, 10.0) == ["ext:r"]


# -- issue 12, session 9: survivors of the seed-24 sample ---------------------------------------

@pytest.mark.parametrize("hdg_deg, east_m, north_m", [(0.0, 3.0, 0.0), (180.0, -3.0, 0.0), (90.0, 0.0, -3.0)])
def test_the_hull_centre_is_to_starboard_of_an_antenna_nearer_the_port_side(hdg_deg, east_m, north_m):
    """ITU-R M.1371 dimensions C (to port) 2 m, D (to starboard) 8 m: the hull centre is 3 m to
    starboard of the antenna - east heading north, west heading south, south heading east."""
    from test_tracks import static
    tt = TrackTable(ORIGIN)
    tt.update_static(static(mmsi=5, bow=10.0, stern=10.0, port=2.0, stbd=8.0, t=0.0))
    tt.update_position(pos(mmsi=5, north_m=400.0, east_m=0.0, sog_mps=0.0, hdg_deg=hdg_deg, t=0.0))
    (v,) = tt.tracks(0.0)
    assert (v.north_m, v.east_m) == pytest.approx((400.0 + north_m, east_m), abs=0.01)


def test_a_vessel_with_only_static_data_left_does_not_hide_the_vessels_after_it():
    """Vessel 1's reports went stale and were pruned (its static data is kept for static_keep_s);
    vessel 2, heard from later, is still a track and a target."""
    from test_tracks import static
    tt = TrackTable(ORIGIN, stale_after_s=30.0)
    tt.update_position(pos(mmsi=1, north_m=300.0, sog_mps=0.0, t=0.0))
    tt.update_static(static(mmsi=1, name="ONE", t=0.0))
    tt.update_position(pos(mmsi=2, north_m=600.0, sog_mps=0.0, t=50.0))
    tt.prune(50.0)
    assert len(tt) == 2                                 # vessel 1: an entry without reports
    assert [v.target_id for v in tt.tracks(50.0)] == ["mmsi:2"] and ids(tt, 50.0) == ["mmsi:2"]


def test_a_lost_threat_heard_from_one_source_has_no_live_source():
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=20.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    assert tt.tracks(0.0)[0].sources == ("nmea",)
    tt.note_assessments([_Assess("mmsi:7", risk=True)], 100.0, 0.0)
    tt.prune(30.0)
    (v,) = tt.tracks(30.0)
    assert v.lost and v.sources == ()


def test_our_own_transponder_sentence_moving_otherwise_is_refused_and_its_mmsi_not_learned():
    """!AIVDO (own_ship) where the own ship is but at 5 m/s south while the own ship goes 5 m/s north:
    not the own ship (own_ship_mismatch), and its MMSI is not taken as ours; moving as the own ship
    does, it is learned."""
    tt = TrackTable(ORIGIN)
    tt.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)
    assert not tt.update_position(pos(mmsi=OTHER, north_m=5.0, sog_mps=5.0, cog_deg=180.0, t=0.0, own=True))
    assert tt.stats["own_ship_mismatch"] == 1 and OTHER not in tt.own_mmsi and tt.stats["own_ship_learned"] == 0
    assert not tt.update_position(pos(mmsi=OWN, north_m=5.0, sog_mps=5.0, cog_deg=0.0, t=0.0, own=True))
    assert OWN in tt.own_mmsi and tt.stats["own_ship_learned"] == 1


def test_after_a_frame_change_the_own_ship_is_unknown_until_its_next_fix():
    """The own ship 3 km north of the old origin; the frame moves to where she is.  Her fix was
    given in the old frame: it is forgotten, and until the next fix a report is admitted by its
    range from the new origin (500 m: in; 1200 m: out), not from the old fix re-read in the new frame."""
    from protocols.geo import LocalFrame
    tt = TrackTable(ORIGIN, admit_range_m=1000.0)
    tt.set_own_ship(0.0, 3000.0, 0.0, 0.0, 0.0)
    tt.set_frame(LocalFrame(*ORIGIN.to_geodetic(3000.0, 0.0)))
    assert tt.update_position(pos(mmsi=1, north_m=3500.0, sog_mps=0.0, t=1.0))
    assert not tt.update_position(pos(mmsi=2, north_m=1800.0, sog_mps=0.0, t=1.0))
    assert tt.stats["out_of_range"] == 1 and ids(tt, 1.0) == ["mmsi:1"]


@pytest.mark.parametrize("lat, lon", [(51.5, 0.0), (0.0, 10.0)])
def test_a_vessel_on_the_prime_meridian_or_the_equator_is_a_target(lat, lon):
    """Only (0, 0) together means "no position" in AIS_VESSEL; the Thames at 0 deg E is a position."""
    from protocols.geo import LocalFrame
    from test_tracks import _ais_vessel
    tt = TrackTable(LocalFrame(lat, lon))
    assert tt.update_ais_vessel_msg(_ais_vessel(OTHER, lat, lon), now_s=0.0)
    assert ids(tt, 0.0) == [f"mmsi:{OTHER}"]


def test_an_eviction_is_counted_by_why_the_vessel_made_room():
    """A full table: a vessel silent past its stale age goes first and is counted ``evicted_dead``;
    with every vessel live, the farthest makes room for a nearer newcomer: ``evicted_far``."""
    tt = TrackTable(ORIGIN, max_tracks=2, stale_after_s=30.0)
    tt.update_position(pos(mmsi=1, north_m=300.0, sog_mps=0.0, t=0.0))
    tt.update_position(pos(mmsi=2, north_m=400.0, sog_mps=0.0, t=40.0))
    assert tt.update_position(pos(mmsi=3, north_m=500.0, sog_mps=0.0, t=41.0))     # 1 is silent: it goes
    assert (tt.stats["evicted"], tt.stats["evicted_dead"], tt.stats["evicted_far"]) == (1, 1, 0)
    assert tt.update_position(pos(mmsi=4, north_m=200.0, sog_mps=0.0, t=42.0))     # 3 is the farthest
    assert (tt.stats["evicted"], tt.stats["evicted_dead"], tt.stats["evicted_far"]) == (2, 1, 1)
    assert sorted(tt._entries) == ["mmsi:2", "mmsi:4"]


def test_a_vessel_whose_reference_point_is_not_available_has_her_reported_size():
    """ITU-R M.1371 (ship dimensions, reference for position): "reference point of reported position
    not available, but dimensions of ship are available: A = C = 0 and B != 0 and D != 0" - a ship
    120 m by 20 m, not a point of unknown size (the safety radius alone); her position is taken as
    reported (no antenna offset: where the antenna is, is not known).  Found by the seed-24 mutants of
    ``_dims``: no test had a vessel with half her dimensions."""
    from test_tracks import static
    tt = TrackTable(ORIGIN, ellipse_min_ratio=3.0)
    tt.update_static(static(mmsi=9, bow=None, stern=120.0, port=None, stbd=20.0, t=0.0))
    tt.update_position(pos(mmsi=9, north_m=800.0, east_m=0.0, sog_mps=5.0, cog_deg=0.0, hdg_deg=0.0, t=0.0))
    (v,) = tt.tracks(0.0)
    assert (v.length_m, v.beam_m, v.shape) == (120.0, 20.0, "ellipse")
    assert (v.north_m, v.east_m) == pytest.approx((800.0, 0.0), abs=0.01)
    (t,) = tt.targets(0.0)
    assert (t.length_m, t.beam_m) == (120.0, 20.0)
    # A and C given, B and D not (not the convention): the size is not guessed
    tt.update_static(static(mmsi=10, bow=120.0, stern=None, port=20.0, stbd=None, t=0.0))
    tt.update_position(pos(mmsi=10, north_m=-800.0, east_m=0.0, sog_mps=5.0, cog_deg=0.0, hdg_deg=0.0, t=0.0))
    (v,) = [x for x in tt.tracks(0.0) if x.target_id == "mmsi:10"]
    assert (v.length_m, v.beam_m) == (0.0, 0.0)


def test_a_two_source_threat_gone_stale_between_prunes_is_still_held():
    """AIS and a Zenoh track of one threat both stop; before the next prune marks it lost, the
    table already shows it held (dead-reckoned from the preferred source), not gone."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=20.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    tt.update_external(ExternalTrack(id="r7", stamp_unix_s=1.0, north_m=1010.0, east_m=0.0, vn_mps=-5.0,
                                     ve_mps=0.0, mmsi=7), report_s=0.0)
    tt.note_assessments([_Assess("mmsi:7", risk=True)], 100.0, 0.0)
    (v,) = tt.tracks(30.0)                               # no prune since: not yet marked lost
    assert v.lost and v.source == "nmea" and v.north_m == pytest.approx(850.0, abs=0.01)
    assert ids(tt, 30.0) == ["mmsi:7"]


def test_a_narrow_external_track_is_an_ellipse_whatever_its_beam():
    """A 4 m x 1 m track (a kayak from a camera tracker): length / beam 4 >= ellipse_min_ratio 3."""
    tt = TrackTable(ORIGIN, ellipse_min_ratio=3.0)
    tt.update_external(ExternalTrack(id="cam-3", stamp_unix_s=1.0, north_m=200.0, east_m=0.0, vn_mps=1.0,
                                     ve_mps=0.0, length_m=4.0, beam_m=1.0), report_s=0.0)
    (v,) = tt.tracks(0.0)
    assert (v.shape, v.length_m, v.beam_m) == ("ellipse", 4.0, 1.0)


# -- issue 12, session 9: survivors of the (fresh) seed-25 sample ---------------------------------

def test_feed_returns_how_many_reports_it_took():
    from test_tracks import static
    tt = TrackTable(ORIGIN, admit_range_m=10_000.0)
    evs = [pos(mmsi=1, north_m=300.0, t=0.0), pos(mmsi=2, north_m=400.0, t=0.0), static(mmsi=1, name="ONE"),
           pos(mmsi=3, north_m=20_000.0, t=0.0)]                      # the last: out of range, refused
    assert tt.feed(evs) == 3


def test_a_slow_vessel_without_a_heading_gets_no_antenna_offset():
    """docs/tracks.md: the antenna-to-centre offset goes along the heading, or along the course only
    when no heading is known and the vessel moves at >= 0.5 m/s; slower, its COG says nothing about
    where the bow is: no offset."""
    from test_tracks import static
    tt = TrackTable(ORIGIN)
    tt.update_static(static(mmsi=5, bow=10.0, stern=10.0, port=2.0, stbd=8.0, t=0.0))
    tt.update_position(pos(mmsi=5, north_m=400.0, east_m=0.0, sog_mps=0.3, cog_deg=0.0, t=0.0))
    (v,) = tt.tracks(0.0)
    assert v.east_m == pytest.approx(0.0, abs=0.01)
    tt.update_position(pos(mmsi=5, north_m=400.0, east_m=0.0, sog_mps=0.6, cog_deg=0.0, t=1.0))
    (v,) = tt.tracks(1.0)
    assert v.east_m == pytest.approx(3.0, abs=0.01)                    # moving: along the COG


# -- issue 12, session 9: survivors of the (fresh, untriaged) seed-26 sample -----------------------

def test_a_held_lost_threat_does_not_stop_the_prune_of_the_vessels_after_it():
    """The first vessel is a lost threat (held); the second's reports went stale too and it is no
    threat: the same prune drops the second's reports and, its static data old, the vessel."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=20.0, static_keep_s=10.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    tt.update_position(pos(mmsi=8, north_m=3000.0, sog_mps=0.0, t=0.0))
    tt.note_assessments([_Assess("mmsi:7", risk=True)], 100.0, 0.0)
    assert tt.prune(30.0) == 1
    assert sorted(tt._entries) == ["mmsi:7"] and tt.pop_notices() == [("lost", "mmsi:7")]


def test_a_stale_vessel_that_is_no_threat_is_not_held_between_prunes():
    """Only a threat is held (lost) when its reports stop: a vessel that was never one is simply
    gone from the tracks and the targets once its report is stale, before any prune."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=20.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    tt.update_external(ExternalTrack(id="r7", stamp_unix_s=1.0, north_m=1010.0, east_m=0.0, vn_mps=-5.0,
                                     ve_mps=0.0, mmsi=7), report_s=0.0)
    tt.note_assessments([_Assess("mmsi:7", risk=False)], 100.0, 0.0)
    assert tt.tracks(30.0) == [] and ids(tt, 30.0) == []


def test_a_vessel_at_anchor_is_counted_stationary_each_report():
    tt = TrackTable(ORIGIN, anchor_swing_m=50.0)
    for t in (0.0, 10.0):
        tt.update_position(pos(mmsi=4, north_m=500.0, sog_mps=0.2, nav_status=1, t=t))
    assert tt.stats["status_stationary"] == 2


def test_a_lost_threat_is_released_by_its_uncertainty_now_whatever_the_clock():
    """At autopilot time 1000 s: reported at 1000, lost at 1030 with 20 m of uncertainty (1 m/s past
    the 10 s grace) - past its CPA at 130 m it is beyond the 100 m gate plus that: released."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=20.0, uncertainty_growth_mps=1.0, uncertainty_grace_s=10.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=5.0, cog_deg=180.0, t=1000.0))
    tt.note_assessments([_Assess("mmsi:7", risk=True)], 100.0, 1000.0)
    tt.prune(1030.0)
    assert tt.pop_notices() == [("lost", "mmsi:7")]
    tt.note_assessments([_Assess("mmsi:7", tcpa_s=-10.0, range_m=130.0)], 100.0, 1030.0)
    assert tt.threat_ids == frozenset() and tt.pop_notices() == [("released", "mmsi:7")]


def test_eviction_dead_reckons_a_vessel_from_its_report_whatever_the_clock():
    """A full table at autopilot time 1000 s: a vessel 300 m off moving at 1 m/s (reported 10 s ago)
    is near now; the one 2 km off makes room for a newcomer at 1 km."""
    tt = TrackTable(ORIGIN, max_tracks=2, stale_after_s=60.0)
    tt.set_own_ship(1000.0, 0.0, 0.0, 0.0, 0.0)
    tt.update_position(pos(mmsi=1, north_m=300.0, sog_mps=1.0, cog_deg=0.0, t=990.0))
    tt.update_position(pos(mmsi=2, north_m=2000.0, sog_mps=0.0, t=1000.0))
    assert tt.update_position(pos(mmsi=3, north_m=1000.0, sog_mps=0.0, t=1000.0))
    assert sorted(tt._entries) == ["mmsi:1", "mmsi:3"] and tt.stats["evicted_far"] == 1


def test_a_vessel_at_anchor_making_4_knots_is_not_taken_as_stationary_for_its_reporting_time():
    """ITU-R M.1371 Table 1: at anchor and <= 3 kn, a class A reports every 3 min (lost after 18 min);
    at anchor but making 4.9 kn (2.5 m/s: dragging, or the status not updated) it is under way - the
    configured age applies (60 s here)."""
    tt = TrackTable(ORIGIN, stale_after_s=60.0, anchor_swing_m=50.0)
    tt.update_position(pos(mmsi=1, north_m=500.0, sog_mps=1.0, nav_status=1, t=0.0))      # 1.9 kn
    tt.update_position(pos(mmsi=2, north_m=800.0, sog_mps=2.5, nav_status=1, t=0.0))      # 4.9 kn
    assert ids(tt, 100.0) == ["mmsi:1"]


# -- issue 12, session 10: survivors of the whole-scope run (store.py) ------------------------------

def test_without_a_range_limit_or_a_frame_the_position_gate_lets_every_report_through():
    """``admits`` refuses only what range admission would: with no ``admit_range_m`` nothing is out
    of range, and without a frame no range can be judged - every report goes on to be decoded."""
    tt = TrackTable(ORIGIN)                                   # no admission range configured
    tt.set_own_ship(0.0, 0.0, 0.0, 0.0, 0.0)
    assert tt.admits(1, *ORIGIN.to_geodetic(40_000.0, 0.0), 0.0) is True
    assert tt.rejections() == {}
    tt2 = TrackTable(None, admit_range_m=1000.0)              # a range, but no frame yet
    assert tt2.admits(1, *ORIGIN.to_geodetic(40_000.0, 0.0), 0.0) is True


def test_learning_the_own_mmsi_keeps_a_radar_track_of_it_given_north_east_far_off():
    """A Zenoh (radar) track given in NED and tagged with MMSI X, 2 km north; then our own
    transponder (!AIVDO) says X where the own ship is: X is learned as ours, but the radar track
    2 km off moves independently of the own ship - someone else with that MMSI: kept."""
    tt = TrackTable(ORIGIN)
    tt.set_own_ship(0.0, 0.0, 0.0, 0.0, 0.0)
    far = ExternalTrack(id="radar-4", stamp_unix_s=1.0, north_m=2000.0, east_m=0.0, vn_mps=0.0, ve_mps=0.0,
                        mmsi=OTHER)
    assert tt.update_external(far, report_s=0.0)
    east = ExternalTrack(id="radar-5", stamp_unix_s=1.0, north_m=0.0, east_m=2000.0, vn_mps=0.0, ve_mps=0.0,
                         mmsi=OWN)
    assert tt.update_external(east, report_s=0.0)
    assert not tt.update_position(pos(mmsi=OTHER, north_m=0.0, sog_mps=0.0, cog_deg=0.0, t=0.0, own=True))
    assert not tt.update_position(pos(mmsi=OWN, north_m=0.0, sog_mps=0.0, cog_deg=0.0, t=0.0, own=True))
    assert {OTHER, OWN} <= tt.own_mmsi and tt.stats["own_ship_learned"] == 2
    assert ids(tt, 0.0) == [f"mmsi:{OWN}", f"mmsi:{OTHER}"]


@pytest.mark.parametrize("cog_deg, vel", [(90.0, (0.0, 5.0)), (45.0, (5.0 / math.sqrt(2), 5.0 / math.sqrt(2)))])
def test_learning_the_own_mmsi_drops_the_track_that_moves_as_the_own_ship_on_any_course(cog_deg, vel):
    """The own transponder heard (and tracked) before its MMSI was known, the own ship going 5 m/s
    on 090 (or 045): that track, where she is and moving as she does, is the own ship - dropped once
    the MMSI is added; a vessel where she is but on the reciprocal course is someone else: kept."""
    tt = TrackTable(ORIGIN)
    tt.set_own_ship(0.0, 0.0, 0.0, *vel)
    tt.update_position(pos(mmsi=OWN, north_m=2.0, sog_mps=5.0, cog_deg=cog_deg, t=0.0))
    tt.update_position(pos(mmsi=OTHER, north_m=-2.0, sog_mps=5.0, cog_deg=cog_deg + 180.0, t=0.0))
    assert ids(tt, 0.0) == [f"mmsi:{OWN}", f"mmsi:{OTHER}"]
    tt.add_own_mmsi(OWN)
    assert ids(tt, 0.0) == [f"mmsi:{OTHER}"]
    tt.add_own_mmsi(OTHER)                                   # same place, opposite way: not us
    assert ids(tt, 0.0) == [f"mmsi:{OTHER}"]


def test_learning_the_own_mmsi_drops_a_track_of_it_with_no_course_where_the_own_ship_is():
    """A track of the MMSI where the own ship is, with neither COG nor heading (its motion unknown):
    nothing says it moves otherwise than the own ship - it is taken as her and dropped (a report
    that does not say how it moves is not evidence of another vessel)."""
    tt = TrackTable(ORIGIN)
    tt.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)
    tt.update_position(pos(mmsi=OWN, north_m=2.0, sog_mps=None, cog_deg=None, t=0.0))
    assert f"mmsi:{OWN}" in tt._entries
    tt.add_own_mmsi(OWN)
    assert f"mmsi:{OWN}" not in tt._entries and ids(tt, 0.0) == []


def test_a_lost_threat_between_prunes_is_shown_for_lost_hold_max_s_inclusive_whatever_the_clock():
    """A threat whose only report (at autopilot time 1000 s) went stale is shown held (lost,
    dead-reckoned) before any prune marks it, up to and including ``lost_hold_max_s`` after the
    report - as long as ``prune`` itself holds it - and not after."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=20.0, lost_hold_max_s=600.0)
    tt.update_position(pos(mmsi=7, north_m=5000.0, sog_mps=1.0, cog_deg=180.0, t=1000.0))
    tt.note_assessments([_Assess("mmsi:7", risk=True)], 100.0, 1000.0)
    (v,) = tt.tracks(1030.0)
    assert v.lost and v.north_m == pytest.approx(4970.0, abs=0.01)
    (v,) = tt.tracks(1600.0)
    assert v.lost and ids(tt, 1600.0) == ["mmsi:7"]
    assert tt.tracks(1600.5) == []


def test_a_threat_gone_stale_is_held_however_short_its_stale_age():
    """``stale_after_s`` of 1 s (shorter than the 2 s future tolerance): 1.5 s after its report a
    threat is no longer live but is held (lost), not dropped from the targets."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=1.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=0.0, t=0.0))
    tt.note_assessments([_Assess("mmsi:7", risk=True)], 100.0, 0.0)
    (v,) = tt.tracks(1.5)
    assert v.lost and ids(tt, 1.5) == ["mmsi:7"]


def test_a_report_exactly_at_the_admission_range_is_admitted_by_the_gate_and_the_table():
    """``admit_range_m`` is inclusive, in the NMEA position gate as in the table itself."""
    tt = TrackTable(ORIGIN, admit_range_m=1000.0)
    tt.set_own_ship(0.0, 1000.0, 0.0, 0.0, 0.0)               # 1000 m north of the origin
    lat, lon = ORIGIN.to_geodetic(0.0, 0.0)                   # a vessel at the origin: 1000 m off
    assert tt.admits(1, lat, lon, 0.0) is True
    assert tt.update_position(pos(mmsi=1, north_m=0.0, sog_mps=0.0, t=0.0))
    assert tt.rejections() == {}


def test_a_vessel_dropped_from_the_table_gets_her_name_and_size_back_when_heard_again():
    """Static data (type 5: name, dimensions) of a vessel pruned from the table is kept by MMSI: when
    she is heard again her next position report has them, without waiting minutes for another type 5."""
    from test_tracks import static
    tt = TrackTable(ORIGIN, stale_after_s=20.0, static_keep_s=10.0, ellipse_min_ratio=3.0)
    tt.update_static(static(mmsi=5, bow=80.0, stern=20.0, port=10.0, stbd=10.0, name="LONG ONE", t=0.0))
    tt.update_position(pos(mmsi=5, north_m=3000.0, sog_mps=0.0, t=0.0))
    assert tt.prune(100.0) == 1 and len(tt) == 0
    tt.update_position(pos(mmsi=5, north_m=3000.0, sog_mps=0.0, t=200.0))
    (v,) = tt.tracks(200.0)
    assert (v.name, v.length_m, v.beam_m, v.shape) == ("LONG ONE", 100.0, 20.0, "ellipse")


def test_the_static_data_of_the_vessel_dropped_last_is_kept_when_the_cache_is_full():
    """The static cache is least-recently-used: with room for one vessel, the names of vessels 1 and
    2 were both heard (2 last); vessel 1, pruned afterwards, is the one whose name is kept."""
    from test_tracks import static
    tt = TrackTable(ORIGIN, stale_after_s=20.0, static_keep_s=10.0)
    tt.STATIC_CACHE = 1
    tt.update_static(static(mmsi=1, name="ONE", t=0.0))
    tt.update_position(pos(mmsi=1, north_m=3000.0, sog_mps=0.0, t=0.0))
    tt.update_static(static(mmsi=2, name="TWO", t=0.0))
    assert tt.prune(100.0) == 1 and len(tt) == 0
    tt.update_position(pos(mmsi=1, north_m=3000.0, sog_mps=0.0, t=200.0))
    tt.update_position(pos(mmsi=2, north_m=3500.0, sog_mps=0.0, t=200.0))
    assert [(v.target_id, v.name) for v in tt.tracks(200.0)] == [("mmsi:1", "ONE"), ("mmsi:2", None)]


def test_a_threat_found_to_be_the_own_ship_is_no_threat_any_more():
    """A track taken as a threat turns out to be the own transponder (its MMSI learned, it is where
    she is and moves as she does): dropped, and no longer among the threats held."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN)
    tt.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)
    tt.update_position(pos(mmsi=OWN, north_m=2.0, sog_mps=5.0, cog_deg=0.0, t=0.0))
    tt.note_assessments([_Assess(f"mmsi:{OWN}", risk=True)], 100.0, 0.0)
    assert tt.threat_ids == {f"mmsi:{OWN}"}
    tt.add_own_mmsi(OWN)
    assert tt.threat_ids == frozenset() and ids(tt, 0.0) == []


def test_a_full_table_with_a_threat_first_still_makes_room_from_the_others():
    """A threat is never evicted, but it does not stop the search: the silent vessel after it makes
    room for the newcomer."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, max_tracks=2, stale_after_s=30.0)
    tt.update_position(pos(mmsi=1, north_m=3000.0, sog_mps=0.0, t=0.0))
    tt.update_position(pos(mmsi=2, north_m=300.0, sog_mps=0.0, t=0.0))
    tt.note_assessments([_Assess("mmsi:1", risk=True)], 100.0, 0.0)
    tt.update_position(pos(mmsi=1, north_m=3000.0, sog_mps=0.0, t=50.0))
    assert tt.update_position(pos(mmsi=3, north_m=2000.0, sog_mps=0.0, t=50.0))
    assert sorted(tt._entries) == ["mmsi:1", "mmsi:3"] and tt.stats["evicted_dead"] == 1


def test_a_newcomer_exactly_as_far_as_the_farthest_vessel_is_refused():
    """docs: the farthest vessel makes room only if it is farther than the newcomer."""
    tt = TrackTable(ORIGIN, max_tracks=1)
    tt.set_own_ship(0.0, 0.0, 0.0, 0.0, 0.0)
    tt.update_position(pos(mmsi=1, north_m=1000.0, sog_mps=0.0, t=0.0))
    assert not tt.update_position(pos(mmsi=2, north_m=1000.0, sog_mps=0.0, t=0.0))
    assert sorted(tt._entries) == ["mmsi:1"] and tt.stats["table_full"] == 1


@pytest.mark.parametrize("cog_deg", [0.0, 90.0, 180.0, 270.0, 45.0])
def test_eviction_dead_reckons_a_vessel_along_her_course_whatever_it_is(cog_deg):
    """Table of 2 at t = 100 s: A was reported 600 m from the own ship at t = 0, running at 8 m/s
    on ``cog_deg`` straight away from her (1400 m off now); B lies 1000 m off, stopped, on the other
    side.  A newcomer at 500 m: A, the farthest now, makes room - not B."""
    c = math.radians(cog_deg)
    own_n, own_e = 200.0, -300.0
    tt = TrackTable(ORIGIN, max_tracks=2, stale_after_s=300.0)
    tt.set_own_ship(100.0, own_n, own_e, 0.0, 0.0)
    tt.update_position(pos(mmsi=1, north_m=own_n + 600.0 * math.cos(c), east_m=own_e + 600.0 * math.sin(c),
                           sog_mps=8.0, cog_deg=cog_deg, t=0.0))
    tt.update_position(pos(mmsi=2, north_m=own_n - 1000.0 * math.cos(c), east_m=own_e - 1000.0 * math.sin(c),
                           sog_mps=0.0, t=100.0))
    assert tt.update_position(pos(mmsi=3, north_m=own_n + 500.0, east_m=own_e, sog_mps=0.0, t=100.0))
    assert sorted(tt._entries) == ["mmsi:2", "mmsi:3"] and tt.stats["evicted_far"] == 1


def test_eviction_judges_a_vessel_reported_just_now_where_she_is_not_a_second_on():
    """A reported now, 1000 m off, closing at 10 m/s; B stopped 995 m off.  A newcomer nearer: A is
    the farther (1000 m), not judged 990 m as if a second had passed."""
    tt = TrackTable(ORIGIN, max_tracks=2)
    tt.set_own_ship(0.0, 0.0, 0.0, 0.0, 0.0)
    tt.update_position(pos(mmsi=1, north_m=1000.0, sog_mps=10.0, cog_deg=180.0, t=0.0))
    tt.update_position(pos(mmsi=2, north_m=-995.0, sog_mps=0.0, t=0.0))
    assert tt.update_position(pos(mmsi=3, north_m=500.0, sog_mps=0.0, t=0.0))
    assert sorted(tt._entries) == ["mmsi:2", "mmsi:3"]


@pytest.mark.parametrize("axis", [0, 1])
def test_without_an_own_ship_fix_eviction_ranges_from_the_frame_origin(axis):
    """No own-ship fix yet: the range is from the frame origin (home).  A 1000.6 m one way, B 1000 m
    the other: A is the farther and makes room."""
    def ne(d):
        return {"north_m": d, "east_m": 0.0} if axis == 0 else {"north_m": 0.0, "east_m": d}
    tt = TrackTable(ORIGIN, max_tracks=2)
    tt.update_position(pos(mmsi=1, sog_mps=0.0, t=0.0, **ne(1000.6)))
    tt.update_position(pos(mmsi=2, sog_mps=0.0, t=0.0, **ne(-1000.0)))
    assert tt.update_position(pos(mmsi=3, sog_mps=0.0, t=0.0, **ne(500.0)))
    assert sorted(tt._entries) == ["mmsi:2", "mmsi:3"]


def test_eviction_dead_reckons_a_radar_track_given_north_east():
    """Zenoh tracks in NED: A reported 600 m north at t = 0 running north at 8 m/s (1400 m off at
    t = 100), B 1000 m south, stopped.  A newcomer at 500 m: A makes room."""
    tt = TrackTable(ORIGIN, max_tracks=2, stale_after_s={"zenoh": 300.0})
    tt.set_own_ship(100.0, 0.0, 0.0, 0.0, 0.0)
    tt.update_external(ExternalTrack(id="a", stamp_unix_s=1.0, north_m=600.0, east_m=0.0, vn_mps=8.0,
                                     ve_mps=0.0), report_s=0.0)
    tt.update_external(ExternalTrack(id="b", stamp_unix_s=1.0, north_m=-1000.0, east_m=0.0, vn_mps=0.0,
                                     ve_mps=0.0), report_s=100.0)
    assert tt.update_external(ExternalTrack(id="c", stamp_unix_s=1.0, north_m=0.0, east_m=500.0, vn_mps=0.0,
                                            ve_mps=0.0), report_s=100.0)
    assert sorted(tt._entries) == ["ext:b", "ext:c"]


def test_eviction_judges_a_vessel_by_her_live_reports_only():
    """A vessel heard by AIS near the own ship long ago (stale, first) and by radar far off (2 km 50 s
    ago, opening at 10 m/s): for eviction she is where the live report says she is now (2.5 km), and
    makes room for a newcomer at 1 km; the stopped vessel at 2.2 km stays."""
    tt = TrackTable(ORIGIN, max_tracks=2, stale_after_s={"nmea": 20.0, "zenoh": 300.0})
    tt.set_own_ship(100.0, 0.0, 0.0, 0.0, 0.0)
    tt.update_position(pos(mmsi=7, north_m=100.0, sog_mps=0.0, t=0.0))
    tt.update_external(ExternalTrack(id="r7", stamp_unix_s=1.0, north_m=-2000.0, east_m=0.0, vn_mps=-10.0,
                                     ve_mps=0.0, mmsi=7), report_s=50.0)          # 2500 m off now
    tt.update_position(pos(mmsi=8, north_m=2200.0, sog_mps=0.0, t=100.0))
    assert tt.update_position(pos(mmsi=9, north_m=1000.0, sog_mps=0.0, t=100.0))
    assert sorted(tt._entries) == ["mmsi:8", "mmsi:9"]


def test_eviction_sees_a_vessel_that_has_closed_on_the_own_ship_since_her_report_as_near():
    """A was 1000 m off at t = 0 (bearing 240), closing at 10 m/s on 060: at t = 100 she is at the
    own ship.  B lies 1000 m off, stopped.  A newcomer at 500 m: B, the farthest now, makes room."""
    tt = TrackTable(ORIGIN, max_tracks=2, stale_after_s=300.0)
    tt.set_own_ship(100.0, 0.0, 0.0, 0.0, 0.0)
    c = math.radians(60.0)
    tt.update_position(pos(mmsi=1, north_m=-1000.0 * math.cos(c), east_m=-1000.0 * math.sin(c), sog_mps=10.0,
                           cog_deg=60.0, t=0.0))
    tt.update_position(pos(mmsi=2, north_m=0.0, east_m=-1000.0, sog_mps=0.0, t=100.0))
    assert tt.update_position(pos(mmsi=3, north_m=500.0, sog_mps=0.0, t=100.0))
    assert sorted(tt._entries) == ["mmsi:1", "mmsi:3"]


# -- issue 12, session 10: survivors of the whole-scope run (ais.py, model.py) -----------------------

_ALL = 2 | 4 | 64 | 2048 | 4096          # AIS_FLAGS: COG, velocity, dimensions, callsign, name valid


def _one(tt, now_s=0.0):
    (v,) = tt.tracks(now_s)
    return v


@pytest.mark.parametrize("lat, lon", [(91.0, 10.0), (54.0, 181.0), (-90.5, 10.0), (54.0, -180.5)])
def test_an_ais_vessel_position_outside_the_globe_is_not_available(lat, lon):
    """ITU-R M.1371: latitude 91 deg / longitude 181 deg mean "not available"; anything beyond +-90 /
    +-180 is no position either - no track, counted."""
    from protocols.geo import LocalFrame
    from test_tracks import _ais_vessel
    tt = TrackTable(LocalFrame(54.0, 10.0))
    assert not tt.update_ais_vessel_msg(_ais_vessel(OTHER, lat, lon), now_s=0.0)
    assert tt.rejections() == {"position_not_available": 1} and len(tt) == 0


@pytest.mark.parametrize("lon", [180.0, -180.0])
def test_an_ais_vessel_on_the_date_line_is_a_position(lon):
    from protocols.geo import LocalFrame
    from test_tracks import _ais_vessel
    tt = TrackTable(LocalFrame(-17.0, 179.99 if lon > 0 else -179.99))
    assert tt.update_ais_vessel_msg(_ais_vessel(OTHER, -17.0, lon), now_s=0.0)
    assert ids(tt, 0.0) == [f"mmsi:{OTHER}"]


def test_ais_vessel_course_speed_and_heading_follow_their_validity_flags_and_not_available_values():
    """MAVLink AIS_VESSEL: COG and velocity only with their AIS_FLAGS bits; COG/heading 0 (north) are
    values, 36000 is "unknown"; velocity 65535 is "unknown" (not 655 m/s)."""
    from test_tracks import _ais_vessel
    lat, lon = ORIGIN.to_geodetic(500.0, 0.0)

    def view(**kw):
        tt = TrackTable(ORIGIN, antenna_offset=False)
        tt.update_ais_vessel_msg(_ais_vessel(OTHER, lat, lon, **kw), now_s=0.0)
        return tt, (tt.tracks(0.0) or [None])[0]

    _, v = view(cog_cdeg=9000, hdg_cdeg=18000, flags=_ALL & ~2)          # COG not flagged valid: the heading
    assert v.course_rad == pytest.approx(math.pi)
    _, v = view(cog_cdeg=0, hdg_cdeg=9000)                               # COG 000 is north
    assert v.course_rad == pytest.approx(0.0)
    _, v = view(cog_cdeg=9000, hdg_cdeg=0, flags=_ALL & ~2)              # heading 000 is north
    assert v.course_rad == pytest.approx(0.0) and v.speed_mps == 5.0
    tt, v = view(cog_cdeg=9000, hdg_cdeg=36000, flags=_ALL & ~2)         # neither: motion unknown, held
    assert v.speed_mps == 0.0 and tt.stats["uncertain_motion"] == 1
    tt, v = view(vel_cms=500, flags=_ALL & ~4)                           # velocity not flagged: not believed
    assert v.speed_mps == 0.0 and tt.stats["uncertain_motion"] == 1
    tt, v = view(vel_cms=65535)                                          # unknown, not implausible
    assert v is not None and v.speed_mps == 0.0 and tt.stats["implausible_speed"] == 0


def test_ais_vessel_dimension_zero_is_not_available_and_one_metre_is_a_size():
    """ITU-R M.1371 reference point: 0 = not available; 1 m is a dimension."""
    from test_tracks import _ais_vessel
    lat, lon = ORIGIN.to_geodetic(500.0, 0.0)
    tt = TrackTable(ORIGIN, antenna_offset=False)
    tt.update_ais_vessel_msg(_ais_vessel(1, lat, lon, dims=(0, 50, 5, 5)), now_s=0.0)
    lat2, lon2 = ORIGIN.to_geodetic(900.0, 0.0)
    tt.update_ais_vessel_msg(_ais_vessel(2, lat2, lon2, dims=(1, 49, 5, 5)), now_s=0.0)
    got = {v.target_id: (v.length_m, v.beam_m) for v in tt.tracks(0.0)}
    assert got == {"mmsi:1": (0.0, 10.0), "mmsi:2": (50.0, 10.0)}          # length unknown, beam known


def test_ais_vessel_messages_and_static_data_are_counted_as_received():
    """``stats``: every AIS_VESSEL message counts ``ais_vessel``; one with no name, callsign, type or
    dimensions brings no static data (``statics`` stays 0)."""
    from test_tracks import _ais_vessel
    lat, lon = ORIGIN.to_geodetic(500.0, 0.0)
    tt = TrackTable(ORIGIN)
    bare = _ais_vessel(1, lat, lon, flags=2 | 4)
    bare.type = 0
    tt.update_ais_vessel_msg(bare, now_s=0.0)
    assert tt.stats["ais_vessel"] == 1 and tt.stats["statics"] == 0
    tt.update_ais_vessel_msg(_ais_vessel(2, lat, lon), now_s=0.0)
    assert tt.stats["ais_vessel"] == 2 and tt.stats["statics"] == 1


def test_feed_takes_the_reports_as_from_the_source_given():
    tt = TrackTable(ORIGIN)
    assert tt.feed([pos(mmsi=1, north_m=300.0, t=0.0)], source="ais_vessel") == 1
    assert _one(tt).source == "ais_vessel"


def test_static_data_of_an_own_mmsi_goes_into_its_track_that_moves_independently():
    """docs: static data of an own MMSI only into a track of it that moves independently of the own
    ship (someone else's transponder with our MMSI)."""
    from test_tracks import static
    tt = TrackTable(ORIGIN, own_mmsi=[OWN])
    tt.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)
    assert tt.update_position(pos(mmsi=OWN, north_m=800.0, sog_mps=5.0, cog_deg=180.0, t=0.0))
    assert tt.update_static(static(mmsi=OWN, name="IMPOSTOR", t=0.0))
    assert _one(tt).name == "IMPOSTOR"


def test_static_data_heard_before_the_position_survives_a_cache_of_one():
    """The static cache (LRU): with room for one vessel, the newest static data is the one kept."""
    from test_tracks import static
    tt = TrackTable(ORIGIN)
    tt.STATIC_CACHE = 1
    tt.update_static(static(mmsi=1, name="ONE", t=0.0))
    tt.update_static(static(mmsi=2, name="TWO", t=0.0))
    tt.update_position(pos(mmsi=1, north_m=300.0, t=0.0))
    tt.update_position(pos(mmsi=2, north_m=600.0, t=0.0))
    assert [(v.target_id, v.name) for v in tt.tracks(0.0)] == [("mmsi:1", None), ("mmsi:2", "TWO")]


def test_only_a_vessel_at_anchor_gets_a_swing_circle():
    """Moored or aground: held where reported, no swing circle; at anchor: the anchor_swing_m circle."""
    tt = TrackTable(ORIGIN, anchor_swing_m=50.0)
    tt.update_position(pos(mmsi=1, north_m=500.0, sog_mps=0.0, nav_status=1, t=0.0))
    tt.update_position(pos(mmsi=5, north_m=-500.0, sog_mps=0.0, nav_status=5, t=0.0))
    got = {v.target_id: (v.speed_mps, v.uncertainty_m) for v in tt.tracks(0.0)}
    assert got == {"mmsi:1": (0.0, pytest.approx(50.0)), "mmsi:5": (0.0, pytest.approx(0.0))}


def test_a_vessel_at_anchor_that_drifts_east_beyond_its_circle_is_moving_and_judged_from_there():
    """At anchor 500 m north of the origin and 300 m east: 120 m further east (beyond 50 m swing + 50 m)
    is a contradiction (moving); the next report 120 m further on is judged from where she was last
    seen, not re-anchored; after an under-way report a new at-anchor report anchors her afresh."""
    tt = TrackTable(ORIGIN, anchor_swing_m=50.0)
    tt.update_position(pos(mmsi=1, north_m=500.0, east_m=300.0, sog_mps=0.2, nav_status=1, t=0.0))
    tt.update_position(pos(mmsi=1, north_m=500.0, east_m=420.0, sog_mps=0.2, nav_status=1, t=10.0))
    assert tt.stats["status_contradicted"] == 1
    tt.update_position(pos(mmsi=1, north_m=500.0, east_m=540.0, sog_mps=0.2, nav_status=1, t=20.0))
    assert tt.stats["status_contradicted"] == 2 and tt.stats["status_stationary"] == 1
    tt.update_position(pos(mmsi=1, north_m=500.0, east_m=540.0, sog_mps=3.0, nav_status=0, t=30.0))
    tt.update_position(pos(mmsi=1, north_m=500.0, east_m=600.0, sog_mps=0.1, nav_status=1, t=40.0))
    assert tt.stats["status_stationary"] == 2


def test_a_vessel_swinging_at_anchor_without_sog_is_not_given_motion_from_her_positions():
    """At anchor with no SOG, two positions 30 m apart in 10 s (swinging, inside her circle): held at
    rest, not 3 m/s from the positions."""
    tt = TrackTable(ORIGIN, anchor_swing_m=50.0)
    tt.update_position(pos(mmsi=1, north_m=500.0, sog_mps=None, nav_status=1, t=0.0))
    tt.update_position(pos(mmsi=1, north_m=530.0, sog_mps=None, nav_status=1, t=10.0))
    assert _one(tt, 10.0).speed_mps == 0.0 and tt.stats["motion_from_positions"] == 0


def test_a_vessel_at_anchor_making_3_and_a_half_knots_is_not_taken_as_stationary():
    """ITU-R M.1371 Table 1: the 3-minute interval at anchor is for <= 3 kn; at 3.5 kn the configured
    age applies (60 s)."""
    tt = TrackTable(ORIGIN, stale_after_s=60.0, anchor_swing_m=50.0)
    tt.update_position(pos(mmsi=2, north_m=800.0, sog_mps=3.5 * 1852.0 / 3600.0, nav_status=1, t=0.0))
    assert ids(tt, 100.0) == []


@pytest.mark.parametrize("dt", [2.0, 60.0])
def test_motion_from_positions_at_the_ends_of_its_window(dt):
    """MOTION_DT_S = (2, 60) s, both inclusive: 40 m north in ``dt`` gives 40/dt m/s on 000."""
    tt = TrackTable(ORIGIN, stale_after_s=120.0)
    tt.update_position(pos(mmsi=1, north_m=500.0, sog_mps=None, cog_deg=None, t=0.0))
    tt.update_position(pos(mmsi=1, north_m=540.0, sog_mps=None, cog_deg=None, t=dt))
    v = _one(tt, dt)
    assert v.speed_mps == pytest.approx(40.0 / dt, rel=1e-6) and v.course_rad == pytest.approx(0.0, abs=1e-6)


def test_the_velocity_helper_and_degrees_read_from_their_docstrings():
    """``_fill_velocity``: no SOG -> speed 0; neither COG nor heading -> course unknown and no speed;
    ``_deg360``: degrees in [0, 360); ``_text``: a str name cut at its first NUL."""
    from service.tracktable.model import _deg360, _fill_velocity, _text
    assert _fill_velocity(None, 1.0, None) == (0.0, 1.0, True)
    assert _fill_velocity(5.0, None, None) == (0.0, 0.0, False)
    assert _deg360(math.radians(-10.0)) == pytest.approx(350.0)
    assert _text("SHIP\0\0JUNK") == "SHIP"


def test_a_vessel_at_anchor_is_anchored_afresh_after_a_frame_change():
    from protocols.geo import LocalFrame
    tt = TrackTable(ORIGIN, anchor_swing_m=50.0)
    tt.update_position(pos(mmsi=1, north_m=500.0, sog_mps=0.0, nav_status=1, t=0.0))
    tt.set_frame(LocalFrame(*ORIGIN.to_geodetic(1000.0, 0.0)))
    tt.update_position(pos(mmsi=1, north_m=500.0, sog_mps=0.0, nav_status=1, t=10.0))
    assert tt.stats["status_stationary"] == 2 and tt.stats["status_contradicted"] == 0


@pytest.mark.parametrize("north_m, east_m, vn, ve", [(150.0, 0.0, 5.0, 0.0), (0.0, 150.0, 5.0, 0.0),
                                                     (0.0, 0.0, 5.0, 3.0)])
def test_our_own_transponder_elsewhere_or_moving_otherwise_in_any_direction_is_refused(north_m, east_m, vn, ve):
    """!AIVDO 150 m north, or 150 m east, of the own ship (gate 100 m), or where she is but with 3 m/s
    more to the east (gate 2 m/s): not the own ship - refused (own_ship_mismatch)."""
    tt = TrackTable(ORIGIN)
    tt.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)
    sog, cog = math.hypot(vn, ve), math.degrees(math.atan2(ve, vn))
    assert not tt.update_position(pos(mmsi=OWN, north_m=north_m, east_m=east_m, sog_mps=sog, cog_deg=cog, t=0.0,
                                      own=True))
    assert tt.stats["own_ship_mismatch"] == 1 and OWN not in tt.own_mmsi


def test_our_own_transponder_is_not_learned_when_learning_is_off():
    tt = TrackTable(ORIGIN, learn_own_mmsi=False)
    tt.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)
    assert not tt.update_position(pos(mmsi=OWN, north_m=2.0, sog_mps=5.0, cog_deg=0.0, t=0.0, own=True))
    assert OWN not in tt.own_mmsi and tt.stats["own_ship_learned"] == 0 and tt.stats["own_ship_ignored"] == 1


def test_a_report_exactly_the_future_tolerance_ahead_is_live():
    """``future_tolerance_s`` (2 s) is inclusive: a report stamped 2 s ahead of the table's clock is shown."""
    tt = TrackTable(ORIGIN)
    tt.update_position(pos(mmsi=1, north_m=500.0, sog_mps=0.0, t=12.0))
    assert ids(tt, 10.0) == ["mmsi:1"]


def test_a_position_with_a_latitude_that_is_not_a_number_is_refused():
    lat, lon = ORIGIN.to_geodetic(500.0, 0.0)
    tt = TrackTable(ORIGIN)
    ev = pos(mmsi=1, north_m=500.0, t=0.0)
    import dataclasses
    assert not tt.update_position(dataclasses.replace(ev, lat_deg=float("nan"), lon_deg=lon))
    assert len(tt) == 0 and tt.rejections() == {"position_not_available": 1}


@pytest.mark.parametrize("dt, duplicate", [(0.0, True), (2.0, True), (3.0, False)])
def test_the_same_ais_vessel_report_repeated_within_2_s_is_a_duplicate_not_a_rejection(dt, duplicate):
    """AIS_VESSEL repeats the last report with a whole-second ``tslc``: the same fields again within
    2 s (inclusive) are a duplicate (counted, not a rejection); 3 s on they are a new report."""
    from test_tracks import _ais_vessel
    lat, lon = ORIGIN.to_geodetic(500.0, 0.0)
    tt = TrackTable(ORIGIN)
    assert tt.update_ais_vessel_msg(_ais_vessel(1, lat, lon), now_s=10.0)
    assert tt.update_ais_vessel_msg(_ais_vessel(1, lat, lon), now_s=10.0 + dt) is not duplicate
    assert tt.stats["duplicate"] == int(duplicate) and tt.rejections() == {}


@pytest.mark.parametrize("kw, name", [({"ellipse_min_ratio": 1.0}, "ellipse_min_ratio"), ({"max_tracks": 0}, "max_tracks"),
                                      ({"source_priority": ("nmea",)}, "source_priority"),
                                      ({"new_tracks_per_s": {"radar": 1.0}}, "new_tracks_per_s"),
                                      ({"min_report_interval_s": {"radar": 1.0}}, "min_report_interval_s")])
def test_a_bad_track_table_setting_is_an_error_naming_it(kw, name):
    """DEVELOPERS.md: bad configuration gets a clear error - it names the setting (and, for the
    source priority, the sources it must order)."""
    with pytest.raises(ValueError) as err:
        TrackTable(ORIGIN, **kw)
    assert name in str(err.value)
    if name == "source_priority":
        assert "ais_vessel" in str(err.value) and "zenoh" in str(err.value)


def test_a_lost_threat_heard_again_is_found_and_can_be_lost_again():
    """The notices (service.trackpolicy's STATUSTEXTs): lost, found when heard again, lost again."""
    from test_tracks import _Assess
    tt = TrackTable(ORIGIN, stale_after_s=20.0)
    tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=0.0, t=0.0))
    tt.note_assessments([_Assess("mmsi:7", risk=True)], 100.0, 0.0)
    tt.prune(30.0)
    assert tt.pop_notices() == [("lost", "mmsi:7")]
    assert tt.update_position(pos(mmsi=7, north_m=1000.0, sog_mps=0.0, t=31.0))
    assert tt.pop_notices() == [("found", "mmsi:7")]
    tt.prune(60.0)
    assert tt.pop_notices() == [("lost", "mmsi:7")]


def test_range_admission_counts_the_own_ships_east_position():
    tt = TrackTable(ORIGIN, admit_range_m=1000.0)
    tt.set_own_ship(0.0, 0.0, 3000.0, 0.0, 0.0)
    assert tt.update_position(pos(mmsi=1, north_m=0.0, east_m=3500.0, sog_mps=0.0, t=0.0))
    assert not tt.update_position(pos(mmsi=2, north_m=0.0, east_m=1500.0, sog_mps=0.0, t=0.0))


def test_the_own_ship_is_not_extrapolated_more_than_10_s_ahead_either():
    """A report 20 s after the own fix (5 m/s north): the own ship is taken 10 s on (50 m), so an
    own-MMSI report 50 m ahead on her course is the own ship (gate 3 m)."""
    tt = TrackTable(ORIGIN, own_mmsi=[OWN], own_ship_gate_m=3.0)
    tt.set_own_ship(100.0, 0.0, 0.0, 5.0, 0.0)
    assert not tt.update_position(pos(mmsi=OWN, north_m=50.0, sog_mps=5.0, cog_deg=0.0, t=120.0))
    assert tt.stats["own_ship_ignored"] == 1 and ids(tt, 120.0) == []


@pytest.mark.parametrize("rate, burst, at_once", [(2.0, 5.0, 10), (0.1, 5.0, 1)])
def test_new_identities_come_in_a_burst_of_rate_times_burst_never_less_than_one(rate, burst, at_once):
    """``new_tracks_per_s`` with ``rate_burst_s``: up to rate x burst new vessels at one instant
    (at least one), the next refused (``new_rate_limited``)."""
    tt = TrackTable(ORIGIN, new_tracks_per_s={"nmea": rate}, rate_burst_s=burst)
    took = [tt.update_position(pos(mmsi=100 + i, north_m=300.0 + 10.0 * i, t=0.0)) for i in range(at_once + 1)]
    assert took == [True] * at_once + [False] and tt.stats["new_rate_limited"] == 1


def test_an_ais_vessel_with_its_reference_point_not_available_has_her_reported_size():
    """ITU-R M.1371: A = C = 0 with B and D given (AIS_VESSEL dimensions 0, 50, 0, 10) - a 50 m x 10 m
    ship whose reference point is not available."""
    from test_tracks import _ais_vessel
    lat, lon = ORIGIN.to_geodetic(500.0, 0.0)
    tt = TrackTable(ORIGIN, antenna_offset=False)
    tt.update_ais_vessel_msg(_ais_vessel(1, lat, lon, dims=(0, 50, 0, 10)), now_s=0.0)
    assert (_one(tt).length_m, _one(tt).beam_m) == (50.0, 10.0)
