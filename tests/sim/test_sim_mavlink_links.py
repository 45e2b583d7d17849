"""Links and traffic: several endpoints at once, garbage resistance (fuzz-ish bytes, CRC errors,
unknown ids, out-of-range fields), AIS_VESSEL only at the requested interval, NMEA !AIVDM over UDP,
and the ``usv-colav-sim`` CLI."""

from __future__ import annotations

import asyncio
import json
import random
import struct

import pyais
import pytest

from protocols.mavlink import mav
from protocols.mavlink.codec import MavCodec
from sim.cli import main as cli_main
from sim.runner import parse_speedup, start_plant


async def test_several_endpoints_all_get_telemetry_and_replies(plant, connect):
    tcp1 = await connect(plant.client_urls[0])
    tcp2 = await connect(plant.client_urls[0], system_id=254, component_id=191)
    udp = await connect(plant.client_urls[1], system_id=253, component_id=192)
    for c in (tcp1, tcp2, udp):
        assert await c.wait_msg("HEARTBEAT", timeout_s=3.0) is not None
    n = [len(c.received) for c in (tcp1, tcp2, udp)]
    udp.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)          # a command over UDP ...
    ack = await udp.ack(mav.MAV_CMD_COMPONENT_ARM_DISARM, since=n[2])   # ... is acked on its link
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    assert (ack.target_system, ack.target_component) == (253, 192)
    for c, since in zip((tcp1, tcp2), n):     # the TCP link sees the armed HEARTBEAT, not the ACK
        hb = await c.wait_msg("HEARTBEAT", lambda m: m.get_srcComponent() == 1
                              and m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED, since=since)
        assert hb is not None
        assert not [m for m in c.received[since:] if m.get_type() == "COMMAND_ACK"]
    assert plant.vehicle.codec_stats["peers"] >= 3


async def test_garbage_never_stops_the_plant(plant, gcs):
    rng = random.Random(7)
    enc = MavCodec(255, 190)
    good_hb = enc.encode(enc.mav.heartbeat_encode(mav.MAV_TYPE_GCS, 0, 0, 0, 0))
    bad_crc = bytearray(enc.encode(enc.mav.heartbeat_encode(mav.MAV_TYPE_GCS, 0, 0, 0, 0)))
    bad_crc[-2] ^= 0x5A
    unknown = bytes([0xFD, 1, 0, 0, 0, 255, 190, 0xFF, 0xFF, 0xFF, 0x42, 0x00, 0x00])
    t0 = plant.t_s
    for i in range(200):
        blob = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 300)))
        if i % 10 == 0:
            blob += bytes(bad_crc) + unknown
        if i % 25 == 0:   # random frames with MAVLink 2 magic and random payloads
            blob += bytes([0xFD, rng.randint(0, 255), 0, 0, rng.randint(0, 255), 255, 190]) + \
                bytes(rng.getrandbits(8) for _ in range(rng.randint(3, 280)))
        gcs.send_raw(blob)
        if i % 50 == 0:
            await asyncio.sleep(0)
    gcs.send_raw(good_hb)
    # out-of-range fields in well-formed messages
    gcs.send(gcs.mav.command_long_encode(1, 1, mav.MAV_CMD_DO_SET_MODE, 0, float("nan"), float("inf"), 0, 0, 0, 0, 0))
    gcs.send(gcs.mav.command_long_encode(1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0, float("nan"), 1e30, 0, 0, 0, 0, 0))
    gcs.send(gcs.mav.command_long_encode(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, -5e9, 0, 0, 0, 0, 0, 0))
    gcs.send(gcs.mav.command_long_encode(1, 1, mav.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 0, 123.0, 500.0, 0))
    gcs.send(gcs.mav.set_mode_encode(1, 255, 4294967295))
    gcs.send(gcs.mav.mission_count_encode(1, 1, 65535, 7))
    gcs.send(gcs.mav.mission_item_int_encode(1, 1, 9, 200, 65535, 3, 9, float("nan"), 0, 0, 0,
                                             2**31 - 1, -2**31, float("nan")))
    gcs.send(gcs.mav.param_set_encode(1, 1, b"\xff\xfe\x00", float("inf"), 99))
    gcs.send(gcs.mav.request_data_stream_encode(1, 1, 250, 65535, 9))
    gcs.send(gcs.mav.set_attitude_target_encode(0, 1, 1, 0, [float("nan")] * 4, 0, 0, 0, float("nan")))
    # a raw frame of a known id with a truncated payload (MAVLink 2 zero-trimming makes it valid)
    hdr = struct.pack("<BBBBBBBHB", 0xFD, 2, 0, 0, 0, 255, 190, mav.MAVLINK_MSG_ID_COMMAND_LONG & 0xFFFF, 0)
    gcs.send_raw(hdr + b"\x01\x02" + b"\x00\x00")
    # the plant keeps running and keeps answering
    assert await plant.wait_sim_time(t0 + 5.0, timeout_s=5.0)
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    ack = await gcs.ack(mav.MAV_CMD_REQUEST_MESSAGE, since=n)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    cs = plant.vehicle.codec_stats
    assert cs["bad_data"] > 10 and cs["crc_errors"] >= 1
    assert plant.vehicle.stats.handler_errors == 0
    assert plant.plant.autopilot.mode == "HOLD" and not plant.done.is_set()
    assert sum(plant.vehicle.stats.rejected.values()) >= 3


