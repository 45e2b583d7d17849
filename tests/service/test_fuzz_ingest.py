"""Fuzz-and-fault suite, in process (issue 10, goals): the service's own ingest paths, fed directly
(no sockets, so the volumes fit a CI budget): >= 100k NMEA lines (mutations of the real samples and
the 35 annotated malformed cases, tests/data/ais), >= 10k MAVLink frames (random bytes, valid-CRC
frames with garbage fields, spoofed system and component ids) and >= 2k Zenoh tracks_in payloads.

For each: no exception escapes and nothing is logged as an error (0 crashes); the counters account
for exactly what was injected; what was rejected changed nothing the decision core sees (the track
table, the own-ship state, the mode).  The closed-loop half (no setpoint from a rejected input, with
the plant) is tests/e2e/test_e2e_fuzz.py.  Seeded numpy Generators: a failure reproduces.
"""

from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path

import numpy as np
import pytest

from protocols.mavlink import mav
from protocols.mavlink.codec import MavCodec
from service.app import ColavService
from service.config import load_config
from service.tracks import REJECT_KEYS

DATA = Path(__file__).resolve().parents[1] / "data" / "ais"
SAMPLES = ("pyais_nmea_data_sample.txt", "pyais_mixed.txt", "libais_test.aivdm", "libais_typeexamples.nmea",
           "libais_tagblock.nmea", "edge_cases.nmea")
OWN = (37.95, 23.63)          # the Saronic gulf, where most of pyais's sample is (Piraeus)
PEER = ("127.0.0.1", 40000)

# what a position / static event fed to the table can end as: exactly one of these (docs/tracks.md)
TERMINAL = ("positions", "statics", "own_ship_ignored", "duplicate", *REJECT_KEYS)


def sample_lines() -> list[str]:
    out: list[str] = []
    for name in SAMPLES:
        out += [ln for ln in (DATA / name).read_text(encoding="ascii", errors="replace").splitlines() if ln.strip()]
    for case in json.loads((DATA / "edge_cases.json").read_text()):
        out += [s for s in case["sentences"] if s.strip()]
    return out


_ALPHABET = np.frombuffer(bytes(range(32, 127)) + b"\x00\x01\x7f\x80\xff\xfe\x1b\t", dtype=np.uint8)
_HEXISH = np.frombuffer(b"0123456789ABCDEFxz", dtype=np.uint8)


def _pick(rng: np.random.Generator, alphabet: np.ndarray, k: int) -> bytes:
    return alphabet[rng.integers(0, len(alphabet), k)].tobytes()


def mutate(rng: np.random.Generator, line: bytes, pool: list[bytes]) -> bytes:
    """One mutation: flip / insert / delete bytes, truncate, duplicate or drop a field, splice two
    lines, damage the checksum, or a line of random bytes.  Never a line break (so the line count
    is known)."""
    b = bytearray(line)
    op = int(rng.integers(0, 10))
    if op == 0 and b:                                          # flip 1-3 bytes
        for _ in range(int(rng.integers(1, 4))):
            b[int(rng.integers(0, len(b)))] = _pick(rng, _ALPHABET, 1)[0]
    elif op == 1:                                              # insert
        k = int(rng.integers(0, len(b) + 1))
        b[k:k] = _pick(rng, _ALPHABET, int(rng.integers(1, 6)))
    elif op == 2 and b:                                        # delete
        k = int(rng.integers(0, len(b)))
        del b[k:k + int(rng.integers(1, 6))]
    elif op == 3 and b:                                        # truncate
        b = b[:int(rng.integers(0, len(b)))]
    elif op == 4:                                              # duplicate / drop a comma field
        f = bytes(b).split(b",")
        k = int(rng.integers(0, len(f)))
        f = f[:k] + [f[k]] + f[k:] if rng.random() < 0.5 else f[:k] + f[k + 1:]
        b = bytearray(b",".join(f))
    elif op == 5:                                              # splice with another line
        o = pool[int(rng.integers(0, len(pool)))]
        b = b[:int(rng.integers(0, len(b) + 1))] + o[int(rng.integers(0, len(o) + 1)):]
    elif op == 6 and b"*" in b:                                # wrong checksum digits
        k = bytes(b).rfind(b"*")
        b[k + 1:k + 3] = _pick(rng, _HEXISH, 2)
    elif op == 7:                                              # random bytes
        b = bytearray(_pick(rng, _ALPHABET, int(rng.integers(0, 120))))
    elif op == 8:                                              # very long
        b = b * int(rng.integers(2, 12))
    else:                                                      # the line unchanged (valid ones stay valid)
        pass
    return bytes(b)


