"""A vessel whose AIS reports say "not available" for SOG/COG is of uncertain motion, not a
stationary obstacle and not extrapolated from an older report's value (issue 10, build 2): its
motion comes from its own successive positions, and its region grows from the report time.

The oracle is the vessel's true straight-line motion (the test's own arithmetic), sent through the
real NMEA encoder / ingest and the table as the service configures it."""

from __future__ import annotations

import math

import pytest
from pyais import encode_dict

from protocols.geo import LocalFrame
from protocols.nmea import AisIngest
from service.config import load_config
from service.trackpolicy import table_from_config
from service.tracks import within_range

FRAME = LocalFrame(57.7, 11.6)
OWN_SPEED_MPS = 5.0          # own ship north from the origin
FAST_MPS = 15.0              # ~29 kn, crossing from starboard on a collision course
MEET_S = 380.0               # both at (1900, 0) at this time
REPORT_EVERY_S = 10.0        # class A under way


def truth(t_s: float) -> tuple[float, float]:
    """The fast vessel's true position: heading west, at the own ship's meeting point at MEET_S."""
    return OWN_SPEED_MPS * MEET_S, FAST_MPS * (MEET_S - t_s)


def report(mmsi: int, t_s: float, with_motion: bool) -> list[str]:
    n, e = truth(t_s)
    lat, lon = FRAME.to_geodetic(n, e)
    speed_kn, course = (FAST_MPS * 3600.0 / 1852.0, 270.0) if with_motion else (102.3, 360.0)
    return encode_dict({"msg_type": 1, "mmsi": mmsi, "status": 0, "speed": speed_kn, "lon": lon, "lat": lat,
                        "course": course, "heading": 511, "second": int(t_s) % 60},
                       talker_id="AI", sentence_type="VDM", radio_channel="A")


def test_a_fast_vessel_without_sog_cog_is_tracked_from_its_positions_into_range():
    """Two 15 m/s vessels on the same crossing course from 5.7 km out, one reporting SOG/COG, one
    "not available": from its second report the second one's view moves as the truth does (the truth
    stays inside its region at every cycle), and it is in the decision set whenever the first one is."""
    cfg = load_config(None)
    table = table_from_config(cfg, FRAME)
    ingest = AisIngest()
    radius_m = cfg.decision_settings().safety_radius_m       # the service's (the own hull in it)
    known, na = 244000101, 244000102
    seen = {known: [], na: []}
    stored = 0                                           # reports of the "not available" vessel taken
    for k in range(int(MEET_S * 5) - 200):              # 5 Hz cycles up to 40 s before the meeting
        t = k / 5.0
        table.set_own_ship(t, OWN_SPEED_MPS * t, 0.0, OWN_SPEED_MPS, 0.0)
        if k % int(REPORT_EVERY_S * 5) == 0:
            for mmsi in (known, na):
                for line in report(mmsi, t, with_motion=mmsi == known):
                    taken = table.feed(ingest.feed_datagram(line + "\r\n", t))
                    stored += taken if mmsi == na else 0
        views = {v.mmsi: v for v in table.tracks(t, geodetic=False)}
        for mmsi in (known, na):
            v = views.get(mmsi)
            inside = v is not None and within_range(v, OWN_SPEED_MPS * t, 0.0, cfg.tracks.max_range_m, radius_m)
            seen[mmsi].append(inside)
        v = views.get(na)
        if stored >= 2:                                  # from its second report in range on
            n, e = truth(t)
            assert math.hypot(v.north_m - n, v.east_m - e) <= v.uncertainty_m + 1.0, t
            assert v.speed_mps == pytest.approx(FAST_MPS, abs=0.05)
            assert math.degrees(v.course_rad) == pytest.approx(270.0, abs=0.2)
    assert table.stats["out_of_range"] >= 1              # it started beyond the admission range
    assert table.stats["uncertain_motion"] >= 30 and table.stats["motion_from_positions"] >= 30
    assert any(seen[known])                              # the scenario reaches the decision set
    # whenever the vessel that reports its motion is in the decision set, so is the one that does not
    # (its region, growing from each report, is larger: it may enter a little earlier)
    assert all(a or not b for a, b in zip(seen[na], seen[known]))
    assert seen[na].index(True) >= seen[known].index(True) - int(REPORT_EVERY_S * 5)


def test_the_first_report_without_motion_is_held_and_one_too_fast_is_not_believed():
    """No earlier position: held where reported, its region growing from the report time at the speed
    ceiling (it may be anywhere it can reach).  Two positions that would mean more than the ceiling:
    no motion taken from them (counted), held again."""
    cfg = load_config(None)
    table = table_from_config(cfg, FRAME)
    ingest = AisIngest()
    lines = lambda n, e, t: [  # noqa: E731
        s for s in encode_dict({"msg_type": 1, "mmsi": 244000103, "status": 0, "speed": 102.3,
                                "lon": FRAME.to_geodetic(n, e)[1], "lat": FRAME.to_geodetic(n, e)[0],
                                "course": 360.0, "heading": 511, "second": int(t) % 60},
                               talker_id="AI", sentence_type="VDM", radio_channel="A")]
    table.set_own_ship(0.0, 0.0, 0.0, 0.0, 0.0)
    for line in lines(2000.0, 0.0, 0.0):
        table.feed(ingest.feed_datagram(line + "\r\n", 0.0))
    (v,) = table.tracks(8.0, geodetic=False)
    assert v.speed_mps == 0.0 and v.north_m == pytest.approx(2000.0, abs=0.5)
    ceiling_mps = cfg.tracks.max_target_speed_mps
    assert v.uncertainty_m == pytest.approx(8.0 * ceiling_mps)
    # 500 m in 10 s = 50 m/s > 50 kn: not a motion
    for line in lines(1500.0, 0.0, 10.0):
        table.feed(ingest.feed_datagram(line + "\r\n", 10.0))
    (v,) = table.tracks(12.0, geodetic=False)
    assert v.speed_mps == 0.0 and v.north_m == pytest.approx(1500.0, abs=0.5)
    assert v.uncertainty_m == pytest.approx(2.0 * ceiling_mps)
    assert table.stats["motion_implausible"] == 1 and table.stats["motion_from_positions"] == 0
