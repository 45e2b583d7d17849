"""protocols.mavlink.fastpath decodes exactly what pymavlink's parser decodes: the same message
objects (class, fields, header, frame bytes, payload, CRC, signed flag), the same rejections and the
same parser counters, on random frames of every fixed-layout message mixed with array/string
messages, garbage, bad CRCs, truncated and split frames."""

from __future__ import annotations

import struct

import numpy as np

from protocols.mavlink import fastpath, mav
from protocols.mavlink.codec import MavCodec

_INT = {"uint8_t": (0, 2**8), "int8_t": (-2**7, 2**7), "uint16_t": (0, 2**16), "int16_t": (-2**15, 2**15),
        "uint32_t": (0, 2**32), "int32_t": (-2**31, 2**31), "uint64_t": (0, 2**64), "int64_t": (-2**63, 2**63)}


def _value(rng, ftype):
    base = ftype.split("[")[0]
    if base in _INT:
        lo, hi = _INT[base]
        if rng.random() < 0.3:
            return 0                                   # trailing zeros: MAVLink 2 payload truncation
        return int(rng.integers(lo, hi, dtype=np.int64)) if hi <= 2**63 else int(rng.integers(0, 2**63)) * 2
    if rng.random() < 0.3:
        return 0.0
    if rng.random() < 0.05:
        return float("nan")
    return float(rng.normal(0.0, 1e3))


def _random_message(rng, cls):
    return cls(*_random_args(rng, cls))


def _random_args(rng, cls):
    args = []
    for name, ftype, n in zip(cls.fieldnames, cls.fieldtypes, [cls.array_lengths[cls.ordered_fieldnames.index(f)]
                                                                 for f in cls.fieldnames]):
        if ftype == "char":
            args.append(bytes(rng.integers(97, 123, size=int(rng.integers(0, max(n, 1) + 1))).tolist()))
        elif n:
            args.append([_value(rng, ftype) for _ in range(n)])
        else:
            args.append(_value(rng, ftype))
    return args


def _stream(rng, n_frames=60):
    fast = sorted(fastpath.FAST_IDS)
    slow = sorted(set(mav.mavlink_map) - fastpath.FAST_IDS)
    tx = mav.MAVLink(None, srcSystem=int(rng.integers(1, 256)), srcComponent=int(rng.integers(0, 256)))
    out = bytearray()
    for _ in range(n_frames):
        ids = fast if rng.random() < 0.8 else slow
        msg = _random_message(rng, mav.mavlink_map[ids[int(rng.integers(len(ids)))]])
        frame = bytearray(msg.pack(tx))
        tx.seq = (tx.seq + 1) % 256
        u = rng.random()
        if u < 0.04:
            frame[int(rng.integers(10, len(frame)))] ^= 0x5A        # corrupted: CRC error
        elif u < 0.07:
            out += bytes(rng.integers(0, 256, size=int(rng.integers(1, 8))).tolist())   # garbage before it
        elif u < 0.09:
            frame = frame[:int(rng.integers(1, len(frame)))]        # truncated (the rest never comes)
        out += frame
    return bytes(out)


def _key(m):
    if m.get_type() in ("BAD_DATA",) or m.get_type().startswith("UNKNOWN"):
        return (m.get_type(), bytes(m.get_msgbuf()), str(getattr(m, "reason", "")))
    h = m.get_header()
    return (type(m), repr([getattr(m, f) for f in m.get_fieldnames()]), bytes(m.get_msgbuf()), bytes(m.get_payload()),
            m.get_crc(), m.get_signed(), type(m.get_msgbuf()), type(m.get_payload()),
            (h.msgId, h.incompat_flags, h.compat_flags, h.mlen, h.seq, h.srcSystem, h.srcComponent))


def _counters(p):
    return (p.total_bytes_received, p.total_packets_received, p.total_receive_errors, p.buf_len())


def _parser():
    p = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    p.robust_parsing = True
    return p


