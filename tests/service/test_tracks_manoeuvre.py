"""A vessel seen altering course or speed is a manoeuvring target: her region grows from her report
(:mod:`service.tracktable.manoeuvre`).  The oracles are the test's own: the vessel's true track
(integrated here, step by step, from the turns the test gives her), a bound written from geometry (a
vessel whose heading stays within ``turn`` of the reckoned course is never farther than ``2 v t
sin(turn / 2)`` from the dead reckoning), and the bundled real AIS traffic (steady vessels must not
read as manoeuvring)."""

from __future__ import annotations

import collections
import math
from pathlib import Path

import numpy as np
import pytest
from pyais import encode_dict
from pyais.stream import FileReaderStream

from protocols.geo import LocalFrame
from protocols.nmea import AisIngest
from service.config import ConfigError, load_config
from service.trackpolicy import table_from_config
from service.tracktable import manoeuvre as mv

FRAME = LocalFrame(57.7, 11.6)
AIS_DIR = Path(__file__).resolve().parents[1] / "data" / "ais"     # the real samples (tests/data/ais/SOURCES.md)
KN = 1852.0 / 3600.0


# -- the bound, from geometry -------------------------------------------------------------------

def _turning_track(rng: np.random.Generator, v_mps: float, course_rad: float, turn_rad: float, t_end_s: float,
                   dt_s: float = 0.1) -> np.ndarray:
    """Positions (N, 2) of a vessel leaving (0, 0) at ``course_rad``, at a speed up to ``v_mps``, whose
    heading wanders anywhere within +-``turn_rad`` of it (random turn rates up to 5 deg/s, both ways)."""
    n = int(round(t_end_s / dt_s))
    pos = np.zeros((n + 1, 2))
    off = 0.0
    rate = 0.0
    for i in range(n):
        if rng.random() < 0.05:
            rate = math.radians(rng.uniform(-5.0, 5.0))
        off = min(turn_rad, max(-turn_rad, off + rate * dt_s))
        speed = v_mps * rng.uniform(0.8, 1.0)
        c = course_rad + off
        pos[i + 1] = pos[i] + speed * dt_s * np.array([math.cos(c), math.sin(c)])
    return pos


@pytest.mark.parametrize("seed", range(8))
def test_a_vessel_that_turns_no_more_than_the_model_stays_in_the_grown_region(seed):
    rng = np.random.default_rng(seed)
    v = rng.uniform(1.5, 12.0)
    c0 = rng.uniform(0.0, 2.0 * math.pi)
    history = [(0.0, c0 + math.radians(rng.choice([-1.0, 1.0]) * rng.uniform(12.0, 60.0)), v)]
    g = mv.manoeuvre_growth_mps(history, 20.0, c0, v)
    assert g == pytest.approx(2.0 * v * math.sin(math.radians(15.0)))
    track = _turning_track(rng, v, c0, math.radians(30.0), 60.0)
    t = np.arange(len(track)) * 0.1
    dr = np.outer(v * t, [math.cos(c0), math.sin(c0)])
    err = np.hypot(*(track - dr).T)
    assert np.all(err <= g * t + 1e-6)


def test_the_bound_is_reached_by_a_straight_run_at_the_full_turn():
    """Not loose: a vessel that steadies at once on a course 30 deg off is exactly ``g t`` away."""
    v, c0 = 6.0, math.radians(283.0)
    g = mv.manoeuvre_growth_mps([(0.0, math.radians(291.0), v)], 30.0, c0, v)
    for t in (1.0, 10.0, 29.0):
        c = c0 - math.radians(30.0)
        true = np.array([math.cos(c), math.sin(c)]) * v * t
        dr = np.array([math.cos(c0), math.sin(c0)]) * v * t
        assert np.hypot(*(true - dr)) == pytest.approx(g * t)


def test_the_configured_turn_sizes_the_growth_and_zero_is_off():
    h = [(0.0, 0.0, 5.0)]
    c = math.radians(20.0)
    assert mv.manoeuvre_growth_mps(h, 10.0, c, 5.0, math.radians(60.0)) == pytest.approx(5.0)
    assert mv.manoeuvre_growth_mps(h, 10.0, c, 5.0, math.radians(180.0)) == pytest.approx(10.0)
    assert mv.manoeuvre_growth_mps(h, 10.0, c, 5.0, 0.0) == 0.0


# -- the gates -----------------------------------------------------------------------------------

