"""service.link against a tiny fake autopilot over loopback: heartbeat, streams, ACK/retry, reconnect."""

from __future__ import annotations

import asyncio
import math
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from service_fake_autopilot import AUTO, GUIDED, HOLD, FakeAutopilot  # noqa: E402

from protocols.mavlink import mav  # noqa: E402
from protocols.mavlink.codec import MavCodec  # noqa: E402
from service.config import MavlinkConfig  # noqa: E402
from service.link import AutopilotLink, statustext_chunks, velocity_ned  # noqa: E402


def cfg(url, **kw):
    base = dict(url=url, heartbeat_period_s=0.05, heartbeat_timeout_s=0.4, reopen_after_s=1.0,
                command_timeout_s=0.2, command_retries=2)
    base.update(kw)
    return MavlinkConfig(**base)


async def until(pred, timeout_s=3.0, step=0.01):
    for _ in range(int(timeout_s / step)):
        if pred():
            return True
        await asyncio.sleep(step)
    return pred()


@pytest.fixture
async def pair():
    ap = FakeAutopilot(sysid=7, compid=1)
    url = await ap.start()
    msgs = []
    events = []
    link = AutopilotLink(cfg(url), on_message=lambda m, w: msgs.append(m), on_event=events.append)
    await link.start()
    try:
        yield ap, link, msgs, events
    finally:
        await link.close()
        await ap.close()


async def test_learns_autopilot_and_requests_streams(pair):
    ap, link, msgs, events = pair
    assert await link.wait_connected(3.0)
    assert (link.target_system, link.target_component) == (7, 1)
    assert events[0] == "up"
    assert link.custom_mode == AUTO and link.armed
    # stream requests, incl. AIS_VESSEL which ArduPilot only sends when asked
    want = {mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 1e5, mav.MAVLINK_MSG_ID_ATTITUDE: 1e5,
            mav.MAVLINK_MSG_ID_VFR_HUD: 2.5e5, mav.MAVLINK_MSG_ID_SYSTEM_TIME: 5e5,
            mav.MAVLINK_MSG_ID_HEARTBEAT: 1e6, mav.MAVLINK_MSG_ID_AIS_VESSEL: 1e6}
    assert await until(lambda: all(k in ap.intervals_us for k in want))
    for k, us in want.items():
        assert ap.intervals_us[k] == pytest.approx(us)
    # the default streams the service never reads are stopped (MAVLink's interval -1)
    off = (mav.MAVLINK_MSG_ID_SYS_STATUS, mav.MAVLINK_MSG_ID_GPS_RAW_INT, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
           mav.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT)
    assert await until(lambda: all(k in ap.intervals_us for k in off))
    assert all(ap.intervals_us[k] == -1 for k in off)
    assert await until(lambda: link.wp_speed_mps == pytest.approx(2.5))
    assert await until(lambda: link.stats.stream_requests_ok >= 6)
    # our heartbeat: companion computer, sysid/compid 1/191
    assert await until(lambda: any(m.get_type() == "HEARTBEAT" for m in ap.received))
    hb = next(m for m in ap.received if m.get_type() == "HEARTBEAT")
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 191)
    assert hb.type == mav.MAV_TYPE_ONBOARD_CONTROLLER and hb.autopilot == mav.MAV_AUTOPILOT_INVALID
    # telemetry flows to on_message
    assert await until(lambda: any(m.get_type() == "GLOBAL_POSITION_INT" for m in msgs))


async def test_ignores_gcs_heartbeats_and_foreign_systems():
    ap = FakeAutopilot(sysid=3)
    url = await ap.start()
    link = AutopilotLink(cfg(url))
    await link.start()
    try:
        gcs = MavCodec(255, 190)
        ap.send_raw(gcs.encode(gcs.mav.heartbeat_encode(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)))
        assert await link.wait_connected(3.0)
        assert link.target_system == 3
        ap.send_raw(gcs.encode(gcs.mav.heartbeat_encode(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)))
        assert await until(lambda: link.stats.foreign_messages >= 1)
        assert link.target_system == 3
    finally:
        await link.close()
        await ap.close()


async def test_command_ack_retry_and_timeout(pair):
    ap, link, msgs, events = pair
    assert await link.wait_connected(3.0)
    # every stream request answered first (65 = RC_CHANNELS: not one of them)
    await until(lambda: link.stats.stream_requests_ok >= sum(r != 0 for r in link.cfg.stream_rates_hz.values()))
    ap.drop_acks[mav.MAV_CMD_SET_MESSAGE_INTERVAL] = 1
    n0 = link.stats.command_retries
    res = await link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, (65, 2e5))
    assert res == mav.MAV_RESULT_ACCEPTED
    assert link.stats.command_retries == n0 + 1
    conf = [c.confirmation for c in ap.commands if c.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL and c.param1 == 65]
    assert conf == [0, 1]
    ap.drop_acks[mav.MAV_CMD_SET_MESSAGE_INTERVAL] = 10
    assert await link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, (65, 2e5), retries=1) is None
    assert link.stats.command_timeouts >= 3
    # unsupported is an answer, not a timeout
    assert await link.command(mav.MAV_CMD_DO_REPOSITION, ()) == mav.MAV_RESULT_UNSUPPORTED