def make_service(**over) -> ColavService:
    """The service, not started (no sockets): its ingest paths are called directly.  Track
    admission out to 300 km, so the table sees the samples' vessels (the Saronic gulf)."""
    sections = {"zenoh": {"enabled": False}, "ais": {"nmea_udp": ""}, "records": {"dir": None},
                "tracks": {"max_range_m": 300_000.0}}
    for k, v in over.items():
        sections[k] = {**sections.get(k, {}), **v}
    return ColavService(load_config(None, **sections), warm_up=False)


class Autopilot:
    """The genuine autopilot's frames (sysid 1, compid 1) into the service's link, as it hears them."""

    def __init__(self, svc: ColavService) -> None:
        self.svc, self.codec, self.t0 = svc, MavCodec(1, 1), time.monotonic()
        self.t_boot_ms = 10_000

    def send(self, msg, peer=PEER) -> None:
        self.svc.link._on_data(self.codec.encode(msg), f"{peer[0]}:{peer[1]}")

    def heartbeat(self, mode: int = 10) -> None:
        self.send(self.codec.mav.heartbeat_encode(mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                  mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                                                  | mav.MAV_MODE_FLAG_SAFETY_ARMED, mode, 4))

    def fix(self, dt_ms: int = 100) -> None:
        self.t_boot_ms += dt_ms
        self.send(self.codec.mav.global_position_int_encode(self.t_boot_ms, int(OWN[0] * 1e7), int(OWN[1] * 1e7),
                                                            0, 0, 0, 0, 0, 0))


def started(svc: ColavService) -> Autopilot:
    ap = Autopilot(svc)
    ap.heartbeat()
    for _ in range(3):
        ap.fix()
    assert svc.link.alive and svc.ownship.frame is not None and svc.tracks.frame is not None
    return ap


@pytest.fixture
def no_errors(caplog):
    """Fails the test if anything was logged at ERROR (a caught exception in an ingest path)."""
    caplog.set_level(logging.WARNING)
    yield caplog
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert not errors, [r.getMessage() for r in errors[:3]]


def _snapshot(svc: ColavService) -> list:
    now = svc.now_s()
    return [(v.target_id, v.source, round(v.north_m, 3), round(v.east_m, 3), v.speed_mps)
            for v in svc.tracks.tracks(now, geodetic=False)]


# -- NMEA -------------------------------------------------------------------------------------------


def test_fuzz_nmea_100k_lines_through_the_service_ingest(no_errors):
    rng = np.random.default_rng(20261217)
    pool = [ln.encode("ascii", "replace") for ln in sample_lines()]
    svc = make_service()
    ap = started(svc)
    n_lines = n_dgrams = blank = comment = 0
    while n_lines < 100_000:
        batch = []
        for _ in range(int(rng.integers(1, 9))):
            src = pool[int(rng.integers(0, len(pool)))]
            line = mutate(rng, src, pool) if rng.random() < 0.85 else src
            batch.append(line)
            s = line.decode("ascii", "replace").strip()
            blank += not s
            comment += s.startswith("#")
        svc._on_nmea(b"".join(x + b"\r\n" for x in batch), PEER)
        n_lines += len(batch)
        n_dgrams += 1
        if n_dgrams % 200 == 0:
            ap.fix()                      # the autopilot clock moves on (rate limits, expiry)
    st = svc.nmea_stats()
    ts = svc.tracks.stats
    assert svc.stats.nmea_datagrams == n_dgrams
    # every line counted once at the door: as a line, a comment or a blank
    assert st["lines"] == n_lines - blank - comment and st["comment"] == comment
    # every event the ingest produced ended in exactly one table outcome (accepted, ignored, refused)
    assert sum(ts[k] for k in TERMINAL) == st["positions"] + st["statics"]
    assert st["positions"] > 5_000 and ts["positions"] > 500     # the valid and still-valid lines got in
    assert sum(ts[k] for k in REJECT_KEYS) > 1_000
    assert sum(v for k, v in st.items() if k in ("bad_checksum", "malformed", "missing_checksum")) > 20_000
    # nothing implausible or far reached the table
    for v in svc.tracks.tracks(svc.now_s(), geodetic=False):
        assert v.speed_mps <= svc.cfg.tracks.max_target_speed_mps
        assert math.hypot(v.north_m, v.east_m) <= 300_000.0 + 1e-6


