"""service.ownship (NED conversion, COG vs heading, dead reckoning) and service.clock (sped up, reboot)."""

from __future__ import annotations

import math

import pytest

from protocols.geo import LocalFrame, deg_to_e7
from service.clock import AutopilotClock, CycleScheduler
from service.ownship import OwnShipEstimator, compass_from_ned_velocity

ORIGIN = (59.9, 10.7)


def e7(frame, n, e):
    lat, lon = frame.to_geodetic(n, e)
    return deg_to_e7(lat), deg_to_e7(lon)


def test_compass_from_ned_velocity():
    assert compass_from_ned_velocity(1, 0) == pytest.approx(0.0)
    assert compass_from_ned_velocity(0, 1) == pytest.approx(math.pi / 2)
    assert compass_from_ned_velocity(-1, 0) == pytest.approx(math.pi)
    assert compass_from_ned_velocity(0, -1) == pytest.approx(3 * math.pi / 2)
    assert compass_from_ned_velocity(1, -1) == pytest.approx(math.radians(315))


def test_position_course_and_heading_kept_apart():
    fr = LocalFrame(*ORIGIN)
    o = OwnShipEstimator(8.0, 3.0, origin=ORIGIN)
    lat, lon = e7(fr, 100.0, -50.0)
    # moving east at 3 m/s (COG 090) while the hull points 080 (crab angle 10 deg)
    assert o.on_global_position(10.0, lat, lon, 0, 300, 8000)
    o.on_attitude(math.radians(80.0))
    s = o.state_at(10.0)
    assert s.north_m == pytest.approx(100.0, abs=0.02) and s.east_m == pytest.approx(-50.0, abs=0.02)
    assert s.course_rad == pytest.approx(math.pi / 2) and s.speed_mps == pytest.approx(3.0)
    assert s.heading_rad == pytest.approx(math.radians(80.0))
    assert (s.length_m, s.beam_m) == (8.0, 3.0)
    # ATTITUDE yaw is [-pi, pi]: -90 deg is compass 270
    o.on_attitude(-math.pi / 2)
    assert o.state_at(10.0).heading_rad == pytest.approx(3 * math.pi / 2)


def test_dead_reckoning_to_decision_time_and_staleness():
    fr = LocalFrame(*ORIGIN)
    o = OwnShipEstimator(origin=ORIGIN, max_dr_s=5.0)
    lat, lon = e7(fr, 0.0, 0.0)
    o.on_global_position(20.0, lat, lon, 300, 400, 65535)   # 5 m/s to 053.13
    s = o.state_at(22.0)
    assert s.north_m == pytest.approx(6.0, abs=0.02) and s.east_m == pytest.approx(8.0, abs=0.02)
    assert s.course_rad == pytest.approx(math.atan2(4, 3))
    assert o.state_at(25.0) is not None and o.state_at(25.1) is None   # stale fix
    assert o.state_at(19.0).north_m == pytest.approx(0.0, abs=0.02)    # never extrapolates backwards


def test_slow_course_falls_back_to_heading():
    fr = LocalFrame(*ORIGIN)
    o = OwnShipEstimator(origin=ORIGIN)
    lat, lon = e7(fr, 0, 0)
    o.on_global_position(0.0, lat, lon, 5, -5, 65535)   # GNSS noise at rest
    o.on_vfr_hud(0.07, 200.0)
    s = o.state_at(0.0)
    assert s.course_rad == pytest.approx(math.radians(200.0))   # VFR_HUD heading (no ATTITUDE yet)
    o.on_attitude(math.radians(210.0))
    assert o.state_at(0.0).course_rad == pytest.approx(math.radians(210.0))


