"""GUIDED over MAVLink as ArduPilot Rover treats it: SET_POSITION_TARGET_GLOBAL_INT / _LOCAL_NED type
masks, SET_ATTITUDE_TARGET, the 3 s target timeout (on simulated time), and the boat following."""

from __future__ import annotations

import math

import pytest

from protocols.geo import deg_to_e7
from protocols.mavlink import mav
from sim.mavlink_vehicle import quaternion_yaw_rad
from sim.runner import start_plant

FRAME = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


async def _guided(h, c, wp_speed: float = 4.0) -> None:
    c.send(c.mav.param_set_encode(1, 1, b"WP_SPEED", wp_speed, mav.MAV_PARAM_TYPE_REAL32))
    c.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert (await c.ack(mav.MAV_CMD_COMPONENT_ARM_DISARM)).result == mav.MAV_RESULT_ACCEPTED
    c.command_long(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 15)
    assert (await c.ack(mav.MAV_CMD_DO_SET_MODE)).result == mav.MAV_RESULT_ACCEPTED
    assert h.plant.autopilot.mode == "GUIDED"
    assert h.plant.autopilot.params["WP_SPEED"] == wp_speed


def _global_target(c, mask: int, *, lat_e7: int = 0, lon_e7: int = 0, vx=0.0, vy=0.0, yaw=0.0,
                   yaw_rate=0.0, frame: int = FRAME, target_system: int = 1):
    c.send(c.mav.set_position_target_global_int_encode(0, target_system, 1, frame, mask, lat_e7, lon_e7, 0.0,
                                                       vx, vy, 0.0, 0.0, 0.0, 0.0, yaw, yaw_rate))


async def _target_kind(h, kind: str, wall_timeout_s: float = 3.0):
    ok = await h.wait_for(lambda: (h.plant.autopilot.position_target is not None
                                   and h.plant.autopilot.position_target.kind == kind),
                          sim_timeout_s=30.0, wall_timeout_s=wall_timeout_s)
    return h.plant.autopilot.position_target if ok else None


@pytest.mark.parametrize("mask", [3527, 3559])
async def test_velocity_only_masks_course_from_vector_speed_clamped(plant, gcs, mask):
    await _guided(plant, gcs, wp_speed=4.0)
    _global_target(gcs, mask, vx=0.0, vy=10.0)          # east at 10 m/s -> clamped to WP_SPEED
    pt = await _target_kind(plant, "velocity")
    assert pt is not None
    assert math.degrees(pt.course_rad) == pytest.approx(90.0, abs=0.1)
    assert pt.speed_mps == pytest.approx(4.0)
    _global_target(gcs, mask, vx=-2.0, vy=-2.0)         # south-west, 2.83 m/s
    assert await plant.wait_for(lambda: abs(plant.plant.autopilot.position_target.speed_mps - 2.828) < 0.01,
                                wall_timeout_s=3.0)
    assert math.degrees(plant.plant.autopilot.position_target.course_rad) == pytest.approx(225.0, abs=0.1)


async def test_velocity_and_yaw_mask_2535_heading_is_yaw(plant, gcs):
    await _guided(plant, gcs, wp_speed=4.0)
    _global_target(gcs, 2535, vx=3.0, vy=0.0, yaw=math.radians(30.0))
    pt = await _target_kind(plant, "heading")
    assert pt is not None
    assert math.degrees(pt.course_rad) == pytest.approx(30.0, abs=0.1)
    assert pt.speed_mps == pytest.approx(3.0)


async def test_velocity_and_yaw_rate_mask_1479(plant, gcs):
    await _guided(plant, gcs, wp_speed=4.0)
    _global_target(gcs, 1479, vx=2.0, vy=0.0, yaw_rate=math.radians(5.0))
    pt = await _target_kind(plant, "yaw_rate")
    assert pt is not None
    assert pt.yaw_rate_rps == pytest.approx(math.radians(5.0))
    assert pt.speed_mps == pytest.approx(2.0)


async def test_position_mask_3580_flies_to_the_point(plant, gcs):
    await _guided(plant, gcs, wp_speed=4.0)
    lat, lon = plant.plant.frame.to_geodetic(150.0, 80.0)
    _global_target(gcs, 3580, lat_e7=deg_to_e7(lat), lon_e7=deg_to_e7(lon))
    pt = await _target_kind(plant, "position")
    assert pt is not None
    assert pt.north_m == pytest.approx(150.0, abs=0.05) and pt.east_m == pytest.approx(80.0, abs=0.05)
    # no refresh needed for a position target: it gets there (bounded: 120 s sim)
    assert await plant.wait_for(lambda: math.hypot(plant.plant.own.north_m - 150.0,
                                                   plant.plant.own.east_m - 80.0) < 10.0,
                                sim_timeout_s=120.0, wall_timeout_s=15.0)
    ptg = await gcs.wait_msg("POSITION_TARGET_GLOBAL_INT", since=len(gcs.received))
    assert ptg is not None
    assert abs(ptg.lat_int - deg_to_e7(lat)) < 20 and abs(ptg.lon_int - deg_to_e7(lon)) < 20