def _udp_listener():
    received: list[bytes] = []

    class P(asyncio.DatagramProtocol):
        def datagram_received(self, data, addr):
            received.append(data)

    return P, received


async def test_ais_vessel_off_until_requested_and_nmea_over_udp(mk_scenario, mk_target, connect):
    loop = asyncio.get_running_loop()
    proto, dgrams = _udp_listener()
    tr, _ = await loop.create_datagram_endpoint(proto, local_addr=("127.0.0.1", 0))
    port = tr.get_extra_info("sockname")[1]
    try:
        sc = mk_scenario(targets=[mk_target(mmsi=412000001, speed_mps=8.0),
                                  mk_target(name="BRAVO", mmsi=412000002, north_m=-500.0, course_deg=0.0,
                                            speed_mps=3.0, ais_class="B")])
        async with start_plant(sc, speedup=40, ais_udp=("127.0.0.1", port)) as h:
            c = await connect(h.client_urls[0])
            assert await h.wait_sim_time(40.0, timeout_s=5.0)
            assert c.of_type("AIS_VESSEL") == []                         # off by default (SR_ADSB 0)
            n = len(c.received)
            c.command_long(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_AIS_VESSEL, 500_000)
            assert (await c.ack(mav.MAV_CMD_SET_MESSAGE_INTERVAL, since=n)).result == mav.MAV_RESULT_ACCEPTED
            av = await c.wait_msg("AIS_VESSEL", lambda m: m.MMSI == 412000001, since=n, timeout_s=5.0)
            assert av is not None
            tgt = next(t for t in h.plant.targets if t.mmsi == 412000001)
            lat, lon = h.plant.frame.to_geodetic(tgt.north_m, tgt.east_m)
            assert abs(av.lat * 1e-7 - lat) < 0.001 and abs(av.lon * 1e-7 - lon) < 0.001
            assert av.COG == pytest.approx(18000, abs=50) and av.velocity == pytest.approx(800, abs=5)
            assert av.flags & mav.AIS_FLAGS_VALID_VELOCITY
            n = len(c.received)
            c.command_long(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_AIS_VESSEL, -1)
            await c.ack(mav.MAV_CMD_SET_MESSAGE_INTERVAL, since=n)
            k = len(c.received)
            assert await h.wait_sim_time(h.t_s + 30.0, timeout_s=5.0)
            assert [m for m in c.received[k:] if m.get_type() == "AIS_VESSEL"] == []
        # NMEA over UDP: datagrams of \r\n-terminated !AIVDM lines that decode to the targets
        assert dgrams
        lines = [ln for d in dgrams for ln in d.decode("ascii").split("\r\n") if ln]
        assert all(d.endswith(b"\r\n") for d in dgrams)
        assert all(ln.startswith("!AIVDM") for ln in lines)
        mmsis = set()
        types = set()
        for ln in lines:
            if ln.split(",")[1] != "1":
                continue        # multi-part (type 5): covered by the encoder's own tests
            msg = pyais.decode(ln.encode()).asdict()
            mmsis.add(msg["mmsi"])
            types.add(msg["msg_type"])
        assert {412000001, 412000002} <= mmsis
        assert 1 in types and 18 in types
    finally:
        tr.close()


