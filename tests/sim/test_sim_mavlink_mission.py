"""Mission microservice over MAVLink: upload (INT and legacy), download, clear, set current,
timeouts/retries on simulated time, AUTO following the mission and AUTO -> GUIDED -> AUTO."""

from __future__ import annotations

import math

import pytest

from protocols.geo import deg_to_e7
from protocols.mavlink import mav
from sim.runner import start_plant

FRAME = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def _items(frame_of, pts):
    """(seq, x_e7, y_e7) of HOME + waypoints at local (n, e) points."""
    out = []
    for seq, (n, e) in enumerate(pts):
        lat, lon = frame_of.to_geodetic(n, e)
        out.append((seq, deg_to_e7(lat), deg_to_e7(lon)))
    return out


async def _upload(c, frame_of, pts, *, legacy: bool = False, mission_type: int = 0):
    """Run the upload handshake; returns the final MISSION_ACK (or None)."""
    items = _items(frame_of, pts)
    n0 = len(c.received)
    c.send(c.mav.mission_count_encode(1, 1, len(items), mission_type))
    served = set()
    for _ in range(4 * len(items) + 4):
        req_type = "MISSION_REQUEST" if legacy and served else "MISSION_REQUEST_INT"
        m = await c.wait_msg(req_type, since=n0, timeout_s=2.0)
        ack = next((a for a in c.received[n0:] if a.get_type() == "MISSION_ACK"), None)
        if ack is not None:
            return ack
        if m is None:
            return None
        n0 = c.received.index(m) + 1
        seq, x, y = items[m.seq]
        if legacy:
            c.send(c.mav.mission_item_encode(1, 1, seq, FRAME - 3 if FRAME >= 5 else FRAME,
                                             mav.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, x * 1e-7, y * 1e-7, 0.0))
        else:
            c.send(c.mav.mission_item_int_encode(1, 1, seq, FRAME, mav.MAV_CMD_NAV_WAYPOINT, 0, 1,
                                                 0, 0, 0, 0, x, y, 0.0))
        served.add(seq)
    return None


async def _download(c):
    n0 = len(c.received)
    c.send(c.mav.mission_request_list_encode(1, 1))
    cnt = await c.wait_msg("MISSION_COUNT", since=n0)
    assert cnt is not None
    items = []
    for seq in range(cnt.count):
        n = len(c.received)
        c.send(c.mav.mission_request_int_encode(1, 1, seq))
        it = await c.wait_msg("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s, since=n)
        assert it is not None
        items.append(it)
    c.send(c.mav.mission_ack_encode(1, 1, mav.MAV_MISSION_ACCEPTED))
    return items


async def test_upload_download_round_trip(plant, gcs):
    pts = [(0.0, 0.0), (100.0, 0.0), (100.0, 100.0), (0.0, 100.0)]
    ack = await _upload(gcs, plant.plant.frame, pts)
    assert ack is not None and ack.type == mav.MAV_MISSION_ACCEPTED
    m = plant.plant.autopilot.mission
    assert len(m) == 4
    assert (m[2].north_m, m[2].east_m) == (pytest.approx(100.0, abs=0.05), pytest.approx(100.0, abs=0.05))
    reqs = [r.seq for r in gcs.of_type("MISSION_REQUEST_INT")]
    assert reqs[:4] == [0, 1, 2, 3]
    items = await _download(gcs)
    want = _items(plant.plant.frame, pts)
    assert [(i.seq, i.x, i.y) for i in items] == want
    assert all(i.command == mav.MAV_CMD_NAV_WAYPOINT and i.frame == FRAME for i in items)


async def test_legacy_mission_item_upload_and_request(plant, gcs):
    pts = [(0.0, 0.0), (50.0, 25.0)]
    ack = await _upload(gcs, plant.plant.frame, pts, legacy=True)
    assert ack is not None and ack.type == mav.MAV_MISSION_ACCEPTED
    m = plant.plant.autopilot.mission
    # MISSION_ITEM carries lat/lon as float32 degrees: ~0.4 m resolution (why MISSION_ITEM_INT exists)
    assert m[1].north_m == pytest.approx(50.0, abs=1.0) and m[1].east_m == pytest.approx(25.0, abs=1.0)
    n = len(gcs.received)
    gcs.send(gcs.mav.mission_request_encode(1, 1, 1))
    it = await gcs.wait_msg("MISSION_ITEM", since=n)
    lat, lon = plant.plant.frame.to_geodetic(50.0, 25.0)
    assert it.x == pytest.approx(lat, abs=1e-5) and it.y == pytest.approx(lon, abs=1e-5)


async def test_other_mission_types_unsupported(plant, gcs):
    gcs.send(gcs.mav.mission_count_encode(1, 1, 3, mav.MAV_MISSION_TYPE_FENCE))
    ack = await gcs.wait_msg("MISSION_ACK")
    assert ack.type == mav.MAV_MISSION_UNSUPPORTED and ack.mission_type == mav.MAV_MISSION_TYPE_FENCE
    n = len(gcs.received)
    gcs.send(gcs.mav.mission_request_list_encode(1, 1, mav.MAV_MISSION_TYPE_RALLY))
    ack = await gcs.wait_msg("MISSION_ACK", since=n)
    assert ack.type == mav.MAV_MISSION_UNSUPPORTED
    assert len(plant.plant.autopilot.mission) == 3          # the scenario's mission is untouched


async def test_clear_all_then_download_has_home_only(plant, gcs):
    assert len(plant.plant.autopilot.mission) == 3
    gcs.send(gcs.mav.mission_clear_all_encode(1, 1))
    ack = await gcs.wait_msg("MISSION_ACK")
    assert ack.type == mav.MAV_MISSION_ACCEPTED
    assert len(plant.plant.autopilot.mission) == 0
    items = await _download(gcs)
    assert len(items) == 1 and items[0].seq == 0               # ArduPilot always reports HOME
    lat0, lon0 = plant.plant.frame.to_geodetic(0.0, 0.0)
    assert abs(items[0].x - deg_to_e7(lat0)) < 20 and abs(items[0].y - deg_to_e7(lon0)) < 20


async def test_set_current_message_and_command(plant, gcs):
    gcs.send(gcs.mav.mission_set_current_encode(1, 1, 2))
    mc = await gcs.wait_msg("MISSION_CURRENT", lambda m: m.seq == 2)
    assert mc is not None and plant.plant.autopilot.current_seq == 2
    assert mc.total == 2
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_DO_SET_MISSION_CURRENT, 1)
    assert (await gcs.ack(mav.MAV_CMD_DO_SET_MISSION_CURRENT, since=n)).result == mav.MAV_RESULT_ACCEPTED
    assert await gcs.wait_msg("MISSION_CURRENT", lambda m: m.seq == 1, since=n) is not None
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_DO_SET_MISSION_CURRENT, 17)   # beyond the mission
    assert (await gcs.ack(mav.MAV_CMD_DO_SET_MISSION_CURRENT, since=n)).result == mav.MAV_RESULT_FAILED
    assert plant.plant.autopilot.current_seq == 1


