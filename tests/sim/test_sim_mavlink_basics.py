"""SITL plant over MAVLink (raw pymavlink codec over loopback sockets): heartbeat, telemetry,
commands, modes, arming, parameters, message intervals.  The plant runs sped up; every wait is
bounded."""

from __future__ import annotations

import math

import pytest

from protocols.mavlink import mav
from sim.runner import start_plant

HB_ARMED = mav.MAV_MODE_FLAG_SAFETY_ARMED
HB_CUSTOM = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
HB_GUIDED = mav.MAV_MODE_FLAG_GUIDED_ENABLED
HB_MANUAL = mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED


async def test_heartbeat_is_an_ardupilot_rover_boat(plant, gcs):
    hb = await gcs.wait_msg("HEARTBEAT")
    assert hb is not None
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.type == mav.MAV_TYPE_SURFACE_BOAT
    assert hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.custom_mode == 4                       # HOLD
    assert hb.base_mode == HB_CUSTOM                 # disarmed, HOLD: no GUIDED / MANUAL flags
    assert hb.system_status == mav.MAV_STATE_STANDBY
    assert hb.mavlink_version == 3


async def test_heartbeat_rate_and_time_boot_follow_sim_time(plant, gcs):
    await gcs.wait_msg("HEARTBEAT")
    t0 = plant.t_s
    gcs.clear()
    assert await plant.wait_sim_time(t0 + 10.0, timeout_s=5.0)
    n_hb = len(gcs.of_type("HEARTBEAT"))
    n_pos = len(gcs.of_type("GLOBAL_POSITION_INT"))
    n_att = len(gcs.of_type("ATTITUDE"))
    n_time = len(gcs.of_type("SYSTEM_TIME"))
    assert 9 <= n_hb <= 11                 # 1 Hz on simulated time
    assert 45 <= n_pos <= 55               # POSITION 5 Hz
    assert 90 <= n_att <= 110              # EXTRA1 10 Hz
    assert 9 <= n_time <= 11               # EXTRA3 1 Hz
    gp = gcs.of_type("GLOBAL_POSITION_INT")[-1]
    assert abs(gp.time_boot_ms / 1000.0 - plant.t_s) < 1.0


async def test_position_heading_and_velocity_fields_match_ground_truth(mk_scenario, connect):
    sc = mk_scenario(mode="HOLD", armed=False, course_deg=60.0, speed_mps=4.0)
    async with start_plant(sc, speedup=20) as h:
        c = await connect(h.client_urls[0])
        gp = await c.wait_msg("GLOBAL_POSITION_INT", lambda m: m.time_boot_ms > 500)
        hud = await c.wait_msg("VFR_HUD")
        assert gp is not None and hud is not None
        own = h.plant.own
        lat, lon = h.plant.frame.to_geodetic(own.north_m, own.east_m)
        assert abs(gp.lat * 1e-7 - lat) < 2e-5 and abs(gp.lon * 1e-7 - lon) < 2e-5
        assert abs(gp.hdg / 100.0 - math.degrees(own.heading_rad) % 360) < 3.0
        assert abs(hud.heading - 60) <= 3
        # NED velocity in cm/s: course ~060 -> both components positive, |v| ~ sog
        speed_cms = math.hypot(gp.vx, gp.vy)
        assert gp.vx > 0 and gp.vy > 0
        assert abs(math.degrees(math.atan2(gp.vy, gp.vx)) - 60.0) < 5.0
        assert 100 < speed_cms < 450
        assert abs(hud.groundspeed - speed_cms / 100.0) < 0.5
        att = await c.wait_msg("ATTITUDE")
        assert abs(math.degrees(att.yaw) - 60.0) < 3.0      # ATTITUDE.yaw in -pi..pi, NED
        # disarmed: no thrust -> throttle 0 %
        hud2 = await c.wait_msg("VFR_HUD", since=len(c.received))
        assert hud2.throttle == 0


