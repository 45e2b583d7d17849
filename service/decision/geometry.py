"""Collision models of the decision core: circle (paper §3.1) and ellipse (paper §3.2).

All vectors are in the paper plane ``(x, y) = (east, north)`` (see ``frames``); angles in this
module are *paper* angles (anticlockwise from X) unless a name says ``compass``.

Notation (paper Fig 2):

* ``L`` = ``L_UO``: relative position of the obstacle (target) seen from the USV (own ship),
  ``L = p_target - p_own``;  ``theta = angle(X, L)``.
* ``w`` = ``v_UO = v_U - v_O``: velocity of the own ship relative to the target.
* ``gamma = angle(L, v_UO)`` (signed, anticlockwise positive, in ``[-pi, pi)``).
* ``phi = angle(v_UO, v_U)`` (signed): the angle from the relative velocity to the own velocity.
* ``mu`` (circle) or ``mu1`` (anticlockwise side) / ``mu2`` (clockwise side) for the ellipse:
  half-angles of the collision cone seen from the own ship.

Two kinds of test live here:

* the paper's cone test and its first-order escape constraint (Eqs 1-12, 17) -- used by the
  ``linearised`` constraint model;
* the **exact** test: the own ship's relative trajectory ``r(t) = -L + w t`` (position relative
  to the target) is mapped by the affine map ``M`` that turns the target's safety ellipse into
  the unit circle; the trajectory stays clear over ``[0, H]`` iff
  ``min_{t in [0,H]} |M r(t)| >= 1``.  An affine map preserves "the segment meets the ellipse",
  so this is exact for circles and ellipses alike (a circle of radius R is ``M = I / R``).

Ellipse geometry (paper §3.2, Eqs 13-16): the ellipse frame ``X_O O' Y_O`` has its origin at the
target and ``Y_O`` along the target's course; ``X_O`` then points to the target's starboard.  The
semi-axis across the course is ``a`` and along the course ``b`` (paper: a semi-minor, b semi-major).
See ``ellipse_semi_axes`` for how they follow from the hull size and the safety margin.
"""

from __future__ import annotations

import math

import numpy as np

from .frames import wrap_pi

__all__ = [
    "BEAM_PROXY_FRAC", "relative_cpa", "cone_angles_circle", "gamma_angle", "phi_angle",
    "in_cone", "linearised_delta_gamma", "escape_margin_eq12", "ellipse_semi_axes",
    "ellipse_rotation", "to_ellipse_frame", "from_ellipse_frame", "ellipse_tangent_points",
    "cone_angles_ellipse", "ellipse_scale_matrix", "exact_min_clearance",
]

#: Beam proxy when a target reports a length but no beam: beam = 0.16 * length (L/B ~ 6, a typical
#: merchant/fishing hull ratio; AIS normally reports both, this only covers a missing beam).
BEAM_PROXY_FRAC = 0.16


# --------------------------------------------------------------------------- circle model (§3.1)


def relative_cpa(Lx, Ly, wx, wy):
    """Closest point of approach of the straight relative motion (unbounded time).

    ``tcpa = (L . w) / |w|^2`` (s, negative = CPA in the past), ``dcpa = |L - w tcpa|`` (m).
    Zero relative velocity: ``tcpa = 0`` and ``dcpa = |L|`` (the range never changes).
    Works elementwise on broadcastable arrays.
    """
    Lx, Ly, wx, wy = (np.asarray(a, dtype=float) for a in (Lx, Ly, wx, wy))
    ww = wx * wx + wy * wy
    dot = Lx * wx + Ly * wy
    with np.errstate(divide="ignore", invalid="ignore"):
        tcpa = np.where(ww > 0.0, dot / np.where(ww > 0.0, ww, 1.0), 0.0)
    dx = Lx - wx * tcpa
    dy = Ly - wy * tcpa
    return np.hypot(dx, dy), tcpa


def cone_angles_circle(Lx, Ly, radius_m):
    """``theta = angle(X, L)`` and ``mu = asin(R / |L|)`` of the circle model (paper §3.1, Fig 2).

    Inside the circle (``|L| <= R``) the cone is the whole half-plane toward the target:
    ``mu = pi/2`` (documented extension; the paper does not define it).
    """
    Lx, Ly = np.asarray(Lx, dtype=float), np.asarray(Ly, dtype=float)
    rng = np.hypot(Lx, Ly)
    theta = np.arctan2(Ly, Lx)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(rng > 0.0, radius_m / np.where(rng > 0.0, rng, 1.0), np.inf)
    mu = np.where(ratio >= 1.0, math.pi / 2.0, np.arcsin(np.clip(ratio, 0.0, 1.0)))
    return theta, mu


def gamma_angle(Lx, Ly, wx, wy):
    """``gamma = angle(L_UO, v_UO)`` in ``[-pi, pi)``, anticlockwise positive (paper Eq 2, as a
    signed angle; Eq 2's arctan of ``v_UO^U / v_UO^O`` is its tangent)."""
    return wrap_pi(np.arctan2(wy, wx) - np.arctan2(Ly, Lx))


