"""Frames: compass (clockwise from north, NED) <-> paper (anticlockwise from X = east)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from service.decision.frames import (compass_of_xy, compass_to_paper, delta_course_to_delta_alpha, ned_to_xy,
                                     paper_angle_of_xy, paper_to_compass, velocity_xy, wrap_2pi, wrap_pi,
                                     xy_to_ned)

angles = st.floats(-50.0, 50.0, allow_nan=False)


@pytest.mark.parametrize("compass_deg, paper_deg", [(0, 90), (90, 0), (180, 270), (270, 180), (45, 45), (315, 135)])
def test_compass_to_paper_canonical(compass_deg, paper_deg):
    assert math.degrees(compass_to_paper(math.radians(compass_deg))) == pytest.approx(paper_deg, abs=1e-9)
    assert math.degrees(paper_to_compass(math.radians(paper_deg))) == pytest.approx(compass_deg % 360, abs=1e-9)


@pytest.mark.parametrize("course_deg, vx, vy", [(0, 0, 5), (90, 5, 0), (180, 0, -5), (270, -5, 0)])
def test_velocity_xy_is_east_north(course_deg, vx, vy):
    x, y = velocity_xy(math.radians(course_deg), 5.0)
    assert (x, y) == pytest.approx((vx, vy), abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(angles)
def test_round_trip_compass_paper(c):
    back = paper_to_compass(compass_to_paper(c))
    assert abs(wrap_pi(back - c)) < 1e-9
    assert 0.0 <= compass_to_paper(c) < 2 * math.pi


@settings(max_examples=200, deadline=None)
@given(angles, st.floats(0.01, 20.0))
def test_velocity_direction_round_trip(c, v):
    x, y = velocity_xy(c, v)
    assert abs(wrap_pi(compass_of_xy(x, y) - c)) < 1e-9
    # the paper angle of the same vector is pi/2 - c
    assert abs(wrap_pi(paper_angle_of_xy(x, y) - compass_to_paper(c))) < 1e-9


@settings(max_examples=200, deadline=None)
@given(angles)
def test_wrap_ranges(a):
    w2, w1 = wrap_2pi(a), wrap_pi(a)
    assert 0.0 <= w2 < 2 * math.pi and -math.pi <= w1 < math.pi
    assert abs(math.sin(w2) - math.sin(a)) < 1e-9 and abs(math.cos(w1) - math.cos(a)) < 1e-9


@settings(max_examples=100, deadline=None)
@given(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4))
def test_ned_xy_round_trip(n, e):
    x, y = ned_to_xy(n, e)
    assert (x, y) == (e, n)
    assert xy_to_ned(x, y) == (n, e)


def test_starboard_alteration_is_clockwise():
    # + compass alteration (to starboard) is a negative paper (anticlockwise) alteration
    assert delta_course_to_delta_alpha(0.3) == pytest.approx(-0.3)
    c = 0.2
    a0, a1 = compass_to_paper(c), compass_to_paper(c + 0.3)
    assert wrap_pi(a1 - a0) == pytest.approx(-0.3)


def test_arrays_vectorise():
    c = np.linspace(-7, 7, 11)
    assert np.allclose(wrap_pi(paper_to_compass(compass_to_paper(c)) - c), 0.0, atol=1e-9)