async def test_arm_disarm_force_and_bad_param(plant, gcs):
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ack = await gcs.ack(mav.MAV_CMD_COMPONENT_ARM_DISARM)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    assert ack.target_system == 255 and ack.target_component == 190
    assert plant.plant.autopilot.armed
    hb = await gcs.wait_msg("HEARTBEAT", lambda m: m.base_mode & HB_ARMED)
    assert hb is not None
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)      # forced disarm
    ack = await gcs.ack(mav.MAV_CMD_COMPONENT_ARM_DISARM, since=n)
    assert ack.result == mav.MAV_RESULT_ACCEPTED and not plant.plant.autopilot.armed
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 7)             # neither 0 nor 1
    ack = await gcs.ack(mav.MAV_CMD_COMPONENT_ARM_DISARM, since=n)
    assert ack.result == mav.MAV_RESULT_UNSUPPORTED
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, float("nan"))
    ack = await gcs.ack(mav.MAV_CMD_COMPONENT_ARM_DISARM, since=n)
    assert ack.result == mav.MAV_RESULT_DENIED and not plant.plant.autopilot.armed


async def test_commands_for_another_system_are_ignored(plant, gcs):
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, target_system=42)
    assert await gcs.ack(mav.MAV_CMD_COMPONENT_ARM_DISARM, timeout_s=0.6) is None
    assert not plant.plant.autopilot.armed
    assert plant.vehicle.stats.other_target >= 1
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, target_system=0)   # broadcast is ours
    ack = await gcs.ack(mav.MAV_CMD_COMPONENT_ARM_DISARM)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED


@pytest.mark.parametrize("mode,number,flags", [
    ("GUIDED", 15, HB_CUSTOM | HB_GUIDED),
    ("LOITER", 5, HB_CUSTOM | HB_GUIDED),
    ("RTL", 11, HB_CUSTOM | HB_GUIDED),
    ("MANUAL", 0, HB_CUSTOM | HB_MANUAL),
    ("AUTO", 10, HB_CUSTOM | HB_GUIDED),
])
async def test_do_set_mode_and_heartbeat_flags(plant, gcs, mode, number, flags):
    gcs.command_long(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number)
    ack = await gcs.ack(mav.MAV_CMD_DO_SET_MODE)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    assert plant.plant.autopilot.mode == mode
    hb = await gcs.wait_msg("HEARTBEAT", lambda m: m.custom_mode == number)
    assert hb.base_mode == flags
    assert hb.system_status == mav.MAV_STATE_ACTIVE
    # pymavlink's own Rover mode table (what MAVProxy shows) names it the same way
    from pymavlink.mavutil import mode_string_v10

    assert mode_string_v10(hb) == mode


async def test_mode_errors_and_set_mode_message(plant, gcs):
    gcs.command_long(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 99)
    assert (await gcs.ack(mav.MAV_CMD_DO_SET_MODE)).result == mav.MAV_RESULT_FAILED
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_DO_SET_MODE, 0, 15)               # no CUSTOM_MODE flag
    assert (await gcs.ack(mav.MAV_CMD_DO_SET_MODE, since=n)).result == mav.MAV_RESULT_DENIED
    assert plant.plant.autopilot.mode == "HOLD"
    n = len(gcs.received)
    gcs.send(gcs.mav.set_mode_encode(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 15))
    ack = await gcs.wait_msg("COMMAND_ACK", lambda m: m.command == mav.MAVLINK_MSG_ID_SET_MODE, since=n)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED     # ArduPilot acks "command 11"
    assert plant.plant.autopilot.mode == "GUIDED"
    n = len(gcs.received)
    gcs.send(gcs.mav.set_mode_encode(9, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4))   # other system
    assert await gcs.wait_msg("COMMAND_ACK", lambda m: m.command == 11, since=n, timeout_s=0.5) is None
    assert plant.plant.autopilot.mode == "GUIDED"


async def test_auto_without_mission_fails(mk_scenario, connect):
    async with start_plant(mk_scenario(waypoints=[]), speedup=20) as h:
        c = await connect(h.client_urls[0])
        c.command_long(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10)
        assert (await c.ack(mav.MAV_CMD_DO_SET_MODE)).result == mav.MAV_RESULT_FAILED
        assert h.plant.autopilot.mode == "HOLD"


