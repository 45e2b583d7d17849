"""protocols.mavlink.signing: the MAVLink signing rules (signature, per-stream monotonic timestamps,
the one-minute window for a new stream) against frames built by pymavlink's own signing."""

from __future__ import annotations

import hashlib

from protocols.mavlink import mav
from protocols.mavlink.codec import MavCodec
from protocols.mavlink.signing import NEW_STREAM_WINDOW, Signer, signing_timestamp

KEY = hashlib.sha256(b"k").digest()
NOW = 1_800_000_000.0                  # a fixed UTC clock (2027)


def sender(key=KEY, ts=None, link_id=1, sysid=1):
    m = mav.MAVLink(None, srcSystem=sysid, srcComponent=1)
    m.signing.secret_key = key
    m.signing.link_id = link_id
    m.signing.timestamp = signing_timestamp(NOW) if ts is None else ts
    m.signing.sign_outgoing = True
    return m


def hb(m) -> bytes:
    return m.heartbeat_encode(mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 10, 0).pack(m)


def rx():
    return MavCodec(1, 191, Signer(KEY, clock=lambda: NOW))


def test_timestamp_units_and_epoch():
    assert signing_timestamp(1420070400.0) == 0
    assert signing_timestamp(1420070401.0) == 100_000          # 10 us units since 2015-01-01


def test_one_forged_far_future_frame_does_not_poison_the_stream():
    """pymavlink's stock check stores the timestamp before the signature check; ours does not."""
    c = rx()
    forged = bytearray(hb(sender(key=hashlib.sha256(b"attacker").digest(), ts=signing_timestamp(NOW) + 10**12)))
    assert c.feed(bytes(forged)) == []
    genuine = sender()
    assert [m.get_type() for m in c.feed(hb(genuine))] == ["HEARTBEAT"]
    assert c.signer.stats.rejected == {"bad_signature": 1}
    stock = mav.MAVLink(None, srcSystem=1, srcComponent=191)  # the same two frames, stock pymavlink
    stock.robust_parsing = True
    stock.signing.secret_key = KEY
    stock.signing.timestamp = signing_timestamp(NOW)
    stock.signing.allow_unsigned_callback = lambda *_: False
    stock.parse_buffer(bytes(forged))
    out = [m.get_type() for m in stock.parse_buffer(hb(sender())) or []]
    assert out == ["BAD_DATA"]                                  # (the documented pymavlink defect)


def test_a_new_stream_more_than_a_minute_old_is_stale_a_known_one_must_go_up():
    c = rx()
    old = sender(ts=signing_timestamp(NOW) - NEW_STREAM_WINDOW - 100, link_id=3)
    assert c.feed(hb(old)) == [] and c.signer.stats.rejected == {"stale": 1}
    ok = sender(ts=signing_timestamp(NOW) - NEW_STREAM_WINDOW + 100, link_id=4)
    frame = hb(ok)
    assert len(c.feed(frame)) == 1
    assert c.feed(frame) == [] and c.signer.stats.rejected == {"stale": 1, "replay": 1}
    # streams are per (link id, sysid, compid): another link id is its own stream
    assert len(c.feed(hb(sender(link_id=9)))) == 1


def test_radio_status_passes_unsigned_everything_else_does_not():
    c = rx()
    plain = MavCodec(51, 68)
    radio = plain.encode(plain.mav.radio_status_encode(200, 190, 90, 40, 30, 0, 0))
    assert [m.get_type() for m in c.feed(radio)] == ["RADIO_STATUS"]
    assert c.feed(plain.encode(plain.mav.heartbeat_encode(6, 8, 0, 0, 0))) == []
    assert c.signer.stats.accepted_unsigned == 1 and c.signer.stats.rejected == {"unsigned": 1}
    assert c.stats.bad_data == 0          # signing refusals are not counted as garbage


