"""Angle and vector frames of the decision core (pure).

Two angle conventions meet here, and are converted exactly once:

* **Compass / NED** (the service, MAVLink, AIS, seamen): courses and bearings are measured
  *clockwise from north*, in ``[0, 2*pi)``; positions are ``(north_m, east_m)``.
* **Paper frame** (Fan et al. 2021, Fig 2): angles are measured *anticlockwise from the X axis*.
  We read the paper's plane as **X = east, Y = north** (a right-handed map frame), so a compass
  course ``c`` is the paper angle ``alpha = pi/2 - c`` and vice versa (the map is its own inverse).

Inside the decision core every vector is held in the paper's ``(x, y) = (east, north)`` plane
so that the paper's formulas (Eqs 1-17: ``theta``, ``gamma``, ``mu``, ``phi``) and the usual
anticlockwise-positive cross product apply unchanged.  A compass course alteration ``d_course``
(``+`` = to starboard, clockwise) is the paper alteration ``d_alpha = -d_course``.

Degrees appear only at the edges (config, wire); everything here is radians.
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi

__all__ = [
    "TWO_PI", "wrap_2pi", "wrap_pi", "compass_to_paper", "paper_to_compass",
    "ned_to_xy", "xy_to_ned", "velocity_xy", "compass_of_xy", "paper_angle_of_xy",
    "delta_course_to_delta_alpha",
]


def wrap_2pi(angle_rad):
    """Wrap an angle (scalar or array) into ``[0, 2*pi)``."""
    if isinstance(angle_rad, (float, int)):
        a = math.fmod(angle_rad, TWO_PI)
        a = a + TWO_PI if a < 0.0 else a
        # rounding can give exactly 2*pi for tiny negative inputs; fold it to 0
        return 0.0 if a >= TWO_PI else a
    a = np.mod(angle_rad, TWO_PI)
    if np.ndim(a) == 0:
        return 0.0 if a >= TWO_PI else float(a)
    a[a >= TWO_PI] = 0.0
    return a


def wrap_pi(angle_rad):
    """Wrap an angle (scalar or array) into ``[-pi, pi)``."""
    if isinstance(angle_rad, (float, int)):
        return wrap_2pi(angle_rad + math.pi) - math.pi
    a = wrap_2pi(np.asarray(angle_rad, dtype=float) + math.pi) - math.pi
    return float(a) if np.ndim(a) == 0 else a


def compass_to_paper(course_rad):
    """Compass angle (clockwise from north) -> paper angle (anticlockwise from X = east):
    ``alpha = pi/2 - c`` (paper Fig 2 convention), wrapped to ``[0, 2*pi)``."""
    return wrap_2pi(math.pi / 2.0 - np.asarray(course_rad, dtype=float))


def paper_to_compass(alpha_rad):
    """Paper angle (anticlockwise from X = east) -> compass angle: ``c = pi/2 - alpha``."""
    return wrap_2pi(math.pi / 2.0 - np.asarray(alpha_rad, dtype=float))


def ned_to_xy(north_m, east_m):
    """NED plane ``(north, east)`` -> paper plane ``(x, y) = (east, north)``."""
    return east_m, north_m


def xy_to_ned(x_m, y_m):
    """Paper plane ``(x, y) = (east, north)`` -> NED ``(north, east)``."""
    return y_m, x_m


def velocity_xy(course_rad, speed_mps):
    """Velocity ``(vx, vy) = (v_east, v_north)`` of a compass course and a speed.

    ``vx = v sin c``, ``vy = v cos c`` (equivalently ``v (cos alpha, sin alpha)`` with the paper
    angle ``alpha = pi/2 - c``).  Works on scalars and broadcastable arrays.
    """
    c = np.asarray(course_rad, dtype=float)
    v = np.asarray(speed_mps, dtype=float)
    return v * np.sin(c), v * np.cos(c)


def compass_of_xy(x, y):
    """Compass direction (clockwise from north, ``[0, 2*pi)``) of a paper-plane vector."""
    return wrap_2pi(np.arctan2(x, y))


def paper_angle_of_xy(x, y):
    """Paper angle (anticlockwise from X = east, ``[-pi, pi]``) of a paper-plane vector."""
    return np.arctan2(y, x)


def delta_course_to_delta_alpha(delta_course_rad):
    """Compass alteration (+ = starboard/clockwise) -> paper alteration ``d_alpha`` (+ = anticlockwise)."""
    return -np.asarray(delta_course_rad, dtype=float)
