"""Ground-truth motion measures for the evaluator (``campaign.score``), pure numpy: the leg sailed and
the course deviation from it, CPA series, the course swings, the first action after an onset and
Rule 15's bow crossing.  The quantities are defined in ``campaign.score``'s docstring."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from campaign.truth import GroundTruth

if TYPE_CHECKING:
    from campaign.score import ScoreSettings

TWO_PI = 2.0 * math.pi


def wrap_pi(a):
    return (np.asarray(a) + math.pi) % TWO_PI - math.pi


def leg_geometry(gt: GroundTruth, s: ScoreSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample: the leg index being sailed, cross-track error (+ starboard) and course deviation
    (+ starboard; NaN where it is not defined)."""
    wps = np.asarray(gt.waypoints, float)
    n = len(gt.t_s)
    leg = np.zeros(n, int)
    xte = np.zeros(n)
    dev = np.full(n, np.nan)
    if len(wps) < 2:
        return leg, xte, dev
    a, b = wps[:-1], wps[1:]
    d = b - a
    length = np.hypot(d[:, 0], d[:, 1])
    brg = np.arctan2(d[:, 1], d[:, 0])
    j = 0
    aligning = True          # also at the start: a boat that starts off the first leg turns onto it
    done_t = gt.t_mission_complete_s
    for i in range(n):
        p = np.array([gt.north_m[i], gt.east_m[i]])
        while j < len(a) - 1:
            along = float(np.dot(p - a[j], d[j]) / max(length[j], 1e-9))
            if along >= length[j] - gt.wp_radius_m or math.hypot(*(p - b[j])) <= gt.wp_radius_m:
                j += 1
                aligning = True
            else:
                break
        leg[i] = j
        r = p - a[j]
        xte[i] = (d[j, 0] * r[1] - d[j, 1] * r[0]) / max(length[j], 1e-9)
        if gt.sog_mps[i] < s.min_sog_mps or (done_t is not None and gt.t_s[i] >= done_t):
            continue
        dv = float(wrap_pi(gt.cog_rad[i] - brg[j]))
        if aligning:
            if abs(dv) > math.radians(s.align_deg):
                continue
            aligning = False
        dev[i] = dv
    return leg, xte, dev


