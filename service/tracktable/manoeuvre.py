"""Manoeuvring AIS targets (:mod:`service.tracks`): is a vessel altering course or speed, as her recent
reports say, and how fast may her true position leave the constant-velocity dead reckoning from her
last report?  Pure functions over plain floats; no clock, no table.

Why.  A track is dead-reckoned on its last report's COG and SOG (:mod:`service.tracktable.views`).
For a vessel going straight that is the best estimate, and the region grows only once a report is
overdue.  For a vessel caught mid-turn it is wrong from the first second: a class B vessel (one
report every 30 s, ITU-R M.1371 Table 1) seen 9 deg into a 38 deg turn was dead-reckoned 90 m from
where she went (campaign case random-0-0336, docs/decision.md).  A mariner treats a vessel that is
altering as one whose next position is uncertain until she steadies; so does this table.

The evidence (``manoeuvre_evidence``).  A report's COG and SOG are compared with those of the same
source's earlier reports within ``WINDOW_S`` (so a slow turn is seen across several class A reports
2-10 s apart, and a class B vessel's turn between two reports 30 s apart).  She is manoeuvring when
a course change exceeds the COG gate or a speed change exceeds the SOG gate:

- COG gate ``max(COG_GATE_MIN_DEG, GATE_SIGMAS * sqrt(2) * SOG_SIGMA_MPS / v)``: the COG of a
  GNSS velocity with per-axis noise ``SOG_SIGMA_MPS`` at speed ``v`` has a standard deviation of
  about ``SOG_SIGMA_MPS / v`` rad, and a difference of two of them ``sqrt(2)`` times that.  Measured
  on the bundled real AIS (``../shared/data/ais``, 505 consecutive report pairs of 128 vessels, see
  docs/tracks.md): above 5 kn the largest course difference between consecutive reports is 6.7 deg
  (95th percentile 1.4-3.2 deg); at 2-5 kn 6.3 deg apart from one 56 deg real alteration.  The
  gate is 8 deg at >= 5.9 kn and widens below (13 deg at 3.7 kn).  Below ``MIN_SPEED_MPS`` the
  COG says nothing (no turn evidence; a speed change still counts).
- SOG gate ``max(SOG_GATE_MIN_MPS, SOG_GATE_FRACTION * v)``: the same data's largest SOG change
  between consecutive reports of a steady vessel is 0.5 kn (0.26 m/s).

The growth (``manoeuvre_growth_mps``).  A vessel seen altering course may go on to alter by up to
``turn_rad`` more than her report says (default 30 deg: the alteration Rule 8(b) calls readily
apparent), either way; a straight run at ``v`` on a course ``turn_rad`` off the reckoned one leaves
it at ``2 v sin(turn_rad / 2)`` (the chord).  A vessel seen changing speed may go on: speeding up, by as
much again (``dv`` per second); slowing, down to a stop (her reckoning at the reported speed ``v``
overshoots by at most ``v`` per second - a vessel seen stopped does not grow).  The region grows at the larger of the two from the report time
(no grace), and at the table's usual rate once the report is overdue.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

WINDOW_S = 40.0
"""Reports this recent are compared with the latest one: longer than a class B vessel's 30 s
reporting interval (ITU-R M.1371 Table 1), so her previous report is in it."""

HISTORY_MAX = 24
"""At most this many earlier reports are kept per source (a class A vessel at 2 s for 40 s: 20)."""

MIN_SPEED_MPS = 1.0
"""Below this (about 2 kn) a COG is not evidence of a turn: in the bundled real AIS, vessels below
1 kn step their COG by up to 125 deg between consecutive reports (95th percentile 18 deg)."""

COG_GATE_MIN_DEG = 8.0
SOG_SIGMA_MPS = 0.1
GATE_SIGMAS = 3.0
SOG_GATE_MIN_MPS = 0.5
SOG_GATE_FRACTION = 0.1

DEFAULT_TURN_DEG = 30.0


def cog_gate_rad(speed_mps: float) -> float:
    """The course change (rad) beyond which two COGs at ``speed_mps`` are a turn, not noise."""
    noise = GATE_SIGMAS * math.sqrt(2.0) * SOG_SIGMA_MPS / max(speed_mps, 1e-9)
    return max(math.radians(COG_GATE_MIN_DEG), noise)


def sog_gate_mps(speed_mps: float) -> float:
    """The speed change beyond which two SOGs are a change of speed, not noise."""
    return max(SOG_GATE_MIN_MPS, SOG_GATE_FRACTION * speed_mps)


def _angle_diff(a_rad: float, b_rad: float) -> float:
    return abs((a_rad - b_rad + math.pi) % (2.0 * math.pi) - math.pi)


def manoeuvre_evidence(history: Iterable[tuple[float, float, float]], report_s: float, course_rad: float,
                       speed_mps: float) -> tuple[float, float]:
    """(course change rad, speed change m/s) of the report ``(report_s, course_rad, speed_mps)``
    beyond the gates, against the earlier reports ``history`` (``(report_s, course_rad,
    speed_mps)``) within ``WINDOW_S`` before it; (0, 0) when every change is within the gates.
    The course change is the largest one (a magnitude); it counts only where both reports are at
    >= ``MIN_SPEED_MPS``.  The speed change is the largest in magnitude, signed (report minus
    earlier: < 0 slowing; of a slowing and a speeding-up change as large, the slowing one)."""
    turn = dv = 0.0
    for t_s, c_rad, v_mps in history:
        age = report_s - t_s
        if not (0.0 < age <= WINDOW_S):
            continue
        slow = min(v_mps, speed_mps)
        if slow >= MIN_SPEED_MPS:
            d = _angle_diff(course_rad, c_rad)
            if d > cog_gate_rad(slow):
                turn = max(turn, d)
        s = speed_mps - v_mps
        # the largest change; of two as large, the slowing one (whatever the reports' order)
        if abs(s) > sog_gate_mps(max(v_mps, speed_mps)) and (abs(s) > abs(dv) or (abs(s) == abs(dv) and s < dv)):
            dv = s
    return turn, dv


def manoeuvre_growth_mps(history: Iterable[tuple[float, float, float]], report_s: float, course_rad: float,
                         speed_mps: float, turn_rad: float = math.radians(DEFAULT_TURN_DEG)) -> float:
    """How fast (m/s) the region of a vessel reported at ``(report_s, course_rad, speed_mps)`` grows
    from the report time, given her earlier reports ``history``: 0 when she is not manoeuvring
    (or ``turn_rad`` is 0: the model is off), else the larger of ``2 v sin(turn_rad / 2)`` (she is
    turning; ``v`` the fastest she reported in the window) and her speed change going on: as much
    again when she is speeding up; when slowing, down to a stop (her reported speed: the reckoning
    overshoots her by at most that per second)."""
    if turn_rad <= 0.0:
        return 0.0
    hist = list(history)
    turn, dv = manoeuvre_evidence(hist, report_s, course_rad, speed_mps)
    if turn == 0.0 and dv == 0.0:
        return 0.0
    growth = dv if dv > 0.0 else (speed_mps if dv < 0.0 else 0.0)
    if turn > 0.0:
        v = max([speed_mps] + [v for t, _, v in hist if 0.0 < report_s - t <= WINDOW_S])
        growth = max(growth, 2.0 * v * math.sin(min(turn_rad, math.pi) / 2.0))
    return growth


def updated_history(history: tuple[tuple[float, float, float], ...], report_s: float, course_rad: float,
                    speed_mps: float, now_s: float) -> tuple[tuple[float, float, float], ...]:
    """``history`` with the report ``(report_s, course_rad, speed_mps)`` appended, keeping the
    reports within ``WINDOW_S`` before ``now_s`` (at most ``HISTORY_MAX``, the newest)."""
    kept = tuple(h for h in history if 0.0 <= now_s - h[0] <= WINDOW_S)
    return (kept + ((report_s, course_rad, speed_mps),))[-HISTORY_MAX:]