async def test_unknown_commands_are_unsupported(plant, gcs):
    gcs.command_long(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10)
    assert (await gcs.ack(mav.MAV_CMD_NAV_TAKEOFF)).result == mav.MAV_RESULT_UNSUPPORTED
    gcs.command_int(mav.MAV_CMD_DO_SET_ROI_LOCATION, x=1, y=2)
    assert (await gcs.ack(mav.MAV_CMD_DO_SET_ROI_LOCATION)).result == mav.MAV_RESULT_UNSUPPORTED
    gcs.command_long(54321)     # not a MAV_CMD at all
    assert (await gcs.ack(54321)).result == mav.MAV_RESULT_UNSUPPORTED


async def test_request_message_autopilot_version_and_home(plant, gcs):
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert (await gcs.ack(mav.MAV_CMD_REQUEST_MESSAGE)).result == mav.MAV_RESULT_ACCEPTED
    av = await gcs.wait_msg("AUTOPILOT_VERSION")
    assert av is not None
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert (av.flight_sw_version >> 24) == 4
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)
    assert (await gcs.ack(mav.MAV_CMD_REQUEST_MESSAGE, since=n)).result == mav.MAV_RESULT_ACCEPTED
    home = await gcs.wait_msg("HOME_POSITION", since=n)
    lat0, lon0 = plant.plant.frame.to_geodetic(0.0, 0.0)
    assert abs(home.latitude * 1e-7 - lat0) < 1e-6 and abs(home.longitude * 1e-7 - lon0) < 1e-6
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    assert (await gcs.ack(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, since=n)).result == mav.MAV_RESULT_ACCEPTED
    assert await gcs.wait_msg("AUTOPILOT_VERSION", since=n) is not None
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, 12345)
    assert (await gcs.ack(mav.MAV_CMD_REQUEST_MESSAGE, since=n)).result == mav.MAV_RESULT_FAILED


async def test_arming_is_announced_by_statustext(plant, connect):
    c = await connect(plant.client_urls[0])
    c.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    st = await c.wait_msg("STATUSTEXT", lambda m: "Arming" in m.text)
    assert st is not None and st.severity == mav.MAV_SEVERITY_INFO


async def test_params_list_read_set(plant, gcs):
    gcs.send(gcs.mav.param_request_list_encode(1, 1))
    first = await gcs.wait_msg("PARAM_VALUE")
    assert first is not None
    count = first.param_count
    assert count >= 5
    for _ in range(50):
        if len(gcs.of_type("PARAM_VALUE")) >= count:
            break
        await gcs.wait_msg("PARAM_VALUE", timeout_s=0.1, since=len(gcs.received))
    values = {p.param_id: p for p in gcs.of_type("PARAM_VALUE")}
    assert "WP_SPEED" in values and "CRUISE_SPEED" in values and "WP_RADIUS" in values
    assert sorted(p.param_index for p in values.values()) == list(range(count))
    assert all(p.param_type == mav.MAV_PARAM_TYPE_REAL32 for p in values.values())
    # read by name and by index
    n = len(gcs.received)
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"CRUISE_SPEED", -1))
    pv = await gcs.wait_msg("PARAM_VALUE", since=n)
    assert pv.param_id == "CRUISE_SPEED" and pv.param_value == pytest.approx(5.0)
    n = len(gcs.received)
    idx = values["WP_RADIUS"].param_index
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"", idx))
    pv = await gcs.wait_msg("PARAM_VALUE", since=n)
    assert pv.param_id == "WP_RADIUS" and pv.param_index == idx
    # set -> echo, and the autopilot uses it
    n = len(gcs.received)
    gcs.send(gcs.mav.param_set_encode(1, 1, b"WP_SPEED", 3.5, mav.MAV_PARAM_TYPE_REAL32))
    pv = await gcs.wait_msg("PARAM_VALUE", lambda m: m.param_id == "WP_SPEED", since=n)
    assert pv.param_value == pytest.approx(3.5)
    assert plant.plant.autopilot.params["WP_SPEED"] == pytest.approx(3.5)
    # unknown name / NaN value: ignored (no echo), counted
    n = len(gcs.received)
    gcs.send(gcs.mav.param_set_encode(1, 1, b"NO_SUCH_PARAM", 1.0, mav.MAV_PARAM_TYPE_REAL32))
    gcs.send(gcs.mav.param_set_encode(1, 1, b"WP_SPEED", float("nan"), mav.MAV_PARAM_TYPE_REAL32))
    assert await gcs.wait_msg("PARAM_VALUE", since=n, timeout_s=0.5) is None
    assert plant.plant.autopilot.params["WP_SPEED"] == pytest.approx(3.5)
    assert plant.vehicle.stats.rejected.get("param_unknown", 0) >= 1
    assert plant.vehicle.stats.rejected.get("param_nan", 0) >= 1