def test_origin_home_first_fix_and_rejects():
    fr = LocalFrame(*ORIGIN)
    o = OwnShipEstimator()
    assert o.state_at(0.0) is None
    o.on_home(deg_to_e7(59.91), deg_to_e7(10.71))
    assert o.origin_source == "home" and o.frame.origin_lat_deg == pytest.approx(59.91)
    o2 = OwnShipEstimator()
    lat, lon = e7(fr, 0, 0)
    assert not o2.on_global_position(0.0, 0, 0, 0, 0)           # no fix (0, 0)
    assert not o2.on_global_position(0.0, 95 * 10**7, 0, 0, 0)  # invalid latitude
    assert o2.stats.rejected == 2
    assert o2.on_global_position(0.0, lat, lon, 0, 0)
    assert o2.origin_source == "first_fix"
    o2.on_home(deg_to_e7(50.0), deg_to_e7(1.0))                 # too late: the frame never moves
    assert o2.frame.origin_lat_deg == pytest.approx(59.9)
    o2.reset()
    assert o2.state_at(0.0) is None


def test_clock_sped_up_sitl():
    c = AutopilotClock(rate_window_s=0.1)
    sched = CycleScheduler(0.2)   # 5 Hz decision cycle in autopilot time
    ticks = 0
    # 20x SITL: 50 ms of autopilot time per 2.5 ms of wall time, for 10 s of autopilot time
    for i in range(201):
        c.observe_boot_ms(5000 + 50 * i, wall_s=0.0025 * i)
        ticks += sched.due(c.now_s)
    assert c.now_s == pytest.approx(10.0)
    assert ticks == 51                    # 5 Hz of autopilot time, not of wall time
    assert c.rate == pytest.approx(20.0, rel=0.01)
    assert sched.stats.skipped == 0


def test_clock_reboot_and_out_of_order():
    c = AutopilotClock(reboot_tolerance_s=1.0)
    c.observe_boot_ms(100_000, 0.0)
    c.observe_boot_ms(101_000, 1.0)
    assert c.observe_boot_ms(100_900, 1.1) is False      # out-of-order stamp: ignored
    assert c.now_s == pytest.approx(1.0) and c.stats.out_of_order == 1
    # reboot: confirmed by the 5th stamp of the new boot time (clock.py: one stamp is never a reboot)
    assert [c.observe_boot_ms(100 + 100 * i, 2.0 + 0.1 * i) for i in range(5)] == [False] * 4 + [True]
    assert c.epoch == 1 and c.stats.reboots == 1
    assert c.now_s == pytest.approx(1.0)                  # continuous time does not go back
    c.observe_boot_ms(2500, 4.0)
    assert c.now_s == pytest.approx(3.0)
    assert c.boot_ms_at(3.0) == 2500
    assert c.observe_boot_ms(-5, 5.0) is False and c.stats.invalid == 1


def test_scheduler_skips_when_behind():
    s = CycleScheduler(0.2)
    assert s.due(0.0)
    assert s.due(1.05)                   # fell behind by 4 periods: one tick, no burst
    assert s.stats.skipped == 4
    assert not s.due(1.1)
    assert s.due(1.25)
    assert not s.due(None)


def test_course_over_ground_is_used_from_0_3_m_s_up():
    """The GNSS course is believed from ``cog_min_speed_mps`` (0.3 m/s by default) inclusive; the
    heading stands in only below it."""
    fr = LocalFrame(*ORIGIN)
    lat, lon = e7(fr, 0, 0)
    for vy_cms, want_deg in ((30, 90.0), (50, 90.0), (29, 200.0)):
        o = OwnShipEstimator(origin=ORIGIN)
        o.on_vfr_hud(0.3, 200.0)
        o.on_global_position(0.0, lat, lon, 0, vy_cms, 65535)      # east at vy_cms cm/s, hull on 200
        assert o.speed_course()[1] == pytest.approx(math.radians(want_deg)), vy_cms
        assert o.state_at(0.0).course_rad == pytest.approx(math.radians(want_deg)), vy_cms


def test_a_vfr_hud_without_a_usable_heading_keeps_the_last_one_and_every_one_is_counted():
    o = OwnShipEstimator(origin=ORIGIN)
    o.on_vfr_hud(1.0, 200.0)
    o.on_vfr_hud(1.0, float("nan"))
    o.on_vfr_hud(1.0, None)
    assert o.heading_rad == pytest.approx(math.radians(200.0))
    assert o.stats.vfr_huds == 3