def cpa_series(gt: GroundTruth, tg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Range, TCPA and DCPA (constant velocity, ground truth) at every sample."""
    pn, pe = tg.north_m - gt.north_m, tg.east_m - gt.east_m
    vn = tg.speed_mps * np.cos(tg.course_rad) - gt.sog_mps * np.cos(gt.cog_rad)
    ve = tg.speed_mps * np.sin(tg.course_rad) - gt.sog_mps * np.sin(gt.cog_rad)
    v2 = vn * vn + ve * ve
    with np.errstate(invalid="ignore", divide="ignore"):
        tcpa = np.where(v2 > 1e-9, -(pn * vn + pe * ve) / np.maximum(v2, 1e-12), 0.0)
    dcpa = np.hypot(pn + vn * tcpa, pe + ve * tcpa)
    return np.hypot(pn, pe), tcpa, dcpa


def _intervals(mask: np.ndarray, t: np.ndarray, merge_gap_s: float) -> list[tuple[int, int]]:
    out: list[list[int]] = []
    idx = np.flatnonzero(mask)
    for i in idx:
        if out and (t[i] - t[out[-1][1]]) <= merge_gap_s:
            out[-1][1] = i
        else:
            out.append([i, i])
    return [(a, b) for a, b in out]


def _swings(dev: np.ndarray, t: np.ndarray, thr: float) -> list[tuple[float, int]]:
    """(start time, sign) of each swing of the course deviation beyond +-thr (alternating signs)."""
    out: list[tuple[float, int]] = []
    for i in range(len(dev)):
        x = dev[i]
        if not np.isfinite(x) or abs(x) <= thr:
            continue
        sg = 1 if x > 0 else -1
        if not out or out[-1][1] != sg:
            out.append((float(t[i]), sg))
    return out


def _onto_the_leg(dev, i0: int, i1: int, thr: float, overshoot: float) -> int:
    """Where, in ``[i0, i1]``, an action can begin when the onset falls while the boat is still coming
    onto its leg (no deviation defined at ``i0``: ``leg_geometry``'s alignment at the start or after a
    waypoint; or at rest, or the mission done: then no action is judged before it is defined again):
    past the alignment, and past the rest of that turn - while the course keeps turning
    the same way, towards the leg and on through it by up to ``overshoot`` (AUTO's intercept of the
    line; turning on beyond that is an alteration, from where it crossed the leg).  table3 starts
    at rest on 090 for a 060 leg and the threats are risks at once: its turn onto the leg is no
    alteration for them; the service's starboard turn after it is.  Otherwise ``i0``."""
    if np.isfinite(dev[i0]):
        return i0
    k = i0
    while k < i1 and not np.isfinite(dev[k]):
        k += 1
    if k >= i1 or not np.isfinite(dev[k + 1]) or dev[k] == 0.0:
        return k
    side0 = np.sign(dev[k])
    crossed = None
    while k < i1 and np.isfinite(dev[k + 1]) and np.sign(dev[k + 1] - dev[k]) == -side0:
        k += 1
        if crossed is None and np.sign(dev[k]) != side0:
            crossed = k
        if crossed is not None and abs(dev[k]) > overshoot:
            return crossed              # on through the leg beyond an intercept: an alteration from it
    # an overshoot beyond the leg (AUTO's intercept of the line) is part of that swing until it is back
    # within thr; growing again beyond it, it is an alteration from there
    while k < i1 and np.isfinite(dev[k + 1]) and abs(dev[k]) > thr:
        if np.sign(dev[k + 1]) != np.sign(dev[k]):
            return k + 1                # back across the leg at once: a swing to the other side begins
        if abs(dev[k + 1]) > abs(dev[k]):
            break
        k += 1
    return k


def _first_action(gt, s, dev, i0: int, i1: int):
    """(kind, index, side, observed_deg, speed_reduction) of the first action in [i0, i1] (from where
    the boat is on its leg: ``_onto_the_leg``)."""
    thr = math.radians(s.alter_detect_deg)
    i0 = _onto_the_leg(dev, i0, i1, thr, math.radians(s.align_deg))
    seg = dev[i0:i1 + 1]
    hit = np.flatnonzero(np.isfinite(seg) & (np.abs(np.nan_to_num(seg)) > thr))
    sog0 = float(gt.sog_mps[i0])
    sred = speed_hit = None
    if sog0 > s.min_sog_mps:
        sog = gt.sog_mps[i0:i1 + 1]
        sred = float(max(0.0, 1.0 - np.min(sog) / sog0))
        sh = np.flatnonzero(sog < sog0 * (1.0 - s.speed_detect_frac))
        speed_hit = i0 + int(sh[0]) if sh.size else None
    if hit.size:
        k = i0 + int(hit[0])
        sign = 1.0 if dev[k] > 0 else -1.0
        peak = 0.0
        for x in dev[k:]:                       # the first swing: until it turns back or ends
            if not np.isfinite(x):
                continue
            if x * sign < peak - math.radians(2.0) or x * sign < 0:
                break
            peak = max(peak, x * sign)
        if speed_hit is not None and speed_hit < k:
            return "speed", speed_hit, None, math.degrees(peak), sred
        return "course", k, "starboard" if sign > 0 else "port", math.degrees(peak), sred
    if speed_hit is not None:
        return "speed", speed_hit, None, 0.0, sred
    return "none", None, None, 0.0, sred


def bow_crossing_range_m(gt, tg, i0: int = 0, making_way_mps: float = 0.0) -> float | None:
    """Rule 15's "crossing ahead": the own ship crossing the target's course line *ahead* of her
    (between two samples, with her course of the first; from sample ``i0`` on) while she makes way
    (her speed over ground at the first sample >= ``making_way_mps``: Rule 15 is about two vessels
    *crossing*, and a vessel lying stopped has no course whose bow is crossed - random-0-0344,
    -0586 passed 295 and 133 m ahead of a give-way vessel that had stopped).  The range when it
    did (the bow crossing range; the least of several), or None if it never did.  A port-to-port
    pass of a vessel crossing at a broad angle ends with the own ship a little ahead of her beam at
    the CPA without ever crossing her bow; that is not crossing ahead."""
    dn = gt.north_m[i0:] - tg.north_m[i0:]
    de = gt.east_m[i0:] - tg.east_m[i0:]
    if dn.size < 2:
        return None
    sc, cc = np.sin(tg.course_rad[i0:-1]), np.cos(tg.course_rad[i0:-1])
    lat0 = -dn[:-1] * sc + de[:-1] * cc          # + = on her starboard side
    lat1 = -dn[1:] * sc + de[1:] * cc            # the next sample, same course line
    lon = dn[1:] * cc + de[1:] * sc              # + = ahead of her
    k = np.flatnonzero((np.sign(lat0) != np.sign(lat1)) & (lon > 0.0) & (tg.speed_mps[i0:-1] >= making_way_mps))
    return float(np.min(np.hypot(dn[1:][k], de[1:][k]))) if k.size else None
