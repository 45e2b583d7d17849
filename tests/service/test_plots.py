"""The report's plots: one identity per target (service id matched to ground truth by MMSI), the
chart cropped to the encounter, course hidden while the boat is (nearly) stopped, snapshot instants."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from service.plots import (
    _OWN, _PALETTE, _STEER, CROP_RANGE_M, TICK_S, _course, _instants, _time_ticks, _Tracks, plot_course_speed,
    plot_trajectories,
)


def _run(n: int = 200):
    """Own ship north at 5 m/s; T1 head-on (MMSI 1); FAR (MMSI 2) 3 km east the whole time."""
    decisions, truth = [], []
    for i in range(n):
        t = i * 1.0
        state = "avoid" if 40 <= i < 80 else "resuming" if i == 80 else "transit"
        decisions.append({
            "t_s": t, "state": state, "safety_radius_m": 50.0,
            "own": {"east_m": 0.0, "north_m": 5.0 * t, "course_deg": 0.0, "speed_mps": 5.0, "heading_deg": 0.0},
            "targets": [{"id": "mmsi:1", "east_m": 10.0, "north_m": 1000.0 - 5.0 * t, "course_deg": 180.0},
                        {"id": "mmsi:2", "east_m": 3000.0, "north_m": 5.0 * t, "course_deg": 0.0}],
            "decision": {"course_deg": 30.0 if state == "avoid" else 0.0, "speed_mps": 5.0},
            "commanded": {"course_deg": 30.0, "speed_mps": 5.0} if state == "avoid" else None})
        sog = 0.2 if i > 180 else 5.0
        truth.append({"t_s": t, "own": {"east_m": 0.0, "north_m": 5.0 * t, "heading_deg": 0.0,
                                        "cog_deg": 170.0 if i > 180 else 0.0, "sog_mps": sog},
                      "targets": [{"name": "T1", "mmsi": 1, "east_m": 10.0, "north_m": 1000.0 - 5.0 * t,
                                   "course_deg": 180.0},
                                  {"name": "FAR", "mmsi": 2, "east_m": 3000.0, "north_m": 5.0 * t,
                                   "course_deg": 0.0}]})
    return SimpleNamespace(decisions=decisions, truth=truth)


def test_one_name_and_colour_per_target_and_crop():
    tr = _Tracks(_run(), (0.0, 0.0), 0.0)
    assert tr.keys == [1, 2]                                   # service "mmsi:1" and truth MMSI 1 are one
    assert tr.names[1] == "T1 (1)" and len({tr.colour[1], tr.colour[2]}) == 2
    x0, x1, y0, y1 = tr.extent()
    assert x1 < 3000.0 - CROP_RANGE_M / 2                      # the far target is clipped, not scaled in
    assert y0 < 0.0 and y1 > 995.0                             # the whole own track is in


def test_course_hidden_when_slow_and_instants():
    assert math.isnan(_course(170.0, 0.2)) and _course(350.0, 5.0) == pytest.approx(-10.0)
    run = _run()
    labels = [label for _, label in _instants(run, _Tracks(run, (0.0, 0.0), 0.0))]
    assert labels[0] == "takeover" and "hand-back" in labels and len(labels) <= 4
    assert any(label.startswith("closest") for label in labels)


def test_plots_are_written(tmp_path):
    run = _run()
    for p in (plot_trajectories(run, tmp_path / "t.png", (0.0, 0.0), 0.0),
              plot_course_speed(run, tmp_path / "c.png", 0.0)):
        assert p.stat().st_size > 10_000


def test_time_marks_every_30_s_and_own_ship_distinct():
    marks, labels = [], []

    class Ax:
        def plot(self, x, y, *a, **k):
            marks.append((x, y, k.get("color")))

        def annotate(self, text, *a, **k):
            labels.append(text)

    # a track from t = 7 s to 100 s, north at 5 m/s: marks at 30, 60, 90 s (not at its start)
    pts = [(7.0 + 0.2 * i, 0.0, 5.0 * (7.0 + 0.2 * i)) for i in range(466)]
    _time_ticks(Ax(), pts, "tab:blue", label=True)
    assert TICK_S == 30.0
    assert [round(y / 5.0) for _, y, _ in marks] == [30, 60, 90] and labels == ["30s", "60s", "90s"]
    assert {c for *_, c in marks} == {"tab:blue"}
    # the own ship and the steered stretch have colours no target gets
    assert _OWN not in _PALETTE and _STEER not in _PALETTE and _OWN != _STEER