async def test_targets_ignored_outside_guided_or_without_accel_ignore(plant, gcs):
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    await gcs.ack(mav.MAV_CMD_COMPONENT_ARM_DISARM)
    _global_target(gcs, 3527, vx=3.0, vy=0.0)          # HOLD: ignored
    await gcs.wait_msg("HEARTBEAT", since=len(gcs.received))
    assert plant.plant.autopilot.mode == "HOLD"
    assert plant.vehicle.stats.rejected.get("not_guided", 0) >= 1
    await _guided(plant, gcs)
    before = plant.vehicle.stats.rejected.get("unsupported_type_mask", 0)
    _global_target(gcs, 3527 & ~(0b11 << 6), vx=3.0, vy=0.0)   # acceleration used: Rover rejects
    _global_target(gcs, 3527, vx=float("nan"), vy=1.0)          # NaN velocity
    _global_target(gcs, 3580, lat_e7=950000000, lon_e7=0)       # latitude out of range
    _global_target(gcs, 3527, vx=3.0, vy=0.0, frame=mav.MAV_FRAME_LOCAL_NED)   # wrong frame family
    _global_target(gcs, 3527, vx=3.0, vy=0.0, target_system=7)  # someone else's
    await gcs.wait_msg("HEARTBEAT", since=len(gcs.received))
    await gcs.wait_msg("HEARTBEAT", since=len(gcs.received))
    pt = plant.plant.autopilot.position_target
    assert pt is not None and pt.kind == "stop"
    r = plant.vehicle.stats.rejected
    assert r.get("unsupported_type_mask", 0) == before + 1
    assert r.get("nan_velocity", 0) >= 1 and r.get("bad_latlon", 0) >= 1 and r.get("bad_frame", 0) >= 1


