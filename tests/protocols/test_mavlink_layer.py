"""protocols.mavlink: the sans-I/O codec and the asyncio endpoints (loopback only)."""

from __future__ import annotations

import asyncio
import os
import random

import pytest

from protocols.mavlink import mav
from protocols.mavlink.codec import MavCodec
from protocols.mavlink.endpoints import open_endpoint, parse_url


def _heartbeat(codec: MavCodec) -> bytes:
    msg = codec.mav.heartbeat_encode(mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                     mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10, mav.MAV_STATE_ACTIVE)
    return codec.encode(msg)


def test_mavlink2_round_trip_with_ids_and_sequence():
    tx, rx = MavCodec(7, 191), MavCodec(1, 1)
    frames = b"".join(_heartbeat(tx) for _ in range(3))
    assert frames[0] == 0xFD  # MAVLink 2 magic
    msgs = rx.feed(frames)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"] * 3
    assert [m.get_seq() for m in msgs] == [0, 1, 2]
    assert all(m.get_srcSystem() == 7 and m.get_srcComponent() == 191 for m in msgs)
    assert msgs[0].custom_mode == 10
    assert rx.stats.messages_in == 3 and rx.stats.bad_data == 0


def test_frames_split_across_feeds_reassemble():
    tx, rx = MavCodec(1, 1), MavCodec(2, 2)
    data = _heartbeat(tx) + _heartbeat(tx)
    got = []
    for i in range(len(data)):
        got += rx.feed(data[i:i + 1])
    assert len(got) == 2


def test_garbage_crc_error_and_unknown_id_are_counted_not_raised():
    tx, rx = MavCodec(1, 1), MavCodec(2, 2)
    good = _heartbeat(tx)
    bad_crc = bytearray(_heartbeat(tx))
    bad_crc[-1] ^= 0xFF
    # a well-formed MAVLink 2 frame with an id no dialect defines (0xFFFFFF) and a made-up CRC
    unknown = bytes([0xFD, 1, 0, 0, 0, 1, 1, 0xFF, 0xFF, 0xFF, 0x42, 0x00, 0x00])
    stream = b"\x00garbage\x01\x02" + good + bytes(bad_crc) + unknown + good
    msgs = rx.feed(stream)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT", "HEARTBEAT"]
    assert rx.stats.bad_data >= 2
    assert rx.stats.crc_errors >= 1
    assert rx.stats.reasons.get("bad_prefix", 0) >= 1


def test_random_bytes_never_raise_and_parser_recovers():
    rng = random.Random(1234)
    tx, rx = MavCodec(1, 1), MavCodec(2, 2)
    for _ in range(200):
        assert isinstance(rx.feed(bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 300)))), list)
    # after the storm, a few good frames still come through (the first may be swallowed by a
    # partial frame left in the parser, as on any MAVLink link)
    got = []
    for _ in range(5):
        got += rx.feed(_heartbeat(tx))
    assert len(got) >= 3


@pytest.mark.parametrize("url, kind, host, port", [
    ("tcp:127.0.0.1:5760", "tcp", "127.0.0.1", 5760),
    ("tcpin:0.0.0.0:5760", "tcpin", "0.0.0.0", 5760),
    ("udp:127.0.0.1:14550", "udpin", "127.0.0.1", 14550),
    ("udpin:127.0.0.1:14550", "udpin", "127.0.0.1", 14550),
    ("udpout:127.0.0.1:14551", "udpout", "127.0.0.1", 14551),
])
def test_parse_network_urls(url, kind, host, port):
    spec = parse_url(url)
    assert (spec.kind, spec.host, spec.port) == (kind, host, port)


def test_parse_serial_urls():
    assert parse_url("/dev/ttyUSB0,57600").device == "/dev/ttyUSB0"
    assert parse_url("/dev/ttyUSB0,57600").baud == 57600
    assert parse_url("serial:/dev/ttyACM0:115200").baud == 115200


@pytest.mark.parametrize("url", ["", "bogus", "ftp:1.2.3.4:5", "tcp:127.0.0.1", "tcp:127.0.0.1:x",
                                 "tcp:127.0.0.1:70000", "/dev/ttyS0,fast"])
def test_parse_bad_urls_raise_clear_errors(url):
    with pytest.raises(ValueError):
        parse_url(url)


async def _wait_for(pred, timeout_s=3.0):
    for _ in range(int(timeout_s / 0.01)):
        if pred():
            return True
        await asyncio.sleep(0.01)
    return pred()


async def test_tcp_server_and_client_exchange_and_reconnect():
    got_srv, got_cli = [], []
    srv = await open_endpoint("tcpin:127.0.0.1:0", lambda d, p: got_srv.append(d))
    port = srv.local_port
    cli = await open_endpoint(f"tcp:127.0.0.1:{port}", lambda d, p: got_cli.append(d))
    try:
        assert await _wait_for(lambda: srv.peer_count == 1 and cli.connected)
        cli.send(b"ping")
        srv.send(b"pong")
        assert await _wait_for(lambda: b"".join(got_srv) == b"ping" and b"".join(got_cli) == b"pong")
        # server goes away and comes back on the same port: the client reconnects by itself
        await srv.close()
        assert await _wait_for(lambda: not cli.connected)
        srv = await open_endpoint(f"tcpin:127.0.0.1:{port}", lambda d, p: got_srv.append(d))
        assert await _wait_for(lambda: srv.peer_count == 1 and cli.connected, timeout_s=8.0)
        cli.send(b"again")
        assert await _wait_for(lambda: b"again" in b"".join(got_srv))
    finally:
        await cli.close()
        await srv.close()


async def test_udpin_replies_to_peers_heard_and_udpout_receives():
    got_in, got_out = [], []
    uin = await open_endpoint("udpin:127.0.0.1:0", lambda d, p: got_in.append(d))
    uout = await open_endpoint(f"udpout:127.0.0.1:{uin.local_port}", lambda d, p: got_out.append(d))
    try:
        uin.send(b"nobody-yet")  # no peer heard: goes nowhere
        assert uin.peer_count == 0
        uout.send(b"hello")
        assert await _wait_for(lambda: got_in == [b"hello"])
        assert uin.peer_count == 1
        uin.send(b"reply")
        assert await _wait_for(lambda: got_out == [b"reply"])
    finally:
        await uin.close()
        await uout.close()


async def test_serial_endpoint_over_a_pty():
    master, slave = os.openpty()
    got = []
    ep = await open_endpoint(f"{os.ttyname(slave)},57600", lambda d, p: got.append(d))
    try:
        tx = MavCodec(1, 1)
        os.write(master, _heartbeat(tx))
        assert await _wait_for(lambda: len(b"".join(got)) >= 21)
        rx = MavCodec(2, 2)
        assert [m.get_type() for m in rx.feed(b"".join(got))] == ["HEARTBEAT"]
        ep.send(b"out-bytes")
        os.set_blocking(master, False)
        data = b""

        def _drain() -> bool:
            nonlocal data
            try:
                data += os.read(master, 64)
            except BlockingIOError:
                pass
            return data == b"out-bytes"

        assert await _wait_for(_drain)
        assert data == b"out-bytes"
    finally:
        await ep.close()
        os.close(master)
        os.close(slave)