def phi_angle(vx_own, vy_own, wx, wy):
    """``phi = angle(v_UO, v_U)`` in ``[-pi, pi)`` (paper Eq 10:
    ``v_O sin(beta - alpha) = v_UO sin(phi)``, ``v_U - v_O cos(alpha - beta) = v_UO cos(phi)``)."""
    return wrap_pi(np.arctan2(vy_own, vx_own) - np.arctan2(wy, wx))


def in_cone(gamma, mu1, mu2=None):
    """Paper cone test (§3.1, Eq 12 preamble): the relative velocity direction lies in
    ``(theta - mu2, theta + mu1)``, i.e. ``-mu2 < gamma < mu1`` (circle: ``mu1 = mu2 = mu``).
    Infinite horizon; the exact, horizon-bounded test is ``exact_min_clearance``."""
    mu2 = mu1 if mu2 is None else mu2
    return (gamma > -np.asarray(mu2)) & (gamma < np.asarray(mu1))


def linearised_delta_gamma(own_speed_mps, phi, rel_speed_mps, delta_speed_mps, delta_alpha_rad):
    """First-order change of ``gamma`` (paper Eq 11):
    ``d_gamma = sin(phi)/v_UO * d_v_U + v_U cos(phi)/v_UO * d_alpha``.

    ``delta_alpha_rad`` is a *paper* (anticlockwise) alteration: pass ``-delta_course`` for a
    compass alteration.  Zero relative speed gives ``nan`` (the cone direction is undefined).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(rel_speed_mps > 0.0, 1.0 / np.where(rel_speed_mps > 0.0, rel_speed_mps, 1.0), np.nan)
    return (np.sin(phi) * delta_speed_mps + own_speed_mps * np.cos(phi) * delta_alpha_rad) * inv


def escape_margin_eq12(gamma, delta_gamma, mu1, mu2, side_sign=None):
    """Margin of the escape constraint (paper Eq 12 circle, Eq 17/24 ellipse); ``>= 0`` = satisfied.

    Eq 12: ``gamma >= 0 -> d_gamma >= mu1 - gamma``; ``gamma < 0 -> d_gamma <= -mu2 - gamma``.
    ``side_sign`` (optional, per target) overrides the paper's choice of branch by ``sign(gamma)``:
    ``+1`` forces the anticlockwise branch (relative velocity passes left of the cone: the target
    stays on the own ship's *starboard* side), ``-1`` the clockwise branch (target on the *port*
    side, the COLREGS Rule 14/15 pass), ``0`` keeps the paper's rule.
    """
    gamma = np.asarray(gamma, dtype=float)
    g_new = gamma + delta_gamma
    up = g_new - mu1            # anticlockwise branch: gamma + d_gamma >= mu1
    down = -mu2 - g_new         # clockwise branch:     gamma + d_gamma <= -mu2
    paper_up = gamma >= 0.0
    if side_sign is None:
        return np.where(paper_up, up, down)
    s = np.asarray(side_sign)
    use_up = np.where(s > 0, True, np.where(s < 0, False, paper_up))
    return np.where(use_up, up, down)


# --------------------------------------------------------------------------- ellipse model (§3.2)


def ellipse_semi_axes(length_m, beam_m, margin_m):
    """Semi-axes ``(a_across, b_along)`` of a target's safety ellipse (paper §3.2).

    ``a = beam/2 + margin`` across the target's course, ``b = length/2 + margin`` along it
    (the hull's bounding ellipse grown by the safety margin on every side).  A target of unknown
    size (``length = 0``) is a circle of radius ``margin`` (the paper's circle model); a length
    without a beam uses ``beam = BEAM_PROXY_FRAC * length``.  The margin is the clearance the
    own ship's reference point keeps from the target's hull (choose it to include the own
    ship's half-length); the AIS reference point is taken as the hull centre.
    """
    length_m = np.asarray(length_m, dtype=float)
    beam_m = np.asarray(beam_m, dtype=float)
    beam_eff = np.where((beam_m <= 0.0) & (length_m > 0.0), BEAM_PROXY_FRAC * length_m, beam_m)
    return beam_eff / 2.0 + margin_m, length_m / 2.0 + margin_m


def ellipse_rotation(target_alpha_rad):
    """``R_O`` of paper Eq 14 with ``theta_LO = beta - pi/2`` (so that ``Y_O`` is along the
    target's course ``beta``, a paper angle): ``R_O = [[cos t, sin t], [-sin t, cos t]]``.
    Returns the four entries ``(r00, r01, r10, r11)`` (arrays broadcast with the input)."""
    t = np.asarray(target_alpha_rad, dtype=float) - math.pi / 2.0
    c, s = np.cos(t), np.sin(t)
    return c, s, -s, c


def to_ellipse_frame(px, py, ox, oy, target_alpha_rad):
    """Paper Eq 13: ``USV_Obs = R_O (USV_C - Obs_C)`` -- a global point ``p`` in the ellipse frame
    of a target at ``o`` with paper course ``beta``."""
    r00, r01, r10, r11 = ellipse_rotation(target_alpha_rad)
    dx, dy = np.asarray(px) - ox, np.asarray(py) - oy
    return r00 * dx + r01 * dy, r10 * dx + r11 * dy


def from_ellipse_frame(xe, ye, ox, oy, target_alpha_rad):
    """Paper Eq 16: ``T = R_O^{-1} T_Obs + Obs_C`` (``R_O`` is orthogonal: inverse = transpose)."""
    r00, r01, r10, r11 = ellipse_rotation(target_alpha_rad)
    return r00 * xe + r10 * ye + ox, r01 * xe + r11 * ye + oy


def ellipse_tangent_points(x0, y0, a, b):
    """Tangent points from ``(x0, y0)`` (ellipse frame) to ``x^2/a^2 + y^2/b^2 = 1`` (paper Eq 15).

    Solves the ellipse equation together with the polar (tangent) line
    ``x x0 / a^2 + y y0 / b^2 = 1`` exactly: in the scaled coordinates ``u = x/a``, ``v = y/b``
    the ellipse is the unit circle, and with ``d2 = u0^2 + v0^2``, ``s = sqrt(d2 - 1)``:
    ``(u, v) = ((u0 -+ v0 s)/d2, (v0 +- u0 s)/d2)``.
    Returns ``(x1, y1, x2, y2)``; a point inside or on the ellipse gives NaNs (no tangents).
    """
    x0, y0 = np.asarray(x0, dtype=float), np.asarray(y0, dtype=float)
    u0, v0 = x0 / a, y0 / b
    d2 = u0 * u0 + v0 * v0
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.sqrt(np.where(d2 > 1.0, d2 - 1.0, np.nan))
        u1, v1 = (u0 - v0 * s) / d2, (v0 + u0 * s) / d2
        u2, v2 = (u0 + v0 * s) / d2, (v0 - u0 * s) / d2
    return a * u1, b * v1, a * u2, b * v2


def cone_angles_ellipse(Lx, Ly, target_alpha_rad, a, b):
    """``theta``, ``mu1`` (anticlockwise half-angle), ``mu2`` (clockwise half-angle) and
    ``inside`` of the ellipse model (paper §3.2, Eqs 13-17).

    The own ship is at ``-L`` from the target.  Tangent points come from Eq 15 in the ellipse
    frame and are mapped back by Eq 16; ``mu1``/``mu2`` are the angles from ``L`` to the two
    tangent lines.  Inside the ellipse ``mu1 = mu2 = pi/2`` (the whole half-plane toward the
    target is forbidden; documented extension).
    """
    Lx, Ly = np.asarray(Lx, dtype=float), np.asarray(Ly, dtype=float)
    theta = np.arctan2(Ly, Lx)
    # own ship in the ellipse frame (Eq 13), target at the origin
    xo, yo = to_ellipse_frame(-Lx, -Ly, 0.0, 0.0, target_alpha_rad)
    x1, y1, x2, y2 = ellipse_tangent_points(xo, yo, a, b)
    inside = ~((xo / a) ** 2 + (yo / b) ** 2 > 1.0)
    # back to the global frame (Eq 16) relative to the own ship: T - p_own = T_global + L
    g1x, g1y = from_ellipse_frame(x1, y1, Lx, Ly, target_alpha_rad)
    g2x, g2y = from_ellipse_frame(x2, y2, Lx, Ly, target_alpha_rad)
    d1 = wrap_pi(np.arctan2(g1y, g1x) - theta)
    d2 = wrap_pi(np.arctan2(g2y, g2x) - theta)
    mu1 = np.where(inside, math.pi / 2.0, np.maximum(d1, d2))
    mu2 = np.where(inside, math.pi / 2.0, -np.minimum(d1, d2))
    return theta, mu1, mu2, inside


def ellipse_scale_matrix(target_alpha_rad, a, b):
    """Affine map ``M = diag(1/a, 1/b) R_O`` (Eq 14 then scaling): global offsets from the target
    -> coordinates in which the safety ellipse is the unit circle.  Returns ``(m00, m01, m10, m11)``."""
    r00, r01, r10, r11 = ellipse_rotation(target_alpha_rad)
    return r00 / a, r01 / a, r10 / b, r11 / b


def exact_min_clearance(q0x, q0y, qwx, qwy, horizon_s):
    """Exact clearance over the horizon in ellipse-scaled units.

    ``q0`` = own position relative to the target mapped by ``M``, ``qw`` = relative velocity mapped
    by ``M``.  Returns ``(dmin, t_star)`` with ``dmin = min_{t in [0, H]} |q0 + qw t|`` (``>= 1``
    = clear of the safety circle/ellipse over the horizon) and ``t_star`` its argmin.  For a circle
    of radius R, ``dmin * R`` is the exact horizon-clamped DCPA in metres.
    """
    ww = qwx * qwx + qwy * qwy
    dot = q0x * qwx + q0y * qwy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(ww > 0.0, -dot / np.where(ww > 0.0, ww, 1.0), 0.0)
    t = np.clip(t, 0.0, horizon_s)
    dx = q0x + qwx * t
    dy = q0y + qwy * t
    return np.sqrt(dx * dx + dy * dy), t