async def test_local_ned_velocity_and_body_frame(plant, gcs):
    await _guided(plant, gcs, wp_speed=5.0)
    gcs.send(gcs.mav.set_position_target_local_ned_encode(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 3527,
                                                          0, 0, 0, 3.0, 3.0, 0, 0, 0, 0, 0, 0))
    pt = await _target_kind(plant, "velocity")
    assert math.degrees(pt.course_rad) == pytest.approx(45.0, abs=0.1)
    assert pt.speed_mps == pytest.approx(math.hypot(3, 3))
    # body frame: +x forward is the current heading (000 at start)
    heading = plant.plant.own.heading_rad
    gcs.send(gcs.mav.set_position_target_local_ned_encode(0, 1, 1, mav.MAV_FRAME_BODY_NED, 3527,
                                                          0, 0, 0, 0.0, 2.0, 0, 0, 0, 0, 0, 0))
    assert await plant.wait_for(lambda: abs(plant.plant.autopilot.position_target.speed_mps - 2.0) < 1e-6,
                                wall_timeout_s=3.0)
    want = (heading + math.pi / 2) % (2 * math.pi)
    got = plant.plant.autopilot.position_target.course_rad
    assert abs(math.remainder(got - want, 2 * math.pi)) < math.radians(3.0)
    # local position target relative to the EKF origin (= scenario origin)
    gcs.send(gcs.mav.set_position_target_local_ned_encode(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 3580,
                                                          40.0, -30.0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    pt = await _target_kind(plant, "position")
    assert (pt.north_m, pt.east_m) == (pytest.approx(40.0), pytest.approx(-30.0))


async def test_set_attitude_target_heading_and_thrust(plant, gcs):
    await _guided(plant, gcs, wp_speed=4.0)
    yaw = math.radians(120.0)
    q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    assert math.degrees(quaternion_yaw_rad(q)) == pytest.approx(120.0)
    mask = 0b00000111   # ignore body rates (incl. yaw rate), use attitude + thrust
    gcs.send(gcs.mav.set_attitude_target_encode(0, 1, 1, mask, q, 0, 0, 0, 0.5))
    pt = await _target_kind(plant, "heading")
    assert pt is not None
    assert math.degrees(pt.course_rad) == pytest.approx(120.0, abs=0.1)
    assert pt.speed_mps == pytest.approx(2.0)            # thrust 0.5 x WP_SPEED 4
    n = plant.vehicle.stats.rejected.get("throttle_ignored", 0)
    gcs.send(gcs.mav.set_attitude_target_encode(0, 1, 1, mask | (1 << 6), q, 0, 0, 0, 0.9))
    await gcs.wait_msg("HEARTBEAT", since=len(gcs.received))
    assert plant.vehicle.stats.rejected.get("throttle_ignored", 0) == n + 1


async def test_guided_timeout_3s_sim_time_stop_and_stay_guided(mk_scenario, connect):
    async with start_plant(mk_scenario(), speedup=40) as h:
        c = await connect(h.client_urls[0])
        await _guided(h, c, wp_speed=5.0)
        # stream a velocity target every 0.5 s of sim time for 20 s: the boat gets going east
        t = h.t_s
        for _ in range(40):
            _global_target(c, 3527, vx=0.0, vy=4.0)
            t_last = h.t_s          # the plant gets it at this sim time or a little later
            t += 0.5
            assert await h.wait_sim_time(t, timeout_s=3.0)
        assert h.plant.own.sog_mps > 2.5
        n = len(c.received)
        st = await c.wait_msg("STATUSTEXT", lambda m: "target not received last 3secs" in m.text,
                              since=n, timeout_s=5.0)
        assert st is not None and st.severity == mav.MAV_SEVERITY_WARNING
        # on sim time: not before 3 s after the last target, and not much later
        assert 3.0 <= h.t_s - t_last
        assert h.t_s - t_last < 6.0
        assert h.plant.autopilot.mode == "GUIDED"
        assert await h.wait_for(lambda: h.plant.own.sog_mps < 0.3, sim_timeout_s=60.0, wall_timeout_s=8.0)
        hb = await c.wait_msg("HEARTBEAT", since=len(c.received))
        assert hb.custom_mode == 15


async def test_guided_velocity_is_followed_by_the_hull(mk_scenario, connect):
    async with start_plant(mk_scenario(), speedup=40) as h:
        c = await connect(h.client_urls[0])
        await _guided(h, c, wp_speed=5.0)
        t = h.t_s
        for _ in range(80):     # 40 s of sim time, target refreshed at 2 Hz
            _global_target(c, 3527, vx=0.0, vy=3.0)
            t += 0.5
            assert await h.wait_sim_time(t, timeout_s=3.0)
        own = h.plant.own
        assert abs(math.degrees(math.remainder(own.cog_rad - math.pi / 2, 2 * math.pi))) < 5.0
        assert own.sog_mps == pytest.approx(3.0, abs=0.4)
        gp = await c.wait_msg("GLOBAL_POSITION_INT", since=len(c.received))
        assert abs(gp.hdg / 100.0 - 90.0) < 6.0
        assert gp.vy > 250 and abs(gp.vx) < 60


async def test_reposition_command_int(plant, gcs):
    await _guided(plant, gcs)
    lat, lon = plant.plant.frame.to_geodetic(-60.0, 20.0)
    gcs.command_int(mav.MAV_CMD_DO_REPOSITION, frame=mav.MAV_FRAME_GLOBAL_INT, p1=-1,
                    x=deg_to_e7(lat), y=deg_to_e7(lon))
    assert (await gcs.ack(mav.MAV_CMD_DO_REPOSITION)).result == mav.MAV_RESULT_ACCEPTED
    pt = await _target_kind(plant, "position")
    assert pt.north_m == pytest.approx(-60.0, abs=0.05) and pt.east_m == pytest.approx(20.0, abs=0.05)


async def test_position_target_and_nav_output_report_the_guided_velocity(plant, gcs):
    await _guided(plant, gcs, wp_speed=4.0)
    _global_target(gcs, 3527, vx=0.0, vy=3.0)
    assert await _target_kind(plant, "velocity") is not None
    n = len(gcs.received)
    ptg = await gcs.wait_msg("POSITION_TARGET_GLOBAL_INT", since=n)
    assert ptg is not None
    assert ptg.type_mask & 0b11 == 0b11                     # position ignored: a velocity target
    assert ptg.vx == pytest.approx(0.0, abs=1e-3) and ptg.vy == pytest.approx(3.0, abs=1e-3)
    assert math.degrees(ptg.yaw) == pytest.approx(90.0, abs=0.1)
    nco = await gcs.wait_msg("NAV_CONTROLLER_OUTPUT", since=n)
    assert nco is not None and nco.nav_bearing == 90