async def test_set_and_get_message_interval(plant, gcs):
    gp = mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
    gcs.command_long(mav.MAV_CMD_GET_MESSAGE_INTERVAL, gp)
    mi = await gcs.wait_msg("MESSAGE_INTERVAL", lambda m: m.message_id == gp)
    assert mi.interval_us == 200_000                      # 5 Hz default
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_SET_MESSAGE_INTERVAL, gp, 1_000_000)      # 1 Hz
    assert (await gcs.ack(mav.MAV_CMD_SET_MESSAGE_INTERVAL, since=n)).result == mav.MAV_RESULT_ACCEPTED
    t0 = plant.t_s
    n = len(gcs.received)
    assert await plant.wait_sim_time(t0 + 10.0, timeout_s=5.0)
    got = [m for m in gcs.received[n:] if m.get_type() == "GLOBAL_POSITION_INT"]
    assert 9 <= len(got) <= 12
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_SET_MESSAGE_INTERVAL, gp, -1)             # off
    assert (await gcs.ack(mav.MAV_CMD_SET_MESSAGE_INTERVAL, since=n)).result == mav.MAV_RESULT_ACCEPTED
    gcs.command_long(mav.MAV_CMD_GET_MESSAGE_INTERVAL, gp)
    mi = await gcs.wait_msg("MESSAGE_INTERVAL", lambda m: m.message_id == gp, since=n)
    assert mi.interval_us == -1
    n = len(gcs.received)
    assert await plant.wait_sim_time(plant.t_s + 3.0, timeout_s=5.0)
    assert not [m for m in gcs.received[n + 2:] if m.get_type() == "GLOBAL_POSITION_INT"]
    gcs.command_long(mav.MAV_CMD_SET_MESSAGE_INTERVAL, gp, 0)              # back to default
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_GET_MESSAGE_INTERVAL, gp)
    mi = await gcs.wait_msg("MESSAGE_INTERVAL", lambda m: m.message_id == gp, since=n)
    assert mi.interval_us == 200_000
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 100_000)      # no such message
    assert (await gcs.ack(mav.MAV_CMD_SET_MESSAGE_INTERVAL, since=n)).result == mav.MAV_RESULT_DENIED


async def test_request_data_stream_sets_group_rates(plant, gcs):
    gcs.send(gcs.mav.request_data_stream_encode(1, 1, mav.MAV_DATA_STREAM_EXTRA1, 2, 1))   # ATTITUDE 2 Hz
    gcs.send(gcs.mav.request_data_stream_encode(1, 1, mav.MAV_DATA_STREAM_POSITION, 0, 0))  # stop
    await gcs.wait_msg("HEARTBEAT", since=len(gcs.received))
    t0 = plant.t_s
    n = len(gcs.received)
    assert await plant.wait_sim_time(t0 + 11.0, timeout_s=5.0)
    # count by the messages' own sim-time stamps (wall-time arrival jitters on a loaded machine)
    lo_ms, hi_ms = (t0 + 0.5) * 1000.0, (t0 + 10.5) * 1000.0
    att = [m for m in gcs.received[n:] if m.get_type() == "ATTITUDE" and lo_ms <= m.time_boot_ms < hi_ms]
    pos = [m for m in gcs.received[n:] if m.get_type() == "GLOBAL_POSITION_INT"
           and m.time_boot_ms >= lo_ms]
    assert 19 <= len(att) <= 21                                                 # 2 Hz over 10 s
    assert pos == []