def test_fast_path_decodes_what_pymavlink_decodes():
    rng = np.random.default_rng(8)
    n_fast = 0
    for _ in range(200):
        data = _stream(rng)
        ref, new = _parser(), _parser()
        cuts = sorted(set(int(c) for c in rng.integers(0, len(data), size=int(rng.integers(0, 4)))))
        want, got = [], []
        for a, b in zip([0] + cuts, cuts + [len(data)]):          # the same bytes, fed in pieces
            want += ref.parse_buffer(data[a:b]) or []
            got += fastpath.parse_buffer(new, data[a:b])
        assert [_key(m) for m in got] == [_key(m) for m in want]
        assert _counters(new) == _counters(ref)
        n_fast += sum(m.get_msgId() in fastpath.FAST_IDS for m in want if m.get_type() != "BAD_DATA")
    assert n_fast > 5000                      # the fast path really ran


def test_codec_stats_unchanged_by_the_fast_path(monkeypatch):
    rng = np.random.default_rng(9)
    data = b"".join(_stream(rng) for _ in range(20))
    a, b = MavCodec(1, 1), MavCodec(1, 1)
    got = [_key(m) for m in a.feed(data)]
    monkeypatch.setattr(fastpath, "parse_buffer", lambda m, d: m.parse_buffer(d) or [])
    want = [_key(m) for m in b.feed(data)]
    assert got == want and a.stats == b.stats
    assert a.stats.crc_errors > 0 and a.stats.bad_data > 0 and a.stats.messages_in > 500


def test_frames_it_leaves_to_pymavlink():
    assert mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT in fastpath.FAST_IDS
    assert mav.MAVLINK_MSG_ID_HEARTBEAT in fastpath.FAST_IDS
    assert mav.MAVLINK_MSG_ID_STATUSTEXT not in fastpath.FAST_IDS        # a string
    assert mav.MAVLINK_MSG_ID_AIS_VESSEL not in fastpath.FAST_IDS        # strings
    assert mav.MAVLINK_MSG_ID_HOME_POSITION not in fastpath.FAST_IDS     # an array (q)
    assert struct.calcsize("<BBBBBBBHB") == 10


def _packed(m):
    h = m._header
    return (bytes(m._msgbuf), type(m._msgbuf), bytes(m._payload), type(m._payload), m._crc,
            (h.msgId, h.incompat_flags, h.compat_flags, h.mlen, h.seq, h.srcSystem, h.srcComponent))


def _want_or_refused_alike(want, got, what):
    """``want()``, the reference frame; None where it raises and ``got()`` raises the same (a value
    neither can pack): ``got()`` packing what ``want()`` refused fails the test (``what``)."""
    try:
        return want()
    except Exception as exc:
        try:
            got()
        except type(exc):
            return None
        raise AssertionError(what)


def test_fast_pack_is_pymavlinks_pack():
    rng = np.random.default_rng(10)
    n = 0
    for msgid in sorted(mav.mavlink_map):
        cls = mav.mavlink_map[msgid]
        for _ in range(20):
            args = _random_args(rng, cls)
            msg, twin = cls(*args), cls(*args)
            src = (int(rng.integers(1, 256)), int(rng.integers(0, 256)))
            a, b = mav.MAVLink(None, *src), mav.MAVLink(None, *src)
            a.seq = b.seq = int(rng.integers(0, 256))
            want = _want_or_refused_alike(lambda: twin.pack(b), lambda: fastpath.pack(msg, a),
                                          f"{cls.msgname}: the fast path packed what pymavlink refused")
            if want is None:                           # a value it cannot pack: the fast path refuses it alike
                continue
            assert fastpath.pack(msg, a) == want
            assert _packed(msg) == _packed(twin)
            n += msgid in fastpath.FAST_IDS
    assert n > 2000


def test_codec_encode_signed_still_signs():
    tx = MavCodec(1, 1)                                  # signing: pymavlink's own pack, signature and all
    tx.mav.signing.sign_outgoing = True
    tx.mav.signing.secret_key = bytes(32)
    frame = tx.encode(tx.mav.attitude_encode(1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0))
    assert frame[2] & mav.MAVLINK_IFLAG_SIGNED and len(frame) == 10 + frame[1] + 2 + 13
    got = MavCodec(2, 1).feed(frame)        # no key here: pymavlink accepts it unchecked, the fast path stays out
    assert [m.get_type() for m in got] == ["ATTITUDE"] and got[0].get_signed() is False


def test_frame_crc_is_pymavlinks_reference_crc():
    rng = np.random.default_rng(11)
    for n in (0, 1, 2, 9, 40, 280):
        data = bytes(rng.integers(0, 256, size=n).tolist())
        assert fastpath._x25(data) == mav._x25crc_slow(data).crc       # pymavlink's pure-Python X.25


