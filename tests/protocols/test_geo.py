"""protocols.geo: local NED projection."""

import math

import pytest
from hypothesis import given, strategies as st

from protocols.geo import LocalFrame, deg_to_e7, e7_to_deg


def test_one_minute_of_latitude_is_about_one_nautical_mile():
    f = LocalFrame(45.0, 10.0)
    north, east = f.to_ned(45.0 + 1 / 60, 10.0)
    assert north == pytest.approx(1852.0, rel=2e-3)
    assert east == pytest.approx(0.0, abs=1e-9)


def test_east_scales_with_cos_latitude():
    f = LocalFrame(60.0, 5.0)
    _, east = f.to_ned(60.0, 5.0 + 1 / 60)
    assert east == pytest.approx(1852.0 * math.cos(math.radians(60.0)), rel=5e-3)


def test_antimeridian_wraps():
    f = LocalFrame(0.0, 179.999)
    _, east = f.to_ned(0.0, -179.999)
    assert east == pytest.approx(2 * 0.001 * 111_320, rel=1e-2)


@given(st.floats(-80, 80), st.floats(-179, 179), st.floats(-5000, 5000), st.floats(-5000, 5000))
def test_round_trip(lat0, lon0, n, e):
    f = LocalFrame(lat0, lon0)
    lat, lon = f.to_geodetic(n, e)
    n2, e2 = f.to_ned(lat, lon)
    assert n2 == pytest.approx(n, abs=1e-6)
    assert e2 == pytest.approx(e, abs=1e-6)


def test_e7_round_trip_and_bad_origin():
    assert e7_to_deg(deg_to_e7(38.9134567)) == pytest.approx(38.9134567, abs=1e-7)
    with pytest.raises(ValueError, match="origin_lat_deg"):
        LocalFrame(95.0, 0.0)