async def test_bad_items_are_rejected_with_the_right_ack(plant, gcs):
    gcs.send(gcs.mav.mission_count_encode(1, 1, 2))
    r = await gcs.wait_msg("MISSION_REQUEST_INT")
    assert r.seq == 0
    gcs.send(gcs.mav.mission_item_int_encode(1, 1, 0, FRAME, mav.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
                                             950000000, 0, 0.0))          # lat 95 deg
    ack = await gcs.wait_msg("MISSION_ACK")
    assert ack.type == mav.MAV_MISSION_INVALID_PARAM5_X
    assert len(plant.plant.autopilot.mission) == 3                        # old mission kept
    n = len(gcs.received)
    gcs.send(gcs.mav.mission_count_encode(1, 1, 2))
    await gcs.wait_msg("MISSION_REQUEST_INT", since=n)
    n = len(gcs.received)
    gcs.send(gcs.mav.mission_item_int_encode(1, 1, 0, mav.MAV_FRAME_LOCAL_NED, mav.MAV_CMD_NAV_WAYPOINT, 0, 1,
                                             0, 0, 0, 0, 10, 10, 0.0))
    ack = await gcs.wait_msg("MISSION_ACK", since=n)
    assert ack.type == mav.MAV_MISSION_UNSUPPORTED_FRAME
    n = len(gcs.received)
    gcs.send(gcs.mav.mission_request_int_encode(1, 1, 9))                 # download beyond the end
    ack = await gcs.wait_msg("MISSION_ACK", since=n)
    assert ack.type == mav.MAV_MISSION_INVALID_SEQUENCE


async def test_upload_retries_then_times_out_on_sim_time(plant, gcs):
    gcs.send(gcs.mav.mission_count_encode(1, 1, 3))
    first = await gcs.wait_msg("MISSION_REQUEST_INT")
    assert first.seq == 0
    t0 = plant.t_s
    ack = await gcs.wait_msg("MISSION_ACK", timeout_s=5.0)
    assert ack is not None and ack.type == mav.MAV_MISSION_OPERATION_CANCELLED
    elapsed = plant.t_s - t0
    assert 7.5 <= elapsed <= 10.0                                          # 8 s of simulated time
    retries = [r for r in gcs.of_type("MISSION_REQUEST_INT") if r.seq == 0]
    assert 6 <= len(retries) <= 10                                         # re-requested every ~1 s
    assert len(plant.plant.autopilot.mission) == 3                        # nothing half-uploaded


