"""Ground-truth records of a plant run (pure: writes to a text stream you pass in).

:class:`GroundTruthRecorder` is called after plant steps (``recorder.update()``, as often as you
like - each call updates the run statistics; a JSON line is written only when due at ``rate_hz`` of
sim time).  Each line (JSON Lines)::

    {"t_s", "mode", "custom_mode", "armed", "current_seq", "mission_complete",
     "own": {"north_m", "east_m", "lat_deg", "lon_deg", "heading_deg", "cog_deg", "sog_mps",
             "u_mps", "v_mps", "r_dps", "tau_u_n", "tau_r_nm"},
     "setpoint": {"course_deg" | null, "speed_mps", "yaw_rate_dps" | null, "thrust_enabled", "track"},
     "targets": [{"name", "mmsi", "north_m", "east_m", "course_deg", "speed_mps", "range_m",
                  "giving_way"}, ...]}

Angles are degrees in the log (an output edge), metres / m/s / s elsewhere.

:meth:`GroundTruthRecorder.summary` (end of run) gives, per target, the minimum centre-to-centre
separation from the own ship and its time, and ``collision = min_separation_m < safety_radius_m``
(the scenario's ``[scenario] safety_radius_m``; centre-to-centre, hull sizes not subtracted), the
number of separate intrusions and the time spent inside; plus the time at which the mission was
complete (the final waypoint reached; null if never), the own ship's path length over ground, the
sim duration and the number of plant steps.  Separations are evaluated at every ``update`` call, so
call it every step (or every few steps) for an exact minimum.
"""

from __future__ import annotations

import json
import math
from typing import Any, TextIO

from sim.plant import Plant


def _deg(x: float | None) -> float | None:
    return None if x is None else round(math.degrees(x) % 360.0, 3)


class GroundTruthRecorder:
    def __init__(self, plant: Plant, stream: TextIO | None = None, *, rate_hz: float | None = None) -> None:
        self.plant = plant
        self.stream = stream
        self.rate_hz = float(rate_hz if rate_hz is not None else plant.scenario.scenario.record_rate_hz)
        if not self.rate_hz > 0.0:
            raise ValueError("rate_hz must be > 0")
        self.safety_radius_m = plant.scenario.scenario.safety_radius_m
        self._next_t = 0.0
        self._last_pos: tuple[float, float] | None = None
        self.path_length_m = 0.0
        self.lines = 0
        self.t_mission_complete_s: float | None = None
        self._min: dict[int, tuple[float, float]] = {}
        self._inside: dict[int, bool] = {}
        self._intrusions: dict[int, int] = {}
        self._inside_s: dict[int, float] = {}
        self._last_t: float | None = None

    def update(self) -> dict[str, Any] | None:
        """Update statistics for the plant's current time; write (and return) a line if one is due."""
        p = self.plant
        own = p.own
        t = p.t_s
        dt = 0.0 if self._last_t is None else max(0.0, t - self._last_t)
        self._last_t = t
        if self._last_pos is not None:
            self.path_length_m += math.hypot(own.north_m - self._last_pos[0], own.east_m - self._last_pos[1])
        self._last_pos = (own.north_m, own.east_m)
        if self.t_mission_complete_s is None and p.autopilot.mission_complete:
            self.t_mission_complete_s = t
        targets = p.targets
        ranges = []
        for tg in targets:
            d = math.hypot(tg.north_m - own.north_m, tg.east_m - own.east_m)
            ranges.append(d)
            best = self._min.get(tg.mmsi)
            if best is None or d < best[0]:
                self._min[tg.mmsi] = (d, t)
            inside = d < self.safety_radius_m
            if inside and not self._inside.get(tg.mmsi, False):
                self._intrusions[tg.mmsi] = self._intrusions.get(tg.mmsi, 0) + 1
            if inside:
                self._inside_s[tg.mmsi] = self._inside_s.get(tg.mmsi, 0.0) + dt
            self._inside[tg.mmsi] = inside
        if t + 1e-9 < self._next_t:
            return None
        self._next_t = t + 1.0 / self.rate_hz
        ap = p.autopilot
        sp = ap.setpoint
        line = {
            "t_s": round(t, 3),
            "mode": ap.mode,
            "custom_mode": ap.custom_mode,
            "armed": ap.armed,
            "current_seq": ap.current_seq,
            "mission_complete": ap.mission_complete,
            "own": {
                "north_m": round(own.north_m, 3), "east_m": round(own.east_m, 3),
                "lat_deg": round(own.lat_deg, 8), "lon_deg": round(own.lon_deg, 8),
                "heading_deg": _deg(own.heading_rad), "cog_deg": _deg(own.cog_rad),
                "sog_mps": round(own.sog_mps, 3), "u_mps": round(own.u_mps, 3), "v_mps": round(own.v_mps, 3),
                "r_dps": round(math.degrees(own.r_rps), 3),
                "tau_u_n": round(own.tau_u_n, 1), "tau_r_nm": round(own.tau_r_nm, 1),
            },
            "setpoint": {
                "course_deg": _deg(sp.course_rad), "speed_mps": round(sp.speed_mps, 3),
                "yaw_rate_dps": None if sp.yaw_rate_rps is None else round(math.degrees(sp.yaw_rate_rps), 3),
                "thrust_enabled": sp.thrust_enabled, "track": sp.track,
            },
            "targets": [
                {"name": tg.name, "mmsi": tg.mmsi, "north_m": round(tg.north_m, 3), "east_m": round(tg.east_m, 3),
                 "course_deg": _deg(tg.course_rad), "speed_mps": round(tg.speed_mps, 3),
                 "range_m": round(r, 2), "giving_way": tg.giving_way}
                for tg, r in zip(targets, ranges)
            ],
        }
        if self.stream is not None:
            self.stream.write(json.dumps(line, separators=(",", ":")) + "\n")
        self.lines += 1
        return line

    def summary(self) -> dict[str, Any]:
        """End-of-run summary (see the module docstring)."""
        p = self.plant
        per_target = []
        for tg in p.targets:
            d, t = self._min.get(tg.mmsi, (math.inf, None))
            per_target.append({
                "name": tg.name, "mmsi": tg.mmsi,
                "min_separation_m": None if not math.isfinite(d) else round(d, 2),
                "t_min_separation_s": None if t is None else round(t, 2),
                "collision": bool(d < self.safety_radius_m),
                "intrusions": self._intrusions.get(tg.mmsi, 0),
                "time_inside_safety_radius_s": round(self._inside_s.get(tg.mmsi, 0.0), 2),
            })
        return {
            "scenario": p.scenario.scenario.name,
            "safety_radius_m": self.safety_radius_m,
            "collision_definition": "centre-to-centre separation < scenario.safety_radius_m",
            "duration_s": round(p.t_s, 3),
            "steps": p.steps,
            "collisions": sum(1 for x in per_target if x["collision"]),
            "targets": per_target,
            "mission_complete": p.autopilot.mission_complete,
            "time_to_final_waypoint_s": None if self.t_mission_complete_s is None else round(self.t_mission_complete_s, 2),
            "path_length_m": round(self.path_length_m, 2),
            "final_mode": p.autopilot.mode,
        }

    def write_summary(self, stream: TextIO) -> dict[str, Any]:
        s = self.summary()
        stream.write(json.dumps(s, indent=2) + "\n")
        return s