async def test_ais_vessel_always_flag(mk_scenario, mk_target, connect):
    sc = mk_scenario(targets=[mk_target(mmsi=412000009)])
    async with start_plant(sc, speedup=40, ais_vessel_always=True) as h:
        c = await connect(h.client_urls[0])
        av = await c.wait_msg("AIS_VESSEL", lambda m: m.MMSI == 412000009, timeout_s=5.0)
        assert av is not None and av.name.startswith("TGT1")


def test_parse_speedup():
    assert parse_speedup("max") is None and parse_speedup(None) is None
    assert parse_speedup("20") == 20.0 and parse_speedup(1) == 1.0
    with pytest.raises(ValueError):
        parse_speedup("-3")


SCENARIO_TOML = """
[scenario]
name = "cli-test"
duration_s = 20.0
safety_radius_m = 50.0
origin_lat_deg = 38.9
origin_lon_deg = 121.6

[own_ship]
north_m = 0.0
east_m = 0.0
course_deg = 0.0
speed_mps = 3.0
armed = true
mode = "AUTO"
waypoints = [{ north_m = 300.0, east_m = 0.0 }]

[[targets]]
name = "CLI TARGET"
mmsi = 412000077
north_m = 400.0
east_m = 0.0
course_deg = 180.0
speed_mps = 4.0
"""


def test_cli_runs_a_scenario_to_the_end_and_writes_the_summary(tmp_path):
    sc = tmp_path / "cli.toml"
    sc.write_text(SCENARIO_TOML)
    summary = tmp_path / "out" / "summary.json"
    log = tmp_path / "out" / "log.jsonl"
    rc = cli_main(["--scenario", str(sc), "--speedup", "max", "--mavlink", "tcpin:127.0.0.1:0",
                   "--mavlink", "udpin:127.0.0.1:0", "--summary", str(summary), "--log", str(log),
                   "--sysid", "7", "--compid", "1"])
    assert rc == 0
    data = json.loads(summary.read_text())
    assert data["runner"]["sim_s"] == pytest.approx(20.0, abs=0.06)
    assert data["runner"]["mavlink_out"] > 100
    assert data["scenario"] == "cli-test" and data["duration_s"] == pytest.approx(20.0, abs=0.06)
    (tgt,) = data["targets"]
    assert tgt["mmsi"] == 412000077 and tgt["min_separation_m"] < 400.0
    lines = [json.loads(ln) for ln in log.read_text().splitlines()]
    assert len(lines) >= 20                                   # 2 Hz default record rate, 20 s
    assert lines[0]["t_s"] == 0.0 and lines[-1]["t_s"] >= 19.0
    assert lines[-1]["own"]["north_m"] > 30.0                 # AUTO towards the waypoint


def test_cli_rejects_bad_arguments(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario]\nname = 'x'\n")
    assert cli_main(["--scenario", str(bad)]) == 2
    assert "error" in capsys.readouterr().err
    good = tmp_path / "good.toml"
    good.write_text(SCENARIO_TOML)
    assert cli_main(["--scenario", str(good), "--speedup", "fast-ish"]) == 2
    assert cli_main(["--scenario", str(good), "--mavlink", "carrier-pigeon:1"]) == 2
    assert cli_main(["--scenario", str(good), "--sysid", "0"]) == 2
    assert cli_main(["--scenario", str(good), "--signing-key", str(tmp_path / "no-such.key")]) == 2
    assert "signing key file" in capsys.readouterr().err


def test_cli_runs_with_a_signing_key(tmp_path):
    """``--signing-key FILE`` is accepted and the run completes (what a signed plant sends and refuses:
    tests/sim/test_sim_mavlink_signing.py, tests/e2e/test_e2e_signing.py)."""
    sc = tmp_path / "cli.toml"
    sc.write_text(SCENARIO_TOML)
    key = tmp_path / "k"
    key.write_text("plant-passphrase\n")
    summary = tmp_path / "summary.json"
    rc = cli_main(["--scenario", str(sc), "--speedup", "max", "--mavlink", "tcpin:127.0.0.1:0",
                   "--summary", str(summary), "--signing-key", str(key), "--duration", "2"])
    assert rc == 0 and json.loads(summary.read_text())["runner"]["sim_s"] == pytest.approx(2.0, abs=0.06)