async def test_send_set_mode_wire_format_and_ack_reach_the_service(pair):
    """The path the service uses (app._execute: fire-and-forget SET_MODE; guidance reads the ACK and
    the heartbeat): COMMAND_LONG DO_SET_MODE with the custom-mode flag to the learnt autopilot, the
    retry counted in ``confirmation``; the COMMAND_ACK (accepted or denied) and the heartbeat that
    shows the new mode are handed to on_message."""
    ap, link, msgs, events = pair
    assert await link.wait_connected(3.0)
    n0 = link.stats.mode_requests
    link.send_set_mode(GUIDED)
    assert await until(lambda: ap.mode == GUIDED)
    c = [c for c in ap.commands if c.command == mav.MAV_CMD_DO_SET_MODE][-1]
    assert (c.param1, c.param2, c.confirmation) == (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED, 0)
    assert (c.target_system, c.target_component) == (7, 1)
    assert link.stats.mode_requests == n0 + 1

    def acks():
        return [(m.command, m.result) for m in msgs if m.get_type() == "COMMAND_ACK"]

    assert await until(lambda: (mav.MAV_CMD_DO_SET_MODE, mav.MAV_RESULT_ACCEPTED) in acks())
    assert await until(lambda: link.custom_mode == GUIDED and any(
        m.get_type() == "HEARTBEAT" and m.custom_mode == GUIDED for m in msgs))
    # a refused mode: the DENIED ACK reaches the service, the mode is unchanged; a retry says attempt 2
    ap.deny_modes = {HOLD}
    link.send_set_mode(HOLD, confirmation=1)
    assert await until(lambda: (mav.MAV_CMD_DO_SET_MODE, mav.MAV_RESULT_DENIED) in acks())
    c = [c for c in ap.commands if c.command == mav.MAV_CMD_DO_SET_MODE][-1]
    assert (c.param2, c.confirmation) == (HOLD, 1)
    assert ap.mode == GUIDED and link.custom_mode == GUIDED


async def test_setpoint_statustext_wire_format(pair):
    ap, link, msgs, events = pair
    assert await link.wait_connected(3.0)
    link.send_velocity_setpoint(math.radians(90.0), 4.0, time_boot_ms=12345)
    link.send_statustext("COLAV: give-way head-on MMSI 123, alter to 035°", mav.MAV_SEVERITY_WARNING)
    long = "COLAV: " + "x" * 70
    link.send_statustext(long)
    assert await until(lambda: len(ap.setpoints) == 1 and len(ap.statustexts) == 3)
    _, sp = ap.setpoints[0]
    assert sp.type_mask == 3527 and sp.coordinate_frame == mav.MAV_FRAME_GLOBAL_INT
    assert (sp.target_system, sp.target_component) == (7, 1)
    assert sp.vx == pytest.approx(0.0, abs=1e-6) and sp.vy == pytest.approx(4.0)
    assert sp.time_boot_ms == 12345
    assert ap.statustexts[0] == "COLAV: give-way head-on MMSI 123, alter to 035deg"
    chunks = [m for m in ap.received if m.get_type() == "STATUSTEXT"][1:]
    assert [c.chunk_seq for c in chunks] == [0, 1] and chunks[0].id == chunks[1].id != 0
    assert "".join(c.text for c in chunks) == long


def test_velocity_and_chunks():
    vx, vy = velocity_ned(math.radians(45), math.sqrt(2))
    assert (vx, vy) == (pytest.approx(1.0), pytest.approx(1.0))
    vx, vy = velocity_ned(math.radians(270), 3.0)
    assert (vx, vy) == (pytest.approx(0.0, abs=1e-9), pytest.approx(-3.0))
    assert statustext_chunks("a" * 101) == ["a" * 50, "a" * 50, "a"]
    assert all(len(c) <= 50 for c in statustext_chunks("é°" * 40))


async def test_bad_bytes_counted_never_crash(pair):
    ap, link, msgs, events = pair
    assert await link.wait_connected(3.0)
    ap.send_raw(b"\xfd\x09garbage\x00\xff" * 20 + bytes(range(256)))
    hb_before = link.stats.autopilot_heartbeats
    assert await until(lambda: link.stats.bad_bytes > 0)
    assert await until(lambda: link.stats.autopilot_heartbeats > hb_before + 2)
    assert link.alive


