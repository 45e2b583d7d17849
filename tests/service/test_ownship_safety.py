"""Own-ship estimator fed as the service feeds it: pymavlink messages through ``handle`` (issue 12)."""

from __future__ import annotations

import math
import os

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from protocols.geo import LocalFrame, deg_to_e7  # noqa: E402
from service.ownship import OwnShipEstimator  # noqa: E402

ORIGIN = (59.9, 10.7)
M = mav.MAVLink(None)


def gpi(frame, n, e, vn_cms, ve_cms, hdg_cdeg=65535):
    lat, lon = frame.to_geodetic(n, e)
    return M.global_position_int_encode(1000, deg_to_e7(lat), deg_to_e7(lon), 0, 0, vn_cms, ve_cms, 0, hdg_cdeg)


def test_handle_dispatches_every_telemetry_message():
    fr = LocalFrame(*ORIGIN)
    o = OwnShipEstimator(origin=ORIGIN)
    o.handle(gpi(fr, 100.0, -50.0, 300, 400, 9000), t_s=10.0)
    s = o.state_at(10.0)
    assert s.north_m == pytest.approx(100.0, abs=0.01) and s.east_m == pytest.approx(-50.0, abs=0.01)
    assert s.speed_mps == pytest.approx(5.0) and s.course_rad == pytest.approx(math.atan2(4, 3))
    assert o.hdg_rad == pytest.approx(math.pi / 2) and o.stats.fixes == 1
    # dead reckoned on the fix's velocity
    assert o.state_at(12.0).north_m == pytest.approx(106.0, abs=0.01)
    # a position without the continuous time is not used (it cannot be placed in time)
    o.handle(gpi(fr, 900.0, 0.0, 0, 0), t_s=None)
    assert o.stats.fixes == 1 and o.fix.t_s == 10.0
    o.handle(M.attitude_encode(1000, 0.0, 0.0, -math.pi / 2, 0.0, 0.0, 0.0), t_s=10.0)
    assert o.yaw_rad == pytest.approx(3 * math.pi / 2) and o.heading_rad == pytest.approx(3 * math.pi / 2)
    o.handle(M.vfr_hud_encode(4.5, 4.4, 123, 0, 0.0, 0.0), t_s=10.0)
    assert o.vfr_groundspeed_mps == pytest.approx(4.4) and o.vfr_heading_rad == pytest.approx(math.radians(123))
    assert (o.stats.attitudes, o.stats.vfr_huds) == (1, 1)
    o.handle(M.heartbeat_encode(0, 0, 0, 0, 0), t_s=10.0)          # anything else: ignored
    assert (o.stats.fixes, o.stats.attitudes, o.stats.vfr_huds, o.stats.rejected) == (1, 1, 1, 0)


def test_home_position_sets_the_origin_before_the_first_fix():
    o = OwnShipEstimator()
    lat, lon = deg_to_e7(59.91), deg_to_e7(10.71)
    o.handle(M.home_position_encode(lat, lon, 0, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0), t_s=1.0)
    assert o.origin_source == "home" and o.frame.origin_lat_deg == pytest.approx(59.91)
    assert o.frame.origin_lon_deg == pytest.approx(10.71)


def test_latlon_at_follows_the_dead_reckoned_position():
    fr = LocalFrame(*ORIGIN)
    o = OwnShipEstimator(origin=ORIGIN)
    assert o.latlon_at(0.0) is None
    o.on_global_position(0.0, *[deg_to_e7(x) for x in fr.to_geodetic(0.0, 0.0)], 500, 0)
    lat, lon = o.latlon_at(2.0)
    assert fr.to_ned(lat, lon) == pytest.approx((10.0, 0.0), abs=0.01)
    assert o.latlon_at(100.0) is None                   # stale: no position rather than a guess


def test_heading_north_is_a_heading_and_unknown_is_not():
    fr = LocalFrame(*ORIGIN)
    o = OwnShipEstimator(origin=ORIGIN)
    o.handle(gpi(fr, 0.0, 0.0, 0, 0, hdg_cdeg=0), t_s=0.0)
    assert o.hdg_rad == 0.0 and o.state_at(0.0).course_rad == 0.0
    o2 = OwnShipEstimator(origin=ORIGIN)
    o2.handle(gpi(fr, 0.0, 0.0, 0, 0, hdg_cdeg=65535), t_s=0.0)
    assert o2.hdg_rad is None and o2.heading_rad is None
    o2.handle(gpi(fr, 0.0, 0.0, 0, 0, hdg_cdeg=36000), t_s=1.0)
    assert o2.hdg_rad is None


def test_bad_attitude_and_positions_are_rejected_and_counted():
    o = OwnShipEstimator(origin=ORIGIN)
    o.on_attitude(float("nan"))
    o.on_attitude(None)
    assert o.yaw_rad is None and o.stats.rejected == 2 and o.stats.attitudes == 0
    o.on_attitude(0.25)
    assert o.yaw_rad == pytest.approx(0.25)
    # the poles are not a position a boat reports (and the local frame is singular there)
    assert not o.on_global_position(0.0, -90 * 10**7, 0, 0, 0)
    assert not o.on_global_position(0.0, 90 * 10**7, 0, 0, 0)
    assert not o.on_global_position(0.0, 10 * 10**7, 181 * 10**7, 0, 0)
    assert o.on_global_position(0.0, 10 * 10**7, 180 * 10**7, 0, 0)
    assert o.on_global_position(1.0, 10 * 10**7, -180 * 10**7, 0, 0)    # the antimeridian, both signs
    assert o.stats.rejected == 5 and o.stats.fixes == 2


def test_origin_source_and_counters():
    assert OwnShipEstimator(origin=ORIGIN).origin_source == "config"
    assert OwnShipEstimator().origin_source == ""
    o = OwnShipEstimator(origin=ORIGIN)
    for y in (0.1, 0.2, 0.3):
        o.on_attitude(y)
    assert o.stats.attitudes == 3


def test_slow_own_ship_without_any_heading_reports_north():
    """Below the COG speed and no heading source at all: the course is 0 (north), a defined value
    rather than a guess from the noise of the velocity."""
    fr = LocalFrame(*ORIGIN)
    o = OwnShipEstimator(origin=ORIGIN)
    o.handle(gpi(fr, 0.0, 0.0, 10, 10), t_s=0.0)       # 0.14 m/s, hdg unknown
    sog, cog = o.speed_course()
    assert sog == pytest.approx(math.hypot(0.1, 0.1)) and cog == 0.0