def test_cog_gate_edges():
    v = 6.0                                            # the floor applies (noise term 2.9 deg at 6 m/s)
    gate = math.radians(8.0)
    assert mv.cog_gate_rad(v) == pytest.approx(gate)
    below = [(0.0, gate - 1e-4, v)]
    above = [(0.0, gate + 1e-4, v)]
    assert mv.manoeuvre_evidence(below, 10.0, 0.0, v) == (0.0, 0.0)
    assert mv.manoeuvre_evidence(above, 10.0, 0.0, v)[0] == pytest.approx(gate + 1e-4)
    # across north, either way
    assert mv.manoeuvre_evidence([(0.0, math.radians(355.0), v)], 10.0, math.radians(5.0), v)[0] == \
        pytest.approx(math.radians(10.0))
    assert mv.manoeuvre_evidence([(0.0, math.radians(5.0), v)], 10.0, math.radians(355.0), v)[0] == \
        pytest.approx(math.radians(10.0))
    # slow: the noise term widens the gate (3 sqrt(2) 0.1 / v rad)
    slow = 1.5
    wide = 3.0 * math.sqrt(2.0) * 0.1 / slow
    assert mv.cog_gate_rad(slow) == pytest.approx(wide) and wide > math.radians(16.0)
    assert mv.manoeuvre_evidence([(0.0, wide - 1e-4, slow)], 10.0, 0.0, slow) == (0.0, 0.0)
    assert mv.manoeuvre_evidence([(0.0, wide + 1e-4, slow)], 10.0, 0.0, slow)[0] > 0.0
    # the gate is the slower report's
    assert mv.manoeuvre_evidence([(0.0, math.radians(12.0), 6.0)], 10.0, 0.0, slow)[0] == 0.0
    assert mv.manoeuvre_evidence([(0.0, math.radians(12.0), 6.0)], 10.0, 0.0, 6.0)[0] > 0.0


def test_below_two_knots_a_course_is_no_evidence_but_a_speed_change_is():
    assert mv.manoeuvre_evidence([(0.0, math.pi, 0.99)], 10.0, 0.0, 0.99) == (0.0, 0.0)
    assert mv.manoeuvre_evidence([(0.0, math.pi, 1.0)], 10.0, 0.0, 5.0)[0] == pytest.approx(math.pi)
    # slowing: 5 -> 0.5 m/s; she may stop (the reckoning at 0.5 m/s overshoots by 0.5 m/s at most)
    turn, dv = mv.manoeuvre_evidence([(0.0, 0.0, 5.0)], 10.0, math.pi, 0.5)
    assert turn == 0.0 and dv == pytest.approx(-4.5)
    assert mv.manoeuvre_growth_mps([(0.0, 0.0, 5.0)], 10.0, math.pi, 0.5) == pytest.approx(0.5)
    assert mv.manoeuvre_growth_mps([(0.0, 0.0, 5.0)], 10.0, 0.0, 0.0) == 0.0          # stopped: held
    assert mv.manoeuvre_growth_mps([(0.0, 0.0, 5.0)], 10.0, 0.0, 4.0) == pytest.approx(4.0)  # 1 m/s less: may stop
    # speeding up: as much again
    assert mv.manoeuvre_growth_mps([(0.0, 0.0, 0.5)], 10.0, math.pi, 5.0) == pytest.approx(4.5)
    # the largest change in magnitude counts, with its sign
    assert mv.manoeuvre_evidence([(0.0, 0.0, 4.0), (5.0, 0.0, 9.0)], 10.0, 0.0, 6.0)[1] == pytest.approx(-3.0)
    assert mv.manoeuvre_evidence([(0.0, 0.0, 2.0), (5.0, 0.0, 7.0)], 10.0, 0.0, 6.0)[1] == pytest.approx(4.0)


def test_sog_gate_edges():
    assert mv.sog_gate_mps(2.0) == pytest.approx(0.5) and mv.sog_gate_mps(10.0) == pytest.approx(1.0)
    assert mv.manoeuvre_evidence([(0.0, 0.0, 2.0)], 10.0, 0.0, 2.0 + 0.5 - 1e-6) == (0.0, 0.0)
    assert mv.manoeuvre_evidence([(0.0, 0.0, 2.0)], 10.0, 0.0, 2.0 + 0.5 + 1e-6)[1] == pytest.approx(0.5 + 1e-6)
    # the faster of the two sizes the relative gate: 10 -> 9.01 is within 1 m/s
    assert mv.manoeuvre_evidence([(0.0, 0.0, 10.0)], 10.0, 0.0, 9.01) == (0.0, 0.0)
    assert mv.manoeuvre_evidence([(0.0, 0.0, 9.01)], 10.0, 0.0, 10.0) == (0.0, 0.0)
    assert mv.manoeuvre_evidence([(0.0, 0.0, 10.0)], 10.0, 0.0, 8.99)[1] == pytest.approx(-1.01)