async def test_auto_follows_uploaded_mission_and_resumes_after_guided(mk_scenario, connect):
    async with start_plant(mk_scenario(waypoints=[]), speedup=50) as h:
        c = await connect(h.client_urls[0])
        pts = [(0.0, 0.0), (120.0, 0.0), (120.0, 120.0), (240.0, 120.0)]
        ack = await _upload(c, h.plant.frame, pts)
        assert ack.type == mav.MAV_MISSION_ACCEPTED
        at_reach: dict[int, tuple[float, float]] = {}   # where the boat was when the autopilot moved on

        def on_step(r) -> None:
            seq = r.plant.autopilot.current_seq
            if seq not in at_reach:
                at_reach[seq] = (r.plant.own.north_m, r.plant.own.east_m)

        h.add_step_hook(on_step)
        c.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        await c.ack(mav.MAV_CMD_COMPONENT_ARM_DISARM)
        c.command_long(mav.MAV_CMD_DO_SET_MODE, 1, 10)
        assert (await c.ack(mav.MAV_CMD_DO_SET_MODE)).result == mav.MAV_RESULT_ACCEPTED
        reached = await c.wait_msg("MISSION_ITEM_REACHED", lambda m: m.seq == 1, timeout_s=10.0)
        assert reached is not None
        # (the position when item 2 became current, not after the message's trip: at 50x under load
        # the boat had sailed on 16 m by the time the test looked)
        north, east = at_reach[2]
        assert math.hypot(north - 120.0, east) < 15.0
        assert h.plant.autopilot.current_seq == 2
        nco = await c.wait_msg("NAV_CONTROLLER_OUTPUT", since=len(c.received))
        assert nco is not None and nco.wp_dist > 0
        # AUTO -> GUIDED -> AUTO resumes at the current item (2), not at 1
        c.command_long(mav.MAV_CMD_DO_SET_MODE, 1, 15)
        await c.ack(mav.MAV_CMD_DO_SET_MODE, since=len(c.received) - 1)
        assert await h.wait_sim_time(h.t_s + 5.0, timeout_s=3.0)
        assert h.plant.autopilot.mode == "GUIDED"
        n = len(c.received)
        c.command_long(mav.MAV_CMD_DO_SET_MODE, 1, 10)
        assert (await c.ack(mav.MAV_CMD_DO_SET_MODE, since=n)).result == mav.MAV_RESULT_ACCEPTED
        mc = await c.wait_msg("MISSION_CURRENT", since=n)
        assert mc.seq == 2
        last = await c.wait_msg("MISSION_ITEM_REACHED", lambda m: m.seq == 3, since=n, timeout_s=15.0)
        assert last is not None
        assert h.plant.autopilot.mode == "AUTO"                          # Rover stays in AUTO and holds
        assert await h.wait_for(lambda: h.plant.own.sog_mps < 0.5, sim_timeout_s=60, wall_timeout_s=8)
        done = await c.wait_msg("MISSION_CURRENT", lambda m: m.mission_state == mav.MISSION_STATE_COMPLETE,
                                since=n, timeout_s=5.0)
        assert done is not None


async def test_second_uploader_is_denied_while_an_upload_runs(plant, connect):
    a = await connect(plant.client_urls[0], system_id=250, component_id=190)
    b = await connect(plant.client_urls[0], system_id=251, component_id=190)
    a.send(a.mav.mission_count_encode(1, 1, 2))
    assert (await a.wait_msg("MISSION_REQUEST_INT", lambda m: m.target_system == 250)) is not None
    n = len(b.received)
    b.send(b.mav.mission_count_encode(1, 1, 3))
    ack = await b.wait_msg("MISSION_ACK", lambda m: m.target_system == 251, since=n)
    assert ack is not None and ack.type == mav.MAV_MISSION_DENIED
    lat, lon = plant.plant.frame.to_geodetic(0.0, 0.0)
    for seq in range(2):
        a.send(a.mav.mission_item_int_encode(1, 1, seq, FRAME, mav.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
                                             deg_to_e7(lat), deg_to_e7(lon), 0.0))
        await a.wait_msg("HEARTBEAT", since=len(a.received), timeout_s=1.0)
    ack = await a.wait_msg("MISSION_ACK", lambda m: m.target_system == 250)
    assert ack is not None and ack.type == mav.MAV_MISSION_ACCEPTED
    assert len(plant.plant.autopilot.mission) == 2


async def test_mission_start_and_return_to_launch_commands(mk_scenario, connect):
    async with start_plant(mk_scenario(armed=True), speedup=50) as h:
        c = await connect(h.client_urls[0])
        c.command_long(mav.MAV_CMD_MISSION_START)
        assert (await c.ack(mav.MAV_CMD_MISSION_START)).result == mav.MAV_RESULT_ACCEPTED
        assert h.plant.autopilot.mode == "AUTO"
        assert await h.wait_for(lambda: h.plant.own.north_m > 60.0, sim_timeout_s=60, wall_timeout_s=8)
        n = len(c.received)
        c.command_long(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        assert (await c.ack(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, since=n)).result == mav.MAV_RESULT_ACCEPTED
        assert h.plant.autopilot.mode == "RTL"
        hb = await c.wait_msg("HEARTBEAT", lambda m: m.custom_mode == 11, since=n)
        assert hb is not None
        assert await h.wait_for(lambda: math.hypot(h.plant.own.north_m, h.plant.own.east_m) < 10.0,
                                sim_timeout_s=120, wall_timeout_s=10)
        ptg = await c.wait_msg("POSITION_TARGET_GLOBAL_INT", since=len(c.received))
        lat0, lon0 = h.plant.frame.to_geodetic(0.0, 0.0)
        assert abs(ptg.lat_int - deg_to_e7(lat0)) < 50 and abs(ptg.lon_int - deg_to_e7(lon0)) < 50