async def test_do_change_speed(mk_scenario, connect):
    async with start_plant(mk_scenario(mode="AUTO", armed=True), speedup=20) as h:
        c = await connect(h.client_urls[0])
        c.command_long(mav.MAV_CMD_DO_CHANGE_SPEED, 1, 2.5, -1)
        assert (await c.ack(mav.MAV_CMD_DO_CHANGE_SPEED)).result == mav.MAV_RESULT_ACCEPTED
        assert h.plant.autopilot.auto_speed_mps == pytest.approx(2.5)
        assert await h.wait_for(lambda: abs(h.plant.own.sog_mps - 2.5) < 0.3, sim_timeout_s=60, wall_timeout_s=8)
        c.command_long(mav.MAV_CMD_DO_SET_MODE, 1, 4)
        await c.ack(mav.MAV_CMD_DO_SET_MODE)
        n = len(c.received)
        c.command_long(mav.MAV_CMD_DO_CHANGE_SPEED, 1, 3.0, -1)          # HOLD has no speed
        assert (await c.ack(mav.MAV_CMD_DO_CHANGE_SPEED, since=n)).result == mav.MAV_RESULT_FAILED


async def test_sim_parameters_speedup_and_ais_noise(plant, gcs):
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"SIM_SPEEDUP", -1))
    pv = await gcs.wait_msg("PARAM_VALUE", lambda m: m.param_id == "SIM_SPEEDUP")
    assert pv.param_value == pytest.approx(20.0)
    n = len(gcs.received)
    gcs.send(gcs.mav.param_set_encode(1, 1, b"SIM_SPEEDUP", 40.0, mav.MAV_PARAM_TYPE_REAL32))
    pv = await gcs.wait_msg("PARAM_VALUE", lambda m: m.param_id == "SIM_SPEEDUP", since=n)
    assert pv.param_value == pytest.approx(40.0) and plant.speedup == 40.0
    assert await plant.wait_sim_time(plant.t_s + 4.0, timeout_s=3.0)      # still running after re-pacing
    n = len(gcs.received)
    gcs.send(gcs.mav.param_set_encode(1, 1, b"SIM_AIS_NOISE", 12.5, mav.MAV_PARAM_TYPE_REAL32))
    gcs.send(gcs.mav.param_set_encode(1, 1, b"SIM_AIS_DROP", 7.0, mav.MAV_PARAM_TYPE_REAL32))   # out of [0, 1]
    pv = await gcs.wait_msg("PARAM_VALUE", lambda m: m.param_id == "SIM_AIS_NOISE", since=n)
    assert pv.param_value == pytest.approx(12.5) and plant.plant.ais.noise_m == 12.5
    pv = await gcs.wait_msg("PARAM_VALUE", lambda m: m.param_id == "SIM_AIS_DROP", since=n)
    assert pv.param_value == pytest.approx(0.0)          # refused: the echo carries the unchanged value
    n = len(gcs.received)
    gcs.send(gcs.mav.param_set_encode(1, 1, b"SIM_STEP_S", 0.01, mav.MAV_PARAM_TYPE_REAL32))  # read-only
    pv = await gcs.wait_msg("PARAM_VALUE", lambda m: m.param_id == "SIM_STEP_S", since=n)
    assert pv.param_value == pytest.approx(0.05)


async def test_configurable_system_and_component_ids(mk_scenario, connect):
    async with start_plant(mk_scenario(), speedup=20, system_id=7, component_id=3,
                           mavlink=["tcpin:127.0.0.1:0", "tcpin:127.0.0.1:0"]) as h:
        c = await connect(h.client_urls[0])
        hb = await c.wait_msg("HEARTBEAT")
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == (7, 3)
        c.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, target_system=1, target_component=1)
        assert await c.ack(mav.MAV_CMD_COMPONENT_ARM_DISARM, timeout_s=0.5) is None
        # our system, another component that has been heard on the other link: routed there, not
        # acted on (MAVLink_routing rule 2d); an unheard component would be ours to act on (rule 1e)
        other = await connect(h.client_urls[1], system_id=7, component_id=9)
        assert await other.wait_msg("HEARTBEAT") is not None
        assert await h.wait_for(lambda: any(r.compid == 9 for r in h.vehicle.router.routes), wall_timeout_s=3)
        c.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, target_system=7, target_component=9)
        got = await other.wait_msg("COMMAND_LONG", timeout_s=3.0)
        assert got is not None and got.get_srcSystem() == 255 and got.target_component == 9
        assert await c.ack(mav.MAV_CMD_COMPONENT_ARM_DISARM, timeout_s=0.5) is None
        assert not h.plant.autopilot.armed
        c.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, target_system=7, target_component=3)
        ack = await c.ack(mav.MAV_CMD_COMPONENT_ARM_DISARM)
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED and h.plant.autopilot.armed