def test_the_window_is_forty_seconds_before_the_report():
    h = [(0.0, math.radians(20.0), 6.0)]
    assert mv.manoeuvre_evidence(h, 40.0, 0.0, 6.0)[0] > 0.0            # a class B interval and more
    assert mv.manoeuvre_evidence(h, 40.001, 0.0, 6.0) == (0.0, 0.0)
    assert mv.manoeuvre_evidence(h, 0.0, 0.0, 6.0) == (0.0, 0.0)        # not older than the report
    assert mv.manoeuvre_evidence(h, -1.0, 0.0, 6.0) == (0.0, 0.0)
    # the largest change in the window counts; the speed is the fastest reported in it
    h2 = [(0.0, math.radians(20.0), 6.6), (10.0, math.radians(10.0), 6.0), (20.0, math.radians(3.0), 6.0)]
    assert mv.manoeuvre_evidence(h2, 30.0, 0.0, 6.0) == (pytest.approx(math.radians(20.0)), 0.0)  # 0.6 m/s: noise
    assert mv.manoeuvre_growth_mps(h2, 30.0, 0.0, 6.0) == pytest.approx(2.0 * 6.6 * math.sin(math.radians(15.0)))
    assert mv.manoeuvre_growth_mps(h2, 45.0, 0.0, 6.0) == pytest.approx(2.0 * 6.0 * math.sin(math.radians(15.0)))


def test_history_keeps_the_window_and_at_most_the_newest_reports():
    h: tuple = ()
    for k in range(60):
        h = mv.updated_history(h, float(k), 0.1 * k, 5.0, float(k + 1))
    assert len(h) == mv.HISTORY_MAX and h[-1] == (59.0, pytest.approx(5.9), 5.0) and h[0][0] == 60.0 - mv.HISTORY_MAX
    h = mv.updated_history(((0.0, 0.0, 1.0), (5.0, 0.0, 1.0)), 20.0, 0.0, 1.0, 41.0)
    assert [x[0] for x in h] == [5.0, 20.0]
    h = mv.updated_history(((0.0, 0.0, 1.0),), 20.0, 0.0, 1.0, 40.0)
    assert [x[0] for x in h] == [0.0, 20.0]


def _real_pairs():
    by_mmsi = collections.defaultdict(list)
    for name in ("pyais_nmea_data_sample.txt", "libais_test.aivdm", "pyais_mixed.txt", "libais_tagblock.nmea"):
        for msg in FileReaderStream(str(AIS_DIR / name)):
            try:
                d = msg.decode().asdict()
            except Exception:   # noqa: BLE001 - the files hold malformed sentences on purpose
                continue
            if d.get("msg_type") in (1, 2, 3, 18, 19) and d.get("speed") is not None and d.get("course") is not None:
                if d["course"] < 360.0 and d["speed"] < 102.2:
                    by_mmsi[d["mmsi"]].append((float(d["speed"]) * KN, math.radians(float(d["course"]))))
    return [(m, a, b) for m, v in by_mmsi.items() for a, b in zip(v, v[1:])]


def test_real_ais_traffic_reads_as_steady_except_its_one_real_alteration():
    """505 consecutive report pairs of 128 real vessels: only 229885000's 56 deg alteration with a 7 kn
    speed change is a manoeuvre (the pairs taken 10 s apart, inside the window)."""
    pairs = _real_pairs()
    assert len(pairs) >= 500
    flagged = {m for m, (v0, c0), (v1, c1) in pairs if mv.manoeuvre_evidence([(0.0, c0, v0)], 10.0, c1, v1) != (0.0, 0.0)}
    assert flagged == {229885000}


# -- through the table, as the service configures it ---------------------------------------------

def _class_b(mmsi: int, t_s: float, n_m: float, e_m: float, cog_deg: float, sog_mps: float) -> list[str]:
    lat, lon = FRAME.to_geodetic(n_m, e_m)
    return encode_dict({"msg_type": 18, "mmsi": mmsi, "speed": round(sog_mps / KN, 1), "lon": lon, "lat": lat,
                        "course": round(cog_deg % 360.0, 1), "heading": 511, "second": int(t_s) % 60},
                       talker_id="AI", sentence_type="VDM", radio_channel="A")