def _one_valid_sentence(line: str) -> bool:
    from protocols.nmea import AisIngest

    ing = AisIngest()
    ing.feed((line + "\r\n").encode(), 0.0)
    return ing.stats["sentences"] == 1


def test_rejected_nmea_changes_nothing_the_decision_sees(no_errors):
    """10k sample sentences with a damaged checksum, then 10k random lines: exactly that many
    rejections and the table (what decide() sees) is unchanged."""
    rng = np.random.default_rng(7)
    svc = make_service()
    ap = started(svc)
    good = [ln for ln in sample_lines() if _one_valid_sentence(ln)]
    assert len(good) > 1000
    for ln in good:                                   # the real sample first: some tracks in the table
        svc._on_nmea((ln + "\r\n").encode(), PEER)
    ap.fix()
    before = _snapshot(svc)
    stats0 = dict(svc.tracks.stats)
    assert before, "the sample put no track in the table"
    st0 = svc.nmea_stats()
    n = 0
    while n < 10_000:
        ln = good[int(rng.integers(0, len(good)))]
        sentence = ln.rsplit("\\", 1)[-1]
        k = len(ln) - len(sentence) + sentence.find("*")
        hh = ln[k + 1:k + 3]
        wrong = f"{(int(hh, 16) + int(rng.integers(1, 256))) % 256:02X}"
        svc._on_nmea((ln[:k + 1] + wrong + ln[k + 3:] + "\r\n").encode(), PEER)
        n += 1
    st1 = svc.nmea_stats()
    assert st1["bad_checksum"] - st0["bad_checksum"] == 10_000
    assert st1["positions"] == st0["positions"] and st1["statics"] == st0["statics"]
    # random printable lines that are not NMEA at all
    for _ in range(10_000):
        junk = bytes(rng.integers(32, 127, int(rng.integers(1, 90)), dtype=np.uint8))
        svc._on_nmea(junk.replace(b"!", b"?").replace(b"\\", b"/").replace(b"$", b"%").replace(b"#", b"+")
                     + b"\r\n", PEER)
    st2 = svc.nmea_stats()
    assert st2["lines"] - st1["lines"] + st2["blank_line"] - st1["blank_line"] == 10_000
    assert st2["malformed"] - st1["malformed"] + st2["blank_line"] - st1["blank_line"] == 10_000
    assert _snapshot(svc) == before
    assert dict(svc.tracks.stats) == stats0


# -- MAVLink ----------------------------------------------------------------------------------------

_INT = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767), "uint16_t": (0, 65535),
        "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1), "int64_t": (-2**63, 2**63 - 1),
        "uint64_t": (0, 2**64 - 1)}
_FLOATS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1e38, -1e38, 1.0, -1.0)
# what the service reads, plus a few others
TYPES = ("HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "SYSTEM_TIME", "AIS_VESSEL",
         "COMMAND_ACK", "PARAM_VALUE", "HOME_POSITION", "STATUSTEXT", "MISSION_CURRENT", "SYS_STATUS",
         "GPS_RAW_INT", "SET_MODE", "COMMAND_LONG")


def _classes():
    return {t: mav.mavlink_map[getattr(mav, f"MAVLINK_MSG_ID_{t}")] for t in TYPES}


