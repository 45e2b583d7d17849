"""National-feed density (issue 10, finding 8): every vessel within range reaches decide(), no near
track is evicted, and the range gate before the NMEA decode changes nothing but the cost.

The feed is ``bench.national_feed`` (seeded, 2,000 MMSIs, ~150 reports/s), through the service's own
ingest and configured table (``bench.bench_track_density.run``); bounded: 40 s of feed."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from bench.bench_track_density import run
from bench.national_feed import generate, tag_block
from protocols.geo import LocalFrame
from protocols.nmea import AisIngest, AisPosition
from service.config import load_config
from service.trackpolicy import table_from_config
from service.tracks import TrackTable, within_range
from sim.ais_encode import position_sentences, static_sentences


@pytest.fixture(scope="module")
def feed():
    return generate(seed=7, seconds=40.0)


def test_the_feed_has_national_density(feed):
    assert len(feed.mmsi) == 2000 and 140 <= feed.reports_per_s <= 175
    n, e = feed.positions(20.0)
    on, oe = feed.own_at(20.0)
    near = int((((n - on) ** 2 + (e - oe) ** 2) ** 0.5 <= 5000.0).sum())
    assert 30 <= near <= 50                                  # a realistic few dozen within range
    assert set(feed.ais_class) == {"A", "B"} and feed.stationary.sum() > 100 and feed.sog_na.sum() > 20
    assert {k for _, _, k in feed.reports} == {"position", "static"}
    assert all(text.startswith("\\s:NATFEED,c:") for _, text in feed.lines)
    again = generate(seed=7, seconds=5.0)
    assert again.lines == generate(seed=7, seconds=5.0).lines            # seeded


def test_every_in_range_vessel_reaches_decide_and_no_near_track_is_evicted(feed):
    r = run(feed)
    assert r["fresh_cycles"] > 5000 and r["fresh_in_decide"] == 1.0, r["fresh_misses"]
    assert r["air_in_decide"] == 1.0, r["air_misses"]
    assert r["table_full"] == 0 and r["evicted"] == 0 and r["out_of_range"] > 4000
    assert r["table_max"] < 100                              # the far traffic is not in the table
    assert r["stationary_views"] > 0 and r["stationary_moving"] == 0 and r["anchored_without_swing"] == 0
    assert r["sog_na_views"] > 0 and r["sog_na_outside"] == 0
    # a table too small for the admission ring: the ring goes (farthest first), never an in-range vessel
    small = run(feed, max_tracks=45)
    assert small["evicted_far"] > 0 and small["evicted_in_range"] == 0 and small["table_max"] == 45
    assert small["fresh_in_decide"] == 1.0 and small["air_in_decide"] == 1.0


def test_the_gate_before_the_decode_changes_only_the_cost(feed):
    """With ``TrackTable.admits`` as the ingest's position gate the table ends up the same, with the
    same counters, as when every report is decoded (but a far report's not-available fields are not
    read, so not counted)."""
    cfg = load_config(None)
    tables = []
    for gate in (False, True):
        table = table_from_config(cfg, feed.frame)
        ingest = AisIngest(position_gate=table.admits if gate else None)
        for t, text in feed.lines[:4000]:
            on, oe = feed.own_at(t)
            table.set_own_ship(t, on, oe, feed.own_speed_mps, 0.0)
            table.feed(ingest.feed(text + "\r\n", t))
        tables.append((table, ingest))
    (full, ing_full), (gated, ing_gated) = tables
    na = ("sog_not_available", "cog_not_available", "heading_not_available")
    assert {k: v for k, v in ing_full.stats.items() if k not in na} == \
        {k: v for k, v in ing_gated.stats.items() if k not in na}
    assert full.stats == gated.stats and full.stats["out_of_range"] > 2000
    assert [v.target_id for v in full.tracks(20.0)] == [v.target_id for v in gated.tracks(20.0)]


def test_gate_reads_mmsi_and_position_of_types_1_3_18_anywhere():
    frame = LocalFrame(-33.9, -70.6)
    seen, events = [], []
    ing = AisIngest(position_gate=lambda m, la, lo, t: seen.append((m, la, lo)) or True)
    for cls, north in (("A", 1000.0), ("B", -250_000.0), ("A", 3.0e6)):
        st = SimpleNamespace(mmsi=725000123, ais_class=cls, nav_status=0, turn_rate_rps=0.0, north_m=north,
                             east_m=-4000.0, speed_mps=3.0, course_rad=1.0, heading_rad=1.0, length_m=20.0,
                             beam_m=5.0, name="X", callsign="Y", ship_type=30)
        for s in position_sentences(st, frame, 0.0) + static_sentences(st):
            events += ing.feed(tag_block(1.7e9) + s + "\r\n", 0.0)
    pos = [e for e in events if isinstance(e, AisPosition)]
    assert [(p.mmsi, p.lat_deg, p.lon_deg) for p in pos] == seen and len(seen) == 3   # statics not gated
    refuse = AisIngest(position_gate=lambda *a: False)
    vdo = position_sentences(st, frame, 0.0)[0].replace("!AIVDM", "!AIVDO")
    body = vdo[1:vdo.index("*")]
    x = 0
    for ch in body:
        x ^= ord(ch)
    vdo = f"!{body}*{x:02X}"
    assert refuse.feed(position_sentences(st, frame, 0.0)[0] + "\r\n", 0.0) == []
    assert [e.own_ship for e in refuse.feed(vdo + "\r\n", 0.0)] == [True]          # own ship: never gated
    assert refuse.stats["positions"] == 2 and refuse.stats["messages"] == 2


def test_admits_refuses_only_what_admission_would():
    frame = LocalFrame(57.7, 11.6)
    tt = TrackTable(frame, admit_range_m=6000.0, max_range_m=None, own_mmsi=[219999999])
    tt.set_own_ship(0.0, 0.0, 0.0, 0.0, 5.0)
    far = frame.to_geodetic(0.0, 6500.0)
    near = frame.to_geodetic(0.0, 5500.0)
    assert tt.admits(219000001, *near, 0.0) and tt.stats["out_of_range"] == 0
    assert not tt.admits(219000001, *far, 0.0) and tt.stats["out_of_range"] == 1
    assert tt.admits(219999999, *far, 0.0)                 # an own MMSI: the own-ship check decides
    tt.update_position(AisPosition(mmsi=219000002, lat_deg=near[0], lon_deg=near[1], sog_mps=5.0, cog_rad=0.0,
                                   heading_rad=None, ais_class="A", msg_type=1, received_s=0.0))
    assert tt.admits(219000002, *far, 1.0)                  # in the table: its leaving is the table's to see


def test_class_b_and_anchored_vessels_live_to_their_lost_target_time():
    frame = LocalFrame(57.7, 11.6)
    tt = TrackTable(frame, stale_after_s=60.0, max_range_m=None)
    lat, lon = frame.to_geodetic(1000.0, 0.0)

    def rep(mmsi, cls, sog_kn, status):
        tt.update_position(AisPosition(mmsi=mmsi, lat_deg=lat, lon_deg=lon, sog_mps=sog_kn * 1852 / 3600,
                                       cog_rad=0.5, heading_rad=None, ais_class=cls,
                                       msg_type=18 if cls == "B" else 1, received_s=0.0, nav_status=status))

    rep(1, "A", 10.0, 0)      # under way: 60 s
    rep(2, "B", 8.0, None)    # class B under way reports every 30 s: 3 min
    rep(3, "A", 0.2, 1)       # at anchor reports every 3 min: 18 min, speed 0, swing circle
    rep(4, "B", 1.0, None)    # class B below 2 kn reports every 3 min: 18 min
    ids = lambda t: {v.target_id for v in tt.tracks(t)}     # noqa: E731
    assert ids(59.0) == {"mmsi:1", "mmsi:2", "mmsi:3", "mmsi:4"}
    assert ids(61.0) == {"mmsi:2", "mmsi:3", "mmsi:4"}
    assert ids(181.0) == {"mmsi:3", "mmsi:4"}
    assert ids(1081.0) == set()
    v = {x.target_id: x for x in tt.tracks(170.0)}
    assert v["mmsi:3"].speed_mps == 0.0 and v["mmsi:3"].uncertainty_m == pytest.approx(50.0)   # no growth yet
    assert v["mmsi:2"].uncertainty_m == pytest.approx(170.0 - 30.0)       # grows after its 30 s interval
    off = TrackTable(frame, stale_after_s=60.0, max_range_m=None, stale_by_class=False)
    off.update_position(AisPosition(mmsi=2, lat_deg=lat, lon_deg=lon, sog_mps=4.0, cog_rad=0.5, heading_rad=None,
                                    ais_class="B", msg_type=18, received_s=0.0))
    assert [x.target_id for x in off.tracks(61.0)] == []


def test_within_range_takes_the_region_of_the_vessel():
    v = SimpleNamespace(north_m=5040.0, east_m=0.0, length_m=0.0, uncertainty_m=0.0)
    assert not within_range(v, 0.0, 0.0, 5000.0)
    assert within_range(v, 0.0, 0.0, 5000.0, margin_m=50.0)
    assert within_range(SimpleNamespace(north_m=5040.0, east_m=0.0, length_m=100.0, uncertainty_m=0.0),
                        0.0, 0.0, 5000.0)
    assert not within_range(SimpleNamespace(north_m=0.0, east_m=-5100.0, length_m=0.0, uncertainty_m=60.0),
                            0.0, 0.0, 5000.0, margin_m=30.0)


def test_eviction_judges_a_slow_reporter_by_where_it_is_now():
    """An anchored vessel reported 5.8 km off 3 min ago; the own ship has since closed to 4.9 km.  A
    newcomer at 5.5 km into the full table must not evict it (by its old range it was the farthest)."""
    frame = LocalFrame(57.7, 11.6)
    tt = TrackTable(frame, stale_after_s=60.0, max_range_m=None, max_tracks=2, admit_range_m=6000.0)

    def rep(mmsi, north, east, t, status=0, sog=0.0):
        lat, lon = frame.to_geodetic(north, east)
        return tt.update_position(AisPosition(mmsi=mmsi, lat_deg=lat, lon_deg=lon, sog_mps=sog, cog_rad=0.0,
                                              heading_rad=None, ais_class="A", msg_type=1, received_s=t,
                                              nav_status=status))

    tt.set_own_ship(0.0, 0.0, 0.0, 5.0, 0.0)
    assert rep(1, 5800.0, 0.0, 0.0, status=1)                 # at anchor, 5.8 km ahead
    tt.set_own_ship(180.0, 900.0, 0.0, 5.0, 0.0)              # 3 min later, 900 m on: it is 4.9 km off
    assert rep(2, 900.0, 5300.0, 180.0, sog=3.0)              # 5.3 km abeam, under way
    assert not rep(3, 900.0, -5500.0, 180.0, sog=3.0)         # 5.5 km: nothing farther to evict
    assert tt.stats["table_full"] == 1 and tt.stats["evicted"] == 0
    assert rep(4, 900.0, -5200.0, 181.0, sog=3.0)             # 5.2 km: the one at 5.3 km goes
    assert {v.target_id for v in tt.tracks(181.0)} == {"mmsi:1", "mmsi:4"}
    assert tt.stats["evicted_far"] == 1