def _turn_truth(t_end_s: float, dt_s: float = 0.05):
    """The near miss of campaign case random-0-0336, as a track: 6 m/s on 291 deg, a 38 deg wrong-way
    turn to port at 2 deg/s from 61 s, steady on 253 deg after."""
    n = e = 0.0
    out = [(0.0, n, e, 291.0)]
    t = 0.0
    while t < t_end_s - 1e-9:
        c = 291.0 - min(38.0, max(0.0, (t - 61.0) * 2.0))
        n += 6.0 * dt_s * math.cos(math.radians(c))
        e += 6.0 * dt_s * math.sin(math.radians(c))
        t += dt_s
        out.append((t, n, e, c))
    return out


def _run_turn(turn_deg: float):
    cfg = load_config(None)
    cfg = cfg.model_copy(update={"tracks": cfg.tracks.model_copy(update={"manoeuvre_turn_deg": turn_deg})})
    table = table_from_config(cfg, FRAME)
    ingest = AisIngest()
    table.set_own_ship(0.0, -3000.0, 0.0, 0.0, 0.0)
    truth = _turn_truth(160.0)
    worst = -math.inf
    for i, (t, n, e, c) in enumerate(truth):
        if i % 20:
            continue                                           # 1 s cycles
        if int(round(t)) % 30 == 6 and abs(t - round(t)) < 1e-6:   # class B: every 30 s, from 6 s
            for line in _class_b(244000301, t, n, e, c, 6.0):
                table.feed(ingest.feed_datagram(line + "\r\n", t))
        if t < 6.0:
            continue
        (v,) = table.tracks(t, geodetic=False)
        if t >= 66.0:       # before the report that shows the turn, nothing says she turns (2.6 m off at 65 s)
            worst = max(worst, math.hypot(v.north_m - n, v.east_m - e) - v.uncertainty_m)
        if t in (126.0, 150.0):
            assert v.uncertainty_m == 0.0, t                 # steady again: no growth within the grace
    return worst, table


def test_a_class_b_vessel_seen_mid_turn_stays_inside_her_region():
    """Her 66 s report catches her 10 deg into the turn; the reckoning on 281 deg is 80 m from her by
    the next report.  With the model her true position stays inside the region at every second (within
    the 1 m of the report's resolution: 0.1 kn is 1.5 m in 30 s); without it, it leaves the region by
    tens of metres."""
    worst, table = _run_turn(30.0)
    assert worst <= 1.5
    assert table.stats["manoeuvring"] == 2               # the 66 s and the 96 s reports
    worst_off, table_off = _run_turn(0.0)
    assert worst_off > 40.0 and table_off.stats["manoeuvring"] == 0


def test_a_straight_class_b_vessel_does_not_grow_within_her_interval():
    cfg = load_config(None)
    table = table_from_config(cfg, FRAME)
    ingest = AisIngest()
    table.set_own_ship(0.0, -3000.0, 0.0, 0.0, 0.0)
    for k in range(5):
        t = 30.0 * k
        for line in _class_b(244000302, t, 6.0 * t, 0.0, 0.0, 6.0):
            table.feed(ingest.feed_datagram(line + "\r\n", t))
        (v,) = table.tracks(t + 29.0, geodetic=False)
        assert v.uncertainty_m == 0.0
    assert table.stats["manoeuvring"] == 0


def test_manoeuvre_turn_deg_is_checked():
    base = load_config(None).model_dump()
    for bad in (-1.0, 181.0):
        d = dict(base)
        d["tracks"] = dict(base["tracks"], manoeuvre_turn_deg=bad)
        with pytest.raises((ConfigError, ValueError)):
            type(load_config(None)).model_validate(d)
    with pytest.raises(ValueError):
        table_from_config(load_config(None).model_copy(update={"tracks": load_config(None).tracks.model_copy(
            update={"manoeuvre_turn_deg": 200.0})}), FRAME)