async def test_do_set_home_moves_home_position_and_rtl_target(plant, gcs):
    lat, lon = plant.plant.frame.to_geodetic(30.0, -40.0)
    gcs.command_long(mav.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, lat, lon, 0)
    assert (await gcs.ack(mav.MAV_CMD_DO_SET_HOME)).result == mav.MAV_RESULT_ACCEPTED
    home = await gcs.wait_msg("HOME_POSITION")
    # COMMAND_LONG carries lat/lon as float32 degrees (~0.4 m here): the reason COMMAND_INT exists
    assert abs(home.latitude - round(lat * 1e7)) < 60 and abs(home.longitude - round(lon * 1e7)) < 60
    assert plant.plant.autopilot.home == (pytest.approx(30.0, abs=1.0), pytest.approx(-40.0, abs=1.0))
    n = len(gcs.received)
    gcs.command_int(mav.MAV_CMD_DO_SET_HOME, frame=mav.MAV_FRAME_GLOBAL_INT, x=round(lat * 1e7),
                    y=round(lon * 1e7))
    assert (await gcs.ack(mav.MAV_CMD_DO_SET_HOME, since=n)).result == mav.MAV_RESULT_ACCEPTED
    assert plant.plant.autopilot.home == (pytest.approx(30.0, abs=0.05), pytest.approx(-40.0, abs=0.05))
    n = len(gcs.received)
    gcs.command_long(mav.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 95.0, 0.0, 0)          # bad latitude
    assert (await gcs.ack(mav.MAV_CMD_DO_SET_HOME, since=n)).result == mav.MAV_RESULT_FAILED
    assert plant.plant.autopilot.home[0] == pytest.approx(30.0, abs=0.05)


def test_long_statustext_is_chunked(mk_scenario):
    from protocols.mavlink.codec import MavCodec
    from sim.mavlink_vehicle import MavlinkVehicle
    from sim.plant import Plant

    v = MavlinkVehicle(Plant(mk_scenario()), banner=False)
    text = "x" * 50 + "y" * 30
    v.send_statustext(mav.MAV_SEVERITY_WARNING, text)
    msgs = MavCodec(9, 9).feed(v.drain())
    assert [m.chunk_seq for m in msgs] == [0, 1]
    assert len({m.id for m in msgs}) == 1 and msgs[0].id != 0
    assert "".join(m.text for m in msgs) == text


async def test_reboot_restarts_boot_time_disarmed_in_hold_keeping_mission_and_params(mk_scenario, connect):
    """vehicle.reboot(), as ArduPilot after a power glitch: time_boot_ms starts again from 0, the
    vehicle comes up disarmed in HOLD and says its banner; the mission and parameters survive."""
    sc = mk_scenario(mode="AUTO", armed=True, speed_mps=3.0)
    async with start_plant(sc, speedup=20) as h:
        c = await connect(h.client_urls[0])
        assert await h.wait_sim_time(20.0, timeout_s=5.0)
        ap = h.plant.autopilot
        ap.set_param("WP_SPEED", 2.5)
        mission = ap.mission
        assert ap.armed and ap.mode == "AUTO" and ap.current_seq >= 1
        before = (await c.wait_msg("GLOBAL_POSITION_INT", since=len(c.received))).time_boot_ms
        assert before > 15_000
        n = len(c.received)
        h.vehicle.reboot()
        hb = await c.wait_msg("HEARTBEAT", since=n)
        gp = await c.wait_msg("GLOBAL_POSITION_INT", since=n)
        assert hb.custom_mode == 4 and not hb.base_mode & HB_ARMED
        assert gp.time_boot_ms < 1_000
        texts = [m.text for m in c.received[n:] if m.get_type() == "STATUSTEXT"]
        assert any(t.startswith("ArduRover") for t in texts), texts
        assert ap.mission == mission and ap.current_seq == 0 and ap.params["WP_SPEED"] == 2.5
        assert h.vehicle.stats.reboots == 1
        # the boot time goes on from the reboot, with the plant's clock
        t0 = h.plant.t_s
        assert await h.wait_sim_time(t0 + 5.0, timeout_s=5.0)
        gp2 = await c.wait_msg("GLOBAL_POSITION_INT", since=len(c.received))
        assert 4_000 <= gp2.time_boot_ms <= 7_000