def _garbage(rng: np.random.Generator, cls):
    args = []
    for i, (name, ftype) in enumerate(zip(cls.fieldnames, cls.fieldtypes)):
        n = cls.array_lengths[cls.orders[i]]

        def one():
            if ftype in ("float", "double"):
                return _FLOATS[int(rng.integers(0, len(_FLOATS)))] if rng.random() < 0.4 else float(rng.normal(0, 1e6))
            if ftype == "char":
                return bytes(rng.integers(0, 256, int(rng.integers(0, (n or 1) + 1)), dtype=np.uint8))
            lo, hi = _INT[ftype]
            if rng.random() < 0.3:
                return (lo, hi, 0, 1)[int(rng.integers(0, 4))]
            dt = np.uint64 if ftype == "uint64_t" else np.int64
            return int(rng.integers(lo, hi, endpoint=True, dtype=dt))
        if ftype == "char":
            args.append(one())
        else:
            args.append([one() for _ in range(n)] if n else one())
    return cls(*args)


def test_fuzz_mavlink_10k_frames_into_the_service_link(no_errors):
    rng = np.random.default_rng(20261218)
    svc = make_service()
    ap = started(svc)
    classes = _classes()
    mode0, state0 = svc.guidance.mode, svc.guidance.state
    link = svc.link
    l0 = link.stats.as_dict()
    peer = f"{PEER[0]}:{PEER[1]}"
    stream = bytearray()
    injected = {"frames": 0, "foreign": 0, "spoofed_comp": 0, "autopilot": 0, "param_from_ap": 0}
    codecs = {}
    ref = MavCodec(200, 1)        # what is on the wire, as an independent parser reads it
    decoded: list = []
    fed = 0
    # junk with a frame start in it swallows the frames after it: go on until 10k frames are readable
    while len(decoded) < 10_000:
        if injected["frames"] % 500 == 0 and len(stream) > fed:
            decoded += ref.feed(bytes(stream[fed:]))
            fed = len(stream)
        r = rng.random()
        if r < 0.15:                              # random bytes, sometimes with a frame start in them
            junk = bytearray(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
            if rng.random() < 0.3:
                junk[int(rng.integers(0, len(junk)))] = 0xFD
            stream += junk
            continue
        t = TYPES[int(rng.integers(0, len(TYPES)))]
        if r < 0.55:                              # a spoofed system id
            sysid, compid = int(rng.integers(2, 256)), int(rng.integers(0, 256))
            injected["foreign"] += 1
        elif r < 0.8:                             # the autopilot's system, another component
            sysid, compid = 1, int(rng.integers(2, 256))
            injected["spoofed_comp"] += 1
        else:                                     # valid CRC from the autopilot itself, garbage fields
            if t in ("HEARTBEAT", "SYSTEM_TIME", "GLOBAL_POSITION_INT"):
                t = "AIS_VESSEL"   # those are the autopilot's word (mode; clock and fix: gated, e2e test)
            sysid, compid = 1, 1
            injected["autopilot"] += 1
            injected["param_from_ap"] += t == "PARAM_VALUE"
        c = codecs.setdefault((sysid, compid), MavCodec(sysid, compid))
        stream += c.encode(_garbage(rng, classes[t]))
        injected["frames"] += 1
    decoded += ref.feed(bytes(stream[fed:]))
    me = (link.system_id, link.component_id)

    def echo(m) -> bool:
        return (m.get_srcSystem(), m.get_srcComponent()) == me
    on_wire = {"foreign": sum(m.get_srcSystem() != 1 and not echo(m) for m in decoded),
               "from_ap_sys": sum(m.get_srcSystem() == 1 and not echo(m) for m in decoded),
               "echo": sum(echo(m) for m in decoded)}
    # the service hears it in chunks of any size, as TCP delivers it
    k = 0
    while k < len(stream):
        n = int(rng.integers(1, 2048))
        link._on_data(bytes(stream[k:k + n]), peer)
        k += n
    l1 = link.stats.as_dict()
    assert l1["handler_errors"] == 0
    assert l1["bad_bytes"] > l0["bad_bytes"]
    # exactly what was decoded: foreign systems ignored, our own ids are echoes, the autopilot's
    # system dispatched (or, with issue 10 build 4, refused from a component that is not the autopilot)
    assert l1["foreign_messages"] - l0["foreign_messages"] == on_wire["foreign"]
    assert l1["own_echoes"] - l0["own_echoes"] == on_wire["echo"]
    assert (l1["messages_in"] - l0["messages_in"]) + (l1.get("foreign_component", 0) - l0.get("foreign_component", 0)) \
        == on_wire["from_ap_sys"]
    # ... exactly: the AUTOPILOT_ONLY types from another component refused, counted by reason
    from service.link import AUTOPILOT_ONLY
    ap_sys = [m for m in decoded if m.get_srcSystem() == 1 and not echo(m)]
    spoofed = sum(m.get_srcComponent() != 1 and m.get_type() in AUTOPILOT_ONLY for m in ap_sys)
    assert l1.get("foreign_component", 0) - l0.get("foreign_component", 0) == spoofed > 500
    assert l1["messages_in"] - l0["messages_in"] == len(ap_sys) - spoofed
    # no parameter was requested: every PARAM_VALUE from the autopilot itself is refused
    params = sum(m.get_type() == "PARAM_VALUE" and m.get_srcComponent() == 1 for m in ap_sys)
    assert l1["params_rejected"] - l0["params_rejected"] == params > 50 and not link.params
    from service.plausibility import status_counters
    sc = status_counters(svc)
    assert sc.get("rej.mavlink.foreign_component", 0) == l1.get("foreign_component", 0)
    assert sc.get("rej.mavlink.param_value", 0) == l1["params_rejected"]
    # the mode the guidance believes did not move (heartbeats from others are not the autopilot's)
    assert svc.guidance.mode == mode0 and svc.guidance.state == state0
    # no AIS_VESSEL of garbage fields got into the table (a loop over its tracks here checked nothing:
    # there are none - random positions are tens of km off, or invalid, or implausibly fast)
    assert svc.tracks.stats["positions"] == 0 and svc.tracks.tracks(svc.now_s(), geodetic=False) == []
    # every AIS_VESSEL of the autopilot was handled once and ended in exactly one table outcome
    ais = sum(m.get_type() == "AIS_VESSEL" and m.get_srcComponent() == 1 for m in ap_sys)
    assert svc.stats.ais_vessel == ais > 100
    ts = svc.tracks.stats
    assert sum(ts[k] for k in TERMINAL if k != "statics") == ais, {k: ts[k] for k in TERMINAL if ts[k]}
    # the link still works: the autopilot's own heartbeat and fix go through
    hb0 = link.stats.autopilot_heartbeats
    ap.heartbeat()
    assert link.stats.autopilot_heartbeats == hb0 + 1 and svc.guidance.mode == mode0
    print(f"mavlink fuzz: {injected}, decoded {len(decoded)}, {on_wire}, bad bytes "
          f"{l1['bad_bytes'] - l0['bad_bytes']}")


def test_spoofed_components_never_speak_for_the_autopilot(no_errors):
    """2,000 frames with garbage fields from the autopilot's system id but other component ids:
    no reboot, no own-ship change, no track, no mode change (issue 10 build 4; before it, a stamped
    message with time_boot_ms going back from another component reset the own ship as a reboot)."""
    rng = np.random.default_rng(99)
    svc = make_service()
    ap = started(svc)
    classes = _classes()
    fix0, clock0, mode0 = svc.ownship.fix, dict(svc.clock.stats.__dict__), svc.guidance.mode
    tracks0 = _snapshot(svc)
    peer = f"{PEER[0]}:{PEER[1]}"
    own = {"HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "SYSTEM_TIME", "HOME_POSITION",
           "COMMAND_ACK", "PARAM_VALUE", "AIS_VESSEL"}
    codecs = {}
    for i in range(2_000):
        comp = int(rng.integers(2, 256))
        if comp == svc.link.component_id:
            comp = 2
        t = sorted(own)[i % len(own)]
        c = codecs.setdefault(comp, MavCodec(1, comp))
        svc.link._on_data(c.encode(_garbage(rng, classes[t])), peer)
    assert svc.stats.reboots == 0 and dict(svc.clock.stats.__dict__) == clock0
    assert svc.ownship.fix is fix0
    assert _snapshot(svc) == tracks0 and svc.tracks.stats["ais_vessel"] == 0
    assert svc.guidance.mode == mode0 and svc.link.stats.handler_errors == 0
    ap.fix()
    assert svc.ownship.fix is not fix0          # the autopilot itself is still heard


# -- Zenoh tracks_in ---------------------------------------------------------------------------------


def _payloads(rng: np.random.Generator, n: int) -> list[bytes | None]:
    good = {"id": "r1", "stamp_unix_s": time.time(), "north_m": 100.0, "east_m": 0.0, "course_deg": 90.0,
            "speed_mps": 2.0}
    kinds = [
        lambda: bytes(rng.integers(0, 256, int(rng.integers(0, 400)), dtype=np.uint8)),
        lambda: b"{" * int(rng.integers(1, 5000)),
        lambda: json.dumps({**good, "speed_mps": "fast"}).encode(),
        lambda: json.dumps({**good, "north_m": float(rng.normal(0, 1e3)), "lat_deg": 1.0}).encode(),
        lambda: json.dumps([good] * int(rng.integers(257, 400))).encode(),
        lambda: b" " * int(rng.integers(70_000, 300_000)),
        lambda: json.dumps({"tracks": []}).encode(),
        lambda: b"[]",
        lambda: json.dumps({**good, "id": "x" * int(rng.integers(65, 200))}).encode(),
        lambda: "\u00e9t\u00e9".encode("latin-1"),
        lambda: None,
    ]
    return [kinds[int(rng.integers(0, len(kinds)))]() for _ in range(n)]


def test_fuzz_zenoh_2k_payloads_counted_by_reason(no_errors):
    rng = np.random.default_rng(5)
    svc = make_service(zenoh={"enabled": True, "listen": ["tcp/127.0.0.1:1"], "tracks_in_rate_hz": 1e6,
                              "tracks_in_burst": 10**6})
    started(svc)
    pub = svc.publisher
    before = _snapshot(svc)
    payloads = _payloads(rng, 2_500)
    for i, p in enumerate(payloads):
        res = pub.admit(p, 1000.0 + i * 1e-3)
        assert res is None, (i, p[:80] if p else p)
    st = pub.stats
    assert st.received_in == 2_500 and st.rejected_in == 2_500 and st.accepted_in == 0
    assert sum(st.rejected_by_reason.values()) == 2_500
    assert set(st.rejected_by_reason) <= {"unreadable", "too_large", "too_many_tracks", "not_utf8", "invalid_json",
                                          "empty", "invalid_schema"}
    assert _snapshot(svc) == before
    # the status exposes them by reason
    from service.plausibility import status_counters

    sc = status_counters(svc)
    assert sum(v for k, v in sc.items() if k.startswith("rej.zenoh.")) == 2_500
    # well-formed payloads the track table must refuse: a future stamp, 60 m/s, 400 km away
    now = time.time()
    bad_tracks = {"future_stamp": {"stamp_unix_s": 1e12, "north_m": 300.0, "east_m": 0.0},
                  "implausible_speed": {"stamp_unix_s": now, "north_m": 300.0, "east_m": 0.0, "speed_mps": 60.0},
                  "out_of_range": {"stamp_unix_s": now, "north_m": 0.0, "east_m": 400_000.0}}
    t0 = dict(svc.tracks.stats)
    for i in range(600):
        reason = sorted(bad_tracks)[i % 3]
        tr = {"id": f"b{i}", "course_deg": 180.0, "speed_mps": 5.0, **bad_tracks[reason]}
        res = pub.admit(json.dumps(tr).encode(), 3000.0 + i * 1e-3)
        assert res is not None, reason
        svc._on_external(res.tracks, 0.0)
    for reason in bad_tracks:
        assert svc.tracks.stats[reason] - t0[reason] == 200, (reason, svc.tracks.stats)
    assert pub.stats.accepted_in == 600 and svc.stats.external_tracks == 0
    assert _snapshot(svc) == before
    # and a flood at the default rate: everything beyond the bucket is rate_limited, counted
    svc2 = make_service(zenoh={"enabled": True, "listen": ["tcp/127.0.0.1:1"]})
    ok = sum(svc2.publisher.admit(json.dumps({"id": f"f{i}", "stamp_unix_s": time.time(), "north_m": 1e4,
                                              "east_m": 0.0, "course_deg": 0.0, "speed_mps": 1.0}).encode(),
                                  2000.0 + i / 2400.0) is not None for i in range(2_400))   # 2,400/s for 1 s
    s2 = svc2.publisher.stats
    assert ok == s2.accepted_in and 20 + 19 <= ok <= 20 + 21       # the burst + 20/s
    assert s2.rejected_by_reason == {"rate_limited": 2_400 - ok}