def test_what_we_send_is_signed_with_a_rising_timestamp():
    tx = MavCodec(1, 191, Signer(KEY, link_id=6, clock=lambda: NOW))
    peer = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    peer.signing.secret_key = KEY
    peer.signing.allow_unsigned_callback = lambda *_: False
    frames = [tx.encode(tx.mav.heartbeat_encode(18, 8, 0, 0, 4)) for _ in range(3)]
    msgs = [peer.parse_char(f) for f in frames]
    assert all(m is not None and m.get_signed() and m.get_link_id() == 6 for m in msgs)
    stamps = [int.from_bytes(f[-12:-6], "little") for f in frames]
    assert stamps == sorted(set(stamps)) and stamps[0] >= signing_timestamp(NOW)


def _autopilot():
    """Stock pymavlink as the autopilot's signature check (genuine frames only: its stored-timestamp
    defect does not matter here); it keeps our stream across our restart, as ArduPilot does."""
    ap = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    ap.robust_parsing = True
    ap.signing.secret_key = KEY
    ap.signing.timestamp = signing_timestamp(NOW)
    ap.signing.allow_unsigned_callback = lambda *_: False
    return ap


def _accepted(ap, frames) -> list[str]:
    out = []
    for f in frames:
        out += [m.get_type() for m in ap.parse_buffer(f) or []]
    return out


def test_the_timestamp_file_keeps_us_above_every_frame_sent_before_a_restart(tmp_path):
    """Run 1 signs 40 s worth of frames at the right time and is killed (no clean close); run 2
    starts with a clock an hour behind (no RTC, no GPS/NTP yet) and has not heard the autopilot yet
    (once it has, it adopts the autopilot's timestamp anyway).  With the timestamp file the
    autopilot accepts run 2's very first frame; without it every frame is a replay."""
    from protocols.mavlink.signing import SAVE_AHEAD, TimestampFile

    path = tmp_path / "signing.timestamp"
    for with_file in (True, False):
        if path.exists():
            path.unlink()
        ap = _autopilot()
        t = [NOW]
        tf = TimestampFile(path) if with_file else None
        run1 = MavCodec(1, 191, Signer(KEY, clock=lambda: t[0], timestamp_file=tf))
        frames = []
        for k in range(400):                      # 10 Hz for 40 s
            t[0] = NOW + k * 0.1
            frames.append(run1.encode(run1.mav.heartbeat_encode(18, 8, 0, 0, 4)))
        assert _accepted(ap, frames) == ["HEARTBEAT"] * 400
        last_sent = run1.signer.timestamp - 1
        if with_file:
            assert tf.writes == 2 and tf.bound > last_sent          # at start, and 30 s later
            assert int(path.read_text()) == tf.bound <= last_sent + SAVE_AHEAD
        slow = NOW - 3600.0
        run2 = MavCodec(1, 191, Signer(KEY, clock=lambda: slow,
                                       timestamp_file=TimestampFile(path) if with_file else None))
        later = [run2.encode(run2.mav.heartbeat_encode(18, 8, 0, 0, 4)) for _ in range(5)]
        got = _accepted(ap, later)
        if with_file:
            assert got == ["HEARTBEAT"] * 5 and run2.signer.timestamp > last_sent
        else:
            assert got == ["BAD_DATA"] * 5          # replays of our own stream: dropped


def test_a_timestamp_file_that_cannot_be_written_or_read_is_logged_once_and_signing_goes_on(tmp_path, caplog):
    from protocols.mavlink.signing import TimestampFile

    bad = TimestampFile(tmp_path / "no-such-dir" / "ts")
    tx = MavCodec(1, 191, Signer(KEY, clock=lambda: NOW, timestamp_file=bad))
    frames = [tx.encode(tx.mav.heartbeat_encode(18, 8, 0, 0, 4)) for _ in range(3)]
    assert _accepted(_autopilot(), frames) == ["HEARTBEAT"] * 3
    assert bad.errors == 1 and bad.writes == 0
    assert sum("signing_timestamp_file_write_failed" in r.getMessage() for r in caplog.records) == 1
    junk = tmp_path / "junk"
    junk.write_text("not a number\n")
    tf = TimestampFile(junk)
    assert Signer(KEY, clock=lambda: NOW, timestamp_file=tf).timestamp == signing_timestamp(NOW)
    assert tf.errors == 1
