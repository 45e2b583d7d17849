"""Tests of protocols.nmea (sans-I/O AIS ingest): 35 annotated edge cases, real samples, units."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pyais
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocols.nmea import KNOT_MPS, STAT_KEYS, AisIngest, AisPosition, AisStatic, nmea_checksum

DATA = Path(__file__).resolve().parent.parent / "data" / "ais"
EDGE_CASES = json.loads((DATA / "edge_cases.json").read_text())


def _enc(fields: dict, talker: str = "AIVDM") -> list[str]:
    return pyais.encode_dict(fields, talker_id=talker[:2], sentence_type=talker[2:])


def _feed_all(lines, now_s=0.0, ing=None):
    ing = ing or AisIngest()
    ev = []
    for line in lines:
        ev += ing.feed(line + "\r\n", now_s)
    return ing, ev


def _kinds(events):
    return [f"{'P' if isinstance(e, AisPosition) else 'S'}{e.msg_type}" for e in events]


# Handling chosen for each of the 35 annotated cases: (events produced, stats that must be > 0).
EXPECTED = {
    1: ([], {"bad_checksum"}),
    2: ([], {"bad_checksum"}),
    3: ([], {"bad_checksum"}),          # bit error caught by the checksum (pyais would decode it)
    4: ([], {"missing_checksum"}),
    5: (["P1"], {"positions"}),         # lower-case hex accepted (value is correct)
    6: ([], {"malformed"}),             # leading "!" missing
    7: ([], {"tag_block_malformed"}),   # one-digit tag checksum (and the sentence has no *hh)
    8: ([], {"malformed"}),             # truncated: no checksum, fields missing
    9: ([], {"short_payload"}),         # valid checksum but < 168 bits for a type 3
    10: ([], {"malformed"}),
    11: ([], {"malformed"}),            # fragment count 0
    12: ([], {"malformed", "blank_line"}),
    13: ([], {"malformed"}),            # literal "\r\n" after the checksum: rejected, not split
    14: (["S5"], {"statics"}),          # 84-char first fragment still accepted
    15: ([], {"empty_payload"}),
    16: ([], {"empty_payload"}),
    17: ([], {"bad_checksum"}),         # the "!" in the payload breaks the checksum as well
    18: ([], {"unknown_type"}),
    19: ([], {"unknown_type"}),
    20: ([], {"unknown_type"}),
    21: (["S24"], {"invalid_part"}),    # part A kept, part number 3 rejected
    22: ([], set()),                    # orphan first fragment: pending, dropped after the timeout
    23: (["S5"], {"fragments_out_of_order"}),  # reassembled regardless of order
    24: (["S5"], {"not_ais"}),          # $PGHP ignored, empty channel is fine
    25: ([], {"unsupported_type"}),     # talker "--" accepted; type 8 not used
    26: (["P1"], {"positions"}),        # talker BS
    27: (["P1"], {"positions"}),        # talker SS
    28: (["S5"], {"statics"}),          # talker BY
    29: (["P1"], {"positions"}),        # VDO: decoded, flagged own ship
    30: (["P1"], {"position_not_available", "sog_not_available", "cog_not_available",
                  "heading_not_available"}),
    31: (["P1"], {"sog_not_available"}),
    32: (["S5"], {"statics"}),          # tag blocks verified and stripped
    33: (["S5"], {"statics"}),
    34: ([], {"unsupported_type"}),     # metadata suffix accepted; type 4 (base station) not used
    35: ([], {"not_ais"}),
}


def test_expectations_cover_all_cases():
    assert len(EDGE_CASES) == 35
    assert set(EXPECTED) == {c["id"] for c in EDGE_CASES}


@pytest.mark.parametrize("case", EDGE_CASES, ids=lambda c: f"{c['id']}-{c['category']}")
def test_edge_case(case):
    kinds, stats = EXPECTED[case["id"]]
    ing, ev = _feed_all(case["sentences"])
    assert _kinds(ev) == kinds
    for key in stats:
        assert ing.stats[key] > 0, key
    assert set(ing.stats) >= set(STAT_KEYS)


def test_edge_case_values():
    by_id = {c["id"]: c["sentences"] for c in EDGE_CASES}
    _, (p,) = _feed_all(by_id[29])
    assert p.own_ship and p.talker == "AI"
    _, (p,) = _feed_all(by_id[30])
    assert p.lat_deg is None and p.lon_deg is None and p.sog_mps is None
    assert p.cog_rad is None and p.heading_rad is None and not p.has_position
    _, (p,) = _feed_all(by_id[31])
    assert p.sog_mps is None and p.has_position
    _, (p,) = _feed_all(by_id[26])
    assert p.talker == "BS" and p.ais_class == "A" and p.mmsi > 0
    _, (s,) = _feed_all(by_id[14])
    assert (s.mmsi, s.name, s.callsign, s.ship_type) == (431000932, "HOURIN NO.3", "JD2906", 80)
    assert (s.length_m, s.beam_m, s.draught_m) == (61.0, 10.0, 4.0)
    _, (s,) = _feed_all(by_id[21])
    assert s.part == "A" and s.name == "SUOKKI" and s.length_m is None


def test_orphan_fragment_times_out_on_injected_clock():
    sent = next(c for c in EDGE_CASES if c["id"] == 22)["sentences"][0]
    ing = AisIngest(fragment_timeout_s=5.0)
    assert ing.feed(sent + "\n", 100.0) == []
    assert ing.pending_fragments == 1
    ing.feed("", 104.0)
    assert ing.pending_fragments == 1 and ing.stats["fragment_timeout"] == 0
    ing.feed("", 105.5)
    assert ing.pending_fragments == 0 and ing.stats["fragment_timeout"] == 1


def test_late_second_fragment_after_timeout_is_not_assembled():
    s1, s2 = _enc({"type": 5, "mmsi": 211000005, "shipname": "ECHO"})
    ing = AisIngest(fragment_timeout_s=5.0)
    assert ing.feed(s1 + "\n", 0.0) == []
    assert ing.feed(s2 + "\n", 10.0) == []  # the first part expired; this is an orphan now
    assert ing.stats["fragment_timeout"] == 1 and ing.pending_fragments == 1


def test_reassembly_table_is_bounded():
    ing = AisIngest(max_partials=4)
    for i in range(10):
        s1, _ = _enc({"type": 5, "mmsi": 211000000 + i, "shipname": f"V{i}"})
        # distinct channel/seq keys: vary seq id 0-9
        fields = s1.split(",")
        fields[3] = str(i)
        body = ",".join(fields)[1:].split("*")[0]
        ing.feed(f"!{body}*{nmea_checksum(body):02X}\n", 0.0)
    assert ing.pending_fragments == 4 and ing.stats["fragment_evicted"] == 6


def test_reused_sequence_id_does_not_misassemble():
    a1, a2 = _enc({"type": 5, "mmsi": 211000010, "shipname": "ALPHA"})
    b1, b2 = _enc({"type": 5, "mmsi": 211000011, "shipname": "BRAVO"})
    ing = AisIngest()
    ev = ing.feed("\n".join([a1, b1, b2, a2]) + "\n", 0.0)
    assert [(e.mmsi, e.name) for e in ev] == [(211000011, "BRAVO")]
    assert ing.stats["fragment_mismatch"] == 1
    ing = AisIngest()
    ev = ing.feed(a1 + "\n" + a1 + "\n" + a2 + "\n", 1.0)
    assert [(e.mmsi, e.name) for e in ev] == [(211000010, "ALPHA")]
    assert ing.stats["fragment_duplicate"] == 1


def test_class_a_position_units():
    (s,) = _enc({"type": 1, "mmsi": 244660000, "lat": 52.25, "lon": 4.5, "speed": 10.0,
                 "course": 90.0, "heading": 92, "status": 0})
    _, (p,) = _feed_all([s], now_s=42.0)
    assert (p.mmsi, p.msg_type, p.ais_class, p.received_s, p.own_ship) == (244660000, 1, "A", 42.0, False)
    assert p.lat_deg == pytest.approx(52.25, abs=1e-5) and p.lon_deg == pytest.approx(4.5, abs=1e-5)
    assert p.sog_mps == pytest.approx(10.0 * 1852 / 3600)
    assert p.cog_rad == pytest.approx(math.pi / 2) and p.heading_rad == pytest.approx(math.radians(92))
    assert p.nav_status == 0


def test_cog_wraps_into_compass_range():
    (s,) = _enc({"type": 1, "mmsi": 244660001, "lat": 1.0, "lon": 1.0, "speed": 1.0, "course": 359.9,
                 "heading": 0})
    _, (p,) = _feed_all([s])
    assert 0.0 <= p.cog_rad < 2 * math.pi and p.cog_rad == pytest.approx(math.radians(359.9))
    assert p.heading_rad == 0.0


def test_class_b_18_19_24():
    lines = (_enc({"type": 18, "mmsi": 211000001, "lat": 54.5, "lon": 10.25, "speed": 12.3,
                   "course": 271.5, "heading": 270})
             + _enc({"type": 19, "mmsi": 211000002, "lat": 54.5, "lon": 10.25, "speed": 1.0,
                     "course": 10.0, "heading": 511, "shipname": "BRAVO", "to_bow": 10, "to_stern": 5,
                     "to_port": 2, "to_starboard": 2, "ship_type": 37})
             + _enc({"type": 24, "mmsi": 211000003, "partno": 0, "shipname": "CHARLIE"})
             + _enc({"type": 24, "mmsi": 211000003, "partno": 1, "ship_type": 36, "callsign": "DA1234",
                     "to_bow": 6, "to_stern": 4, "to_port": 1, "to_starboard": 2}))
    _, ev = _feed_all(lines)
    assert _kinds(ev) == ["P18", "P19", "S19", "S24", "S24"]
    p18, p19, s19, s24a, s24b = ev
    assert p18.ais_class == "B" and p18.sog_mps == pytest.approx(12.3 * KNOT_MPS)
    assert p18.cog_rad == pytest.approx(math.radians(271.5)) and p18.heading_rad == pytest.approx(math.radians(270))
    assert p19.heading_rad is None
    assert (s19.name, s19.ship_type, s19.length_m, s19.beam_m) == ("BRAVO", 37, 15.0, 4.0)
    assert (s24a.part, s24a.name, s24a.length_m) == ("A", "CHARLIE", None)
    assert (s24b.part, s24b.name, s24b.callsign, s24b.ship_type, s24b.length_m, s24b.beam_m) == (
        "B", None, "DA1234", 36, 10.0, 3.0)


def test_type_5_static_and_zero_dimensions_unknown():
    lines = _enc({"type": 5, "mmsi": 211000005, "shipname": "ECHO", "callsign": "ECH5", "to_bow": 100,
                  "to_stern": 20, "to_port": 0, "to_starboard": 10, "ship_type": 70, "imo": 1234567,
                  "destination": "KIEL", "draught": 5.5})
    _, (s,) = _feed_all(lines)
    assert (s.name, s.callsign, s.imo, s.destination, s.draught_m) == ("ECHO", "ECH5", 1234567, "KIEL", 5.5)
    assert s.length_m == 120.0 and s.to_port_m is None and s.beam_m is None


def test_type_27_long_range():
    lines = _enc({"type": 27, "mmsi": 211000004, "lat": 54.5, "lon": 10.25, "speed": 9, "course": 90})
    lines += _enc({"type": 27, "mmsi": 211000004, "lat": 91, "lon": 181, "speed": 63, "course": 511})
    _, (a, b) = _feed_all(lines)
    assert a.lat_deg == pytest.approx(54.5, abs=1e-3) and a.sog_mps == pytest.approx(9 * KNOT_MPS)
    assert a.cog_rad == pytest.approx(math.pi / 2) and a.heading_rad is None
    assert (b.lat_deg, b.sog_mps, b.cog_rad) == (None, None, None)


def test_vdo_own_ship_flag():
    (s,) = _enc({"type": 1, "mmsi": 244660002, "lat": 1.0, "lon": 1.0}, talker="AIVDO")
    _, (p,) = _feed_all([s])
    assert p.own_ship


def test_partial_lines_across_feeds_and_newline_styles():
    s1, s2 = _enc({"type": 5, "mmsi": 211000005, "shipname": "ECHO"})
    (p,) = _enc({"type": 1, "mmsi": 244660003, "lat": 1.0, "lon": 1.0})
    blob = f"{s1}\r\n{s2}\n{p}\r\n"
    ing = AisIngest()
    ev = []
    for i in range(0, len(blob), 7):  # 7-byte chunks split every sentence
        ev += ing.feed(blob[i:i + 7].encode(), 1.0)
    assert _kinds(ev) == ["S5", "P1"]
    assert sum(v for k, v in ing.stats.items() if k in ("malformed", "bad_checksum", "missing_checksum")) == 0


def test_datagram_without_trailing_newline_is_processed():
    (p,) = _enc({"type": 1, "mmsi": 244660004, "lat": 1.0, "lon": 1.0})
    ing = AisIngest()
    assert _kinds(ing.feed(p.encode(), 0.0)) == ["P1"]
    assert _kinds(ing.feed_datagram(p.encode() + b",d-109,S2105", 0.0)) == ["P1"]


def test_partial_line_buffer_is_bounded():
    ing = AisIngest(max_line_chars=200)
    assert ing.feed(b"!AIVDM," + b"1" * 500, 0.0) == []
    assert ing.stats["line_too_long"] == 1
    (p,) = _enc({"type": 1, "mmsi": 244660005, "lat": 1.0, "lon": 1.0})
    assert _kinds(ing.feed(p + "\n", 0.0)) == ["P1"]


def test_several_lines_in_one_datagram():
    lines = [_enc({"type": 1, "mmsi": 244660100 + i, "lat": 1.0, "lon": 1.0 + i * 0.01})[0] for i in range(5)]
    ing = AisIngest()
    ev = ing.feed_datagram(("\r\n".join(lines) + "\r\n").encode(), 3.0)
    assert [e.mmsi for e in ev] == [244660100 + i for i in range(5)]


def test_tag_block_bad_checksum_rejected():
    (p,) = _enc({"type": 1, "mmsi": 244660006, "lat": 1.0, "lon": 1.0})
    tag = "s:r003669945,c:1418169601"
    good = f"\\{tag}*{nmea_checksum(tag):02X}\\{p}"
    bad = f"\\{tag}*{nmea_checksum(tag) ^ 1:02X}\\{p}"
    ing, ev = _feed_all([good, bad])
    assert _kinds(ev) == ["P1"] and ing.stats["tag_block_bad_checksum"] == 1


# -- real samples (sanity) -------------------------------------------------------------------

def _decode_file(name):
    ing = AisIngest()
    ev = ing.feed((DATA / name).read_bytes(), 0.0) + ing.flush(0.0)
    return ing, ev


def test_pyais_real_feed():
    ing, ev = _decode_file("pyais_nmea_data_sample.txt")
    pos = [e for e in ev if isinstance(e, AisPosition)]
    statics = [e for e in ev if isinstance(e, AisStatic)]
    assert len(pos) == 762 and len(statics) == 2
    assert [(e.part, e.name, e.callsign, e.ship_type) for e in statics] == [
        ("A", "SY-LUNDE", None, None), ("B", None, "PH7460", 36)]
    assert ing.stats["empty_payload"] == 100  # as documented in SOURCES.md
    # 20 orphan first fragments: 8 superseded by a reused seq id, 12 left pending
    assert ing.stats["fragment_mismatch"] + ing.pending_fragments == 20
    assert ing.stats["bad_checksum"] == 0 and ing.stats["malformed"] == 0
    assert all(e.lat_deg is None or (-90 <= e.lat_deg <= 90) for e in pos)
    assert all(e.sog_mps is None or 0 <= e.sog_mps < 102.3 * KNOT_MPS for e in pos)
    assert all(e.cog_rad is None or 0 <= e.cog_rad < 2 * math.pi for e in pos)


@pytest.mark.parametrize("name,positions,statics", [
    ("libais_test.aivdm", 34, 15),
    ("libais_typeexamples.nmea", 5, 2),
    ("libais_tagblock.nmea", 3, 1),
    ("pyais_mixed.txt", 8, 2),
])
def test_other_real_samples(name, positions, statics):
    ing, ev = _decode_file(name)
    assert sum(isinstance(e, AisPosition) for e in ev) == positions
    assert sum(isinstance(e, AisStatic) for e in ev) == statics
    assert ing.stats["bad_checksum"] == 0


def test_libais_undefined_types_counted():
    ing, _ = _decode_file("libais_test.aivdm")
    assert ing.stats["unknown_type"] == 17  # the 17 "L..." payloads of SOURCES.md


# -- robustness ------------------------------------------------------------------------------

@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_never_raises_on_bytes(data):
    ing = AisIngest()
    ev = ing.feed(data, 0.0) + ing.flush(1.0)
    assert all(isinstance(e, (AisPosition, AisStatic)) for e in ev)


_ALPHABET = "!$\\*,0123456789ABCDEFVMOIDabc:;<=>?@`w\r\n"


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet=_ALPHABET, max_size=200))
def test_never_raises_on_nmea_like_text(text):
    ing = AisIngest()
    ing.feed("!AIVDM,2,1,3,A," + text, 0.0)
    ing.feed(text, 1.0)
    ing.flush(2.0)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 60), st.integers(0, 200))
def test_single_bit_corruption_never_decodes_wrong_mmsi(pos, flip):
    (s,) = _enc({"type": 1, "mmsi": 244660007, "lat": 1.0, "lon": 1.0})
    i = 14 + pos % (len(s) - 20)
    ch = chr((ord(s[i]) ^ (1 << (flip % 6))) & 0x7F)
    corrupted = s[:i] + ch + s[i + 1:]
    ev = AisIngest().feed(corrupted + "\n", 0.0)
    assert all(e.mmsi == 244660007 for e in ev)