async def test_watchdog_lost_and_regained(pair):
    ap, link, msgs, events = pair
    assert await link.wait_connected(3.0)
    await until(lambda: link.stats.stream_requests_ok >= 6)
    n_req = len([c for c in ap.commands if c.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL])
    ap.silent = True
    assert await until(lambda: not link.alive, 3.0)
    assert events[-1] == "lost" and link.stats.link_lost == 1
    ap.silent = False
    assert await until(lambda: link.alive, 3.0)
    assert events[-1] == "up" and link.stats.link_up == 2
    # streams re-requested on reconnect
    assert await until(lambda: len([c for c in ap.commands
                                    if c.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL]) >= 2 * n_req)


async def test_tcp_reconnect_after_autopilot_restart():
    ap = FakeAutopilot(sysid=1)
    url = await ap.start()
    port = int(url.rsplit(":", 1)[1])
    link = AutopilotLink(cfg(url))
    await link.start()
    ap2 = None
    try:
        assert await link.wait_connected(3.0)
        await ap.close()
        assert await until(lambda: not link.alive, 3.0)
        # the autopilot comes back on the same port: the tcp client reconnects by itself
        ap2 = FakeAutopilot(sysid=1)
        from protocols.mavlink.endpoints import open_endpoint
        ap2._ep = await open_endpoint(f"tcpin:127.0.0.1:{port}", ap2._on_data)
        loop = asyncio.get_running_loop()
        ap2._tasks = [loop.create_task(ap2._hb_loop()), loop.create_task(ap2._sim_loop())]
        assert await until(lambda: link.alive, 6.0)
        assert await until(lambda: len(ap2.intervals_us) >= 6, 3.0)
    finally:
        await link.close()
        if ap2 is not None:
            await ap2.close()


async def test_udp_link():
    ap = FakeAutopilot(sysid=1)
    # the fake listens on udpin; the link sends to it with udpout and gets the replies
    url = await ap.start(kind="udpin")
    link = AutopilotLink(cfg(url))
    await link.start()
    try:
        assert await link.wait_connected(3.0)
        assert await until(lambda: mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT in ap.intervals_us)
    finally:
        await link.close()
        await ap.close()


async def test_pinned_target_system():
    ap = FakeAutopilot(sysid=9, vehicle_type=mav.MAV_TYPE_GROUND_ROVER)
    url = await ap.start()
    link = AutopilotLink(cfg(url, target_system=9, target_component=1))
    await link.start()
    try:
        assert await link.wait_connected(3.0)
        assert link.target_system == 9
    finally:
        await link.close()
        await ap.close()


async def test_reopens_port_when_nobody_answers():
    from protocols.zenoh_cfg import free_tcp_port

    port = free_tcp_port()
    link = AutopilotLink(cfg(f"udpout:127.0.0.1:{port}", reopen_after_s=0.3, heartbeat_timeout_s=0.2))
    await link.start()
    try:
        assert await until(lambda: link.stats.reopens >= 2, 3.0)
        assert not link.alive
        # and it still works after the reopens: an autopilot appearing on that port is found
        ap = FakeAutopilot(sysid=4)
        from protocols.mavlink.endpoints import open_endpoint
        ap._ep = await open_endpoint(f"udpin:127.0.0.1:{port}", ap._on_data)
        loop = asyncio.get_running_loop()
        ap._tasks = [loop.create_task(ap._hb_loop()), loop.create_task(ap._sim_loop())]
        try:
            assert await until(lambda: link.alive and link.target_system == 4, 3.0)
        finally:
            await ap.close()
    finally:
        await link.close()


async def test_guided_speed_limit_from_wp_speed_or_cruise_speed():
    ap = FakeAutopilot(sysid=1)
    ap.wp_speed = 0.0            # Rover: 0 = use CRUISE_SPEED
    url = await ap.start()
    link = AutopilotLink(cfg(url))
    await link.start()
    try:
        assert await until(lambda: link.guided_speed_limit_mps is not None, 3.0)
        assert link.wp_speed_mps == 0.0 and link.guided_speed_limit_mps == pytest.approx(4.0)
    finally:
        await link.close()
        await ap.close()


async def test_missing_serial_device_at_start_is_retried_not_fatal(tmp_path):
    """A serial autopilot link whose device is not there yet (USB not enumerated) does not stop the
    service: the link starts without an endpoint and the watchdog reopens it."""
    import asyncio as _asyncio

    from service.config import MavlinkConfig
    from service.link import AutopilotLink

    cfg = MavlinkConfig(url="/dev/ttyUSB-usv-colav-test-absent,57600", reopen_after_s=0.2,
                        heartbeat_timeout_s=0.2)
    link = AutopilotLink(cfg, on_message=lambda m, w: None, on_event=lambda e: None)
    await link.start()
    try:
        assert link.endpoint is None
        for _ in range(100):
            if link.stats.reopens >= 1:
                break
            await _asyncio.sleep(0.02)
        assert link.stats.reopens >= 1 and link.endpoint is None   # tried again, still absent
    finally:
        await link.close()