def test_pack_fields_is_pymavlinks_pack():
    """The frame from the class and constructor arguments, no message object: pymavlink's bytes (or
    its refusal, or None where the message has to go through pymavlink's own pack)."""
    rng = np.random.default_rng(12)
    n = 0
    for msgid in sorted(mav.mavlink_map):
        cls = mav.mavlink_map[msgid]
        for _ in range(20):
            args = tuple(_random_args(rng, cls))
            src = (int(rng.integers(1, 256)), int(rng.integers(0, 256)))
            a, b = mav.MAVLink(None, *src), mav.MAVLink(None, *src)
            a.seq = b.seq = int(rng.integers(0, 256))
            try:
                want = cls(*args).pack(b)
            except Exception as exc:
                try:
                    got = fastpath.pack_fields(cls, args, a)
                except type(exc):
                    continue
                assert got is None and msgid not in fastpath.FAST_IDS, cls.msgname
                continue
            got = fastpath.pack_fields(cls, args, a)
            if msgid in fastpath.FAST_IDS:
                assert got == bytes(want) and type(got) is bytes, cls.msgname
                n += 1
            else:
                assert got is None
            assert a.seq == b.seq            # (the codec advances it, as after pack)
    assert n > 2000


def test_codec_encode_fields_is_encode():
    rng = np.random.default_rng(13)
    tx_a, tx_b = MavCodec(7, 3), MavCodec(7, 3)
    ids = sorted(mav.mavlink_map)
    for _ in range(3000):
        cls = mav.mavlink_map[ids[int(rng.integers(len(ids)))]]
        args = tuple(_random_args(rng, cls))
        want = _want_or_refused_alike(lambda: tx_b.encode(cls(*args)), lambda: tx_a.encode_fields(cls, args),
                                      f"{cls.msgname}: encode_fields packed what encode refused")
        if want is None:
            continue
        assert tx_a.encode_fields(cls, args) == want
    assert (tx_a.mav.seq, tx_a.mav.total_packets_sent, tx_a.mav.total_bytes_sent, tx_a.stats) == (
        tx_b.mav.seq, tx_b.mav.total_packets_sent, tx_b.mav.total_bytes_sent, tx_b.stats)


def test_codec_encode_fields_signed_still_signs():
    tx = MavCodec(1, 1)
    tx.mav.signing.sign_outgoing = True
    tx.mav.signing.secret_key = bytes(32)
    frame = tx.encode_fields(mav.MAVLink_attitude_message, (1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0))
    assert frame[2] & mav.MAVLINK_IFLAG_SIGNED and len(frame) == 10 + frame[1] + 2 + 13


def test_frames_after_an_array_or_string_message_stay_on_the_fast_path():
    """A clean buffer of fixed-layout frames with AIS_VESSEL / STATUSTEXT / PARAM_VALUE among them:
    pymavlink gets those frames one by one (nothing else), and the result is still its own."""
    rng = np.random.default_rng(14)
    slow_ids = (mav.MAVLINK_MSG_ID_AIS_VESSEL, mav.MAVLINK_MSG_ID_STATUSTEXT, mav.MAVLINK_MSG_ID_PARAM_VALUE)
    fast = sorted(fastpath.FAST_IDS)
    for _ in range(100):
        tx = mav.MAVLink(None, srcSystem=1, srcComponent=1)
        frames = []
        for _ in range(30):
            mid = slow_ids[int(rng.integers(3))] if rng.random() < 0.25 else fast[int(rng.integers(len(fast)))]
            frames.append(bytes(_random_message(rng, mav.mavlink_map[mid]).pack(tx)))
            tx.seq = (tx.seq + 1) % 256
        data = b"".join(frames)
        ref, new = _parser(), _parser()
        want = ref.parse_buffer(data) or []
        fed = []
        real = new.parse_buffer
        new.parse_buffer = lambda d: (fed.append(bytes(d)), real(d))[1]
        got = fastpath.parse_buffer(new, data)
        assert [_key(m) for m in got] == [_key(m) for m in want]
        assert _counters(new) == _counters(ref)
        assert fed == [f for f in frames if f[7] | (f[8] << 8) | (f[9] << 16) in slow_ids]