def test_a_slow_class_b_vessel_seen_slowing_grows_at_her_own_speed_not_the_tables():
    """Campaign random-0-0592: a 55 m class B ship slows 3.42 -> 0.67 m/s (1.3 kn: she now reports every
    3 min).  She may stop: her region grows at 0.67 m/s from that report - not at the table's 1 m/s
    growth for overdue reports, which starts only after her 3 min interval (then the larger counts)."""
    cfg = load_config(None)
    table = table_from_config(cfg, FRAME)
    ingest = AisIngest()
    table.set_own_ship(0.0, -3000.0, 0.0, 0.0, 0.0)
    for t, n, sog in ((0.0, 0.0, 3.42), (30.0, 60.0, 0.67)):
        for line in _class_b(244000303, t, n, 0.0, 339.0, sog):
            table.feed(ingest.feed_datagram(line + "\r\n", t))
    v_rep = round(0.67 / KN, 1) * KN                        # the SOG as AIS carries it (0.1 kn)
    for age in (1.0, 60.0, 150.0, 180.0):
        (v,) = table.tracks(30.0 + age, geodetic=False)
        assert v.uncertainty_m == pytest.approx(v_rep * age, rel=1e-9), age
    (v,) = table.tracks(30.0 + 600.0, geodetic=False)            # overdue: 1 m/s after 180 s is larger
    assert v.uncertainty_m == pytest.approx(cfg.tracks.uncertainty_growth_mps * (600.0 - 180.0))
    assert v.uncertainty_m > v_rep * 600.0
    assert table.stats["manoeuvring"] == 1


def test_edges_the_mutation_round_asked_for():
    """Each assertion kills a mutant of manoeuvre.py that survived the first round (docs/testing.md)."""
    v = 6.0
    # a speed change exactly at the gate is noise: 2.0 -> 2.5 m/s (0.5, exact in binary)
    assert mv.manoeuvre_evidence([(0.0, 0.0, 2.0)], 10.0, 0.0, 2.5) == (0.0, 0.0)
    # the gate below 1 m/s is the noise term at that speed (callers pass >= 1 m/s)
    assert mv.cog_gate_rad(0.5) == pytest.approx(3.0 * math.sqrt(2.0) * 0.1 / 0.5)
    # a report half a second older counts (the window is (0, 40] s)
    assert mv.manoeuvre_evidence([(9.5, math.radians(20.0), v)], 10.0, 0.0, v)[0] > 0.0
    # of two speed changes as large, the slowing one, whatever the order
    for h in ([(0.0, 0.0, 8.0), (5.0, 0.0, 4.0)], [(0.0, 0.0, 4.0), (5.0, 0.0, 8.0)]):
        assert mv.manoeuvre_evidence(h, 10.0, 0.0, 6.0)[1] == pytest.approx(-2.0)
        assert mv.manoeuvre_growth_mps(h, 10.0, 0.0, 6.0) == pytest.approx(6.0)
    # the model off: no growth for a speed change either
    assert mv.manoeuvre_growth_mps([(0.0, 0.0, 5.0)], 10.0, 0.0, 3.0, 0.0) == 0.0
    # a slow turn grows at its chord, even below 1 m/s of growth
    slow = 1.5
    turn = mv.cog_gate_rad(slow) + 0.01
    assert mv.manoeuvre_growth_mps([(0.0, turn, slow)], 10.0, 0.0, slow) == pytest.approx(
        2.0 * slow * math.sin(math.radians(15.0)))
    # speeding up by less than 1 m/s still grows at the change: 2.0 -> 2.8 m/s
    assert mv.manoeuvre_growth_mps([(0.0, 0.0, 2.0)], 10.0, 0.0, 2.8) == pytest.approx(0.8)
    # the turn's speed is the fastest in the window (0, 40] s before the report, far from t = 0
    t0 = 1000.0
    chord = 2.0 * math.sin(math.radians(15.0))
    h = [(t0 - 10.0, math.radians(20.0), 6.0), (t0 - 0.5, 0.0, 6.4)]
    assert mv.manoeuvre_growth_mps(h, t0, 0.0, 6.0) == pytest.approx(6.4 * chord)      # 0.5 s old counts
    h = [(t0 - 10.0, math.radians(20.0), 6.0), (t0, 0.0, 6.4)]
    assert mv.manoeuvre_growth_mps(h, t0, 0.0, 6.0) == pytest.approx(6.0 * chord)      # the same instant does not
    h = [(t0 - 10.0, math.radians(20.0), 6.0), (t0 - 40.0, 0.0, 6.4)]
    assert mv.manoeuvre_growth_mps(h, t0, 0.0, 6.0) == pytest.approx(6.4 * chord)      # 40 s old counts
    h = [(t0 - 10.0, math.radians(20.0), 6.0), (t0 - 40.5, 0.0, 6.4)]
    assert mv.manoeuvre_growth_mps(h, t0, 0.0, 6.0) == pytest.approx(6.0 * chord)
    # the history keeps a report half a second old, and one of this very instant
    assert [x[0] for x in mv.updated_history(((t0 - 0.5, 0.0, 1.0), (t0, 0.0, 1.0)), t0, 0.0, 1.0, t0)] == \
        [t0 - 0.5, t0, t0]