async def test_paced_speedup_never_runs_ahead_of_the_requested_factor(mk_scenario):
    loop = asyncio.get_running_loop()
    async with start_plant(mk_scenario(), speedup=10) as h:
        t0_wall, t0_sim = loop.time(), h.t_s
        await asyncio.sleep(0.3)
        ran = h.t_s - t0_sim
        wall = loop.time() - t0_wall
        assert ran <= 10.0 * wall + 0.2          # pacing: never ahead of 10x wall time (+ one batch)
        assert h.stats.steps > 0


async def test_scenario_end_stops_the_run_and_reports(mk_scenario, mk_target):
    async with start_plant(mk_scenario(duration_s=5.0, targets=[mk_target()]), speedup=None) as h:
        assert await asyncio.wait_for(h.done.wait(), 10.0)
        assert h.t_s == pytest.approx(5.0, abs=0.051)
        s = h.summary
        assert s["duration_s"] == pytest.approx(5.0, abs=0.051)
        assert s["targets"][0]["mmsi"] == 412000001 and s["collisions"] == 0
        assert s["runner"]["speedup"] == "max"


async def test_a_plant_crash_is_not_swallowed(mk_scenario):
    class Boom(Exception):
        pass

    with pytest.raises(RuntimeError) as ei:
        async with start_plant(mk_scenario(), speedup=50) as h:
            def explode(_r):
                raise Boom("step hook failed")
            h.add_step_hook(explode)
            await asyncio.wait_for(h.done.wait(), 5.0)
    assert isinstance(ei.value.__cause__, Boom)


async def test_udpout_and_tcp_client_endpoints(mk_scenario):
    from protocols.mavlink.endpoints import open_endpoint

    got: dict[str, list] = {"udp": [], "tcp": []}
    rx = {"udp": MavCodec(255, 1), "tcp": MavCodec(255, 2)}
    udp_srv = await open_endpoint("udpin:127.0.0.1:0", lambda d, p: got["udp"].extend(rx["udp"].feed(d)))
    tcp_srv = await open_endpoint("tcpin:127.0.0.1:0", lambda d, p: got["tcp"].extend(rx["tcp"].feed(d)))
    try:
        urls = [f"udpout:127.0.0.1:{udp_srv.local_port}", f"tcp:127.0.0.1:{tcp_srv.local_port}"]
        async with start_plant(mk_scenario(), speedup=20, mavlink=urls) as h:
            assert h.client_urls == [f"udpin:127.0.0.1:{udp_srv.local_port}",
                                     f"tcpin:127.0.0.1:{tcp_srv.local_port}"]
            ok = await h.wait_for(lambda: any(m.get_type() == "HEARTBEAT" for m in got["udp"])
                                  and any(m.get_type() == "HEARTBEAT" for m in got["tcp"]),
                                  sim_timeout_s=30, wall_timeout_s=5)
            assert ok
            # a command over the (plant-initiated) TCP link is acked on that link only
            tx = MavCodec(255, 2)
            tcp_srv.send(tx.encode(tx.mav.command_long_encode(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                              1, 0, 0, 0, 0, 0, 0)))
            ok = await h.wait_for(lambda: any(m.get_type() == "COMMAND_ACK" for m in got["tcp"]),
                                  sim_timeout_s=30, wall_timeout_s=5)
            assert ok and h.plant.autopilot.armed
    finally:
        await udp_srv.close()
        await tcp_srv.close()


async def test_waits_return_promptly_once_the_run_is_over(mk_scenario):
    loop = asyncio.get_running_loop()
    async with start_plant(mk_scenario(duration_s=2.0), speedup=None) as h:
        assert await asyncio.wait_for(h.done.wait(), 5.0)
        t0 = loop.time()
        assert await h.wait_sim_time(100.0, timeout_s=5.0) is False
        assert await h.wait_for(lambda: False, sim_timeout_s=100, wall_timeout_s=5.0) is False
        assert loop.time() - t0 < 1.0


async def test_wait_for_client_holds_the_clock_until_a_peer_connects(mk_scenario):
    """--wait-for-client: like ArduPilot SITL's "Waiting for connection", sim time does not advance
    until a MAVLink peer is connected."""
    from protocols.mavlink.endpoints import open_endpoint

    sc = mk_scenario(mode="HOLD")
    async with start_plant(sc, speedup=50.0, wait_for_client_s=10.0) as h:
        await asyncio.sleep(0.3)
        assert h.t_s == 0.0
        ep = await open_endpoint(h.client_urls[0], lambda d, p: None)
        try:
            assert await h.wait_sim_time(2.0, timeout_s=5.0)
        finally:
            await ep.close()
