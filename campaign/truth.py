"""Ground truth of one run, as another vessel sees it: where every hull was, and what the autopilot did.

:class:`GroundTruth` is what the evaluator (:mod:`campaign.score`) scores.  It holds nothing the
avoidance service computed: positions, course and speed over ground of the own ship and of every
target (sampled in time), the autopilot's mode (GUIDED = the service has the helm) and the mission
it was flying.  Any autopilot's run can be scored once it is in this form:

* :meth:`GroundTruth.from_truth_jsonl` - the SITL plant's ``truth.jsonl`` (``make demo``, full mode);
  a log recorded from a real ArduPilot (GLOBAL_POSITION_INT + HEARTBEAT + the AIS targets) converts
  to the same JSON lines;
* :class:`TruthSampler` - sampled in process from the plant (lockstep mode).

Units: SI, compass courses in radians (clockwise from north), positions in metres north/east of
the scenario's origin.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class TargetTruth:
    name: str
    mmsi: int
    north_m: np.ndarray
    east_m: np.ndarray
    course_rad: np.ndarray
    speed_mps: np.ndarray
    length_m: float = 20.0
    beam_m: float = 5.0


@dataclass(frozen=True)
class GroundTruth:
    """Sampled ground truth of one run (arrays share the time base ``t_s``)."""

    name: str
    t_s: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray
    cog_rad: np.ndarray
    sog_mps: np.ndarray
    mode: tuple[str, ...]
    targets: tuple[TargetTruth, ...]
    waypoints: tuple[tuple[float, float], ...]       # the mission, start position first
    safety_radius_m: float
    duration_s: float
    cruise_speed_mps: float = 5.0
    wp_radius_m: float = 5.0
    t_mission_complete_s: float | None = None
    meta: dict = field(default_factory=dict)

    # ------------------------------------------------------------------------------ loaders
    @classmethod
    def from_truth_jsonl(cls, path: str | Path, scenario: Any) -> "GroundTruth":
        """The plant's ``truth.jsonl`` plus the scenario it ran (for the mission and the hulls)."""
        rows = [json.loads(ln) for ln in Path(path).read_text(encoding="utf-8").splitlines() if ln.strip()]
        if not rows:
            raise ValueError(f"{path}: no ground-truth lines")
        t = np.array([r["t_s"] for r in rows], float)
        own = [r["own"] for r in rows]
        mode = tuple(str(r.get("mode", "")) for r in rows)
        done = next((r["t_s"] for r in rows if r.get("mission_complete")), None)
        dims = {tc.mmsi: (tc.length_m, tc.beam_m) for tc in scenario.targets}
        names = {tc.mmsi: tc.name for tc in scenario.targets}
        mmsis = [tg["mmsi"] for tg in rows[0]["targets"]]
        targets = []
        for i, mmsi in enumerate(mmsis):
            tr = [r["targets"][i] for r in rows]
            ln, bm = dims.get(mmsi, (20.0, 5.0))
            targets.append(TargetTruth(
                names.get(mmsi, str(mmsi)), int(mmsi), np.array([x["north_m"] for x in tr], float),
                np.array([x["east_m"] for x in tr], float),
                np.radians(np.array([x["course_deg"] for x in tr], float)),
                np.array([x["speed_mps"] for x in tr], float), ln, bm))
        return cls.with_scenario(
            scenario, t_s=t, north_m=np.array([o["north_m"] for o in own], float),
            east_m=np.array([o["east_m"] for o in own], float),
            cog_rad=np.radians(np.array([o["cog_deg"] for o in own], float)),
            sog_mps=np.array([o["sog_mps"] for o in own], float), mode=mode, targets=tuple(targets),
            t_mission_complete_s=done)

    @classmethod
    def with_scenario(cls, scenario: Any, **arrays: Any) -> "GroundTruth":
        own = scenario.own_ship
        wps = ((own.north_m, own.east_m),) + tuple((w.north_m, w.east_m) for w in own.waypoints)
        info = scenario.scenario
        return cls(name=info.name, waypoints=wps, safety_radius_m=info.safety_radius_m,
                   duration_s=info.duration_s, cruise_speed_mps=own.cruise_speed_mps,
                   wp_radius_m=own.wp_radius_m, **arrays)

    # ------------------------------------------------------------------------------ storage
    def save_npz(self, path: str | Path) -> None:
        """Keep the ground truth, every sample and the autopilot's mode by name, so that
        ``campaign report --rescore`` gives the scores the run gave (``score_run`` of this object).
        (Sessions before 20 kept every 0.5 s and only "GUIDED or not": re-scored, 9 of 1,064 runs
        read as never handed back instead of 5 - the last samples, after the hand-back, were dropped.)"""
        f = lambda a: np.asarray(a, float)                                     # noqa: E731
        modes = sorted(set(self.mode))
        code = {m: i for i, m in enumerate(modes)}
        arrays = {"t_s": f(self.t_s), "north_m": f(self.north_m), "east_m": f(self.east_m),
                  "cog_rad": f(self.cog_rad), "sog_mps": f(self.sog_mps),
                  "mode_code": np.array([code[m] for m in self.mode], np.uint8 if len(modes) < 256 else np.int32)}
        for k, tg in enumerate(self.targets):
            arrays[f"tg{k}"] = np.stack([f(tg.north_m), f(tg.east_m), f(tg.course_rad), f(tg.speed_mps)])
        head = {"name": self.name, "waypoints": self.waypoints, "safety_radius_m": self.safety_radius_m,
                "duration_s": self.duration_s, "cruise_speed_mps": self.cruise_speed_mps,
                "wp_radius_m": self.wp_radius_m, "t_mission_complete_s": self.t_mission_complete_s,
                "modes": modes, "targets": [[tg.name, tg.mmsi, tg.length_m, tg.beam_m] for tg in self.targets]}
        np.savez_compressed(path, header=np.array(json.dumps(head)), **arrays)

    @classmethod
    def load_npz(cls, path: str | Path) -> "GroundTruth":
        """``save_npz``'s file; one written before session 20 (every 0.5 s, ``guided`` flags) loads
        with its modes as GUIDED / AUTO."""
        z = np.load(path)
        head = json.loads(str(z["header"]))
        targets = tuple(TargetTruth(nm, int(mm), *z[f"tg{k}"], ln, bm)
                        for k, (nm, mm, ln, bm) in enumerate(head["targets"]))
        if "mode_code" in z:
            names = head["modes"]
            mode = tuple(names[int(c)] for c in z["mode_code"])
        else:
            mode = tuple("GUIDED" if g else "AUTO" for g in z["guided"])
        return cls(name=head["name"], t_s=z["t_s"], north_m=z["north_m"], east_m=z["east_m"],
                   cog_rad=z["cog_rad"], sog_mps=z["sog_mps"], mode=mode, targets=targets,
                   waypoints=tuple(tuple(w) for w in head["waypoints"]), safety_radius_m=head["safety_radius_m"],
                   duration_s=head["duration_s"], cruise_speed_mps=head["cruise_speed_mps"],
                   wp_radius_m=head["wp_radius_m"], t_mission_complete_s=head["t_mission_complete_s"])

    # ------------------------------------------------------------------------------ views
    def decimated(self, every_s: float = 2.0) -> dict:
        """A small JSON-able copy of the tracks (report thumbnails)."""
        if len(self.t_s) < 2:
            idx = np.arange(len(self.t_s))
        else:
            dt = float(np.median(np.diff(self.t_s))) or every_s
            idx = np.arange(0, len(self.t_s), max(1, int(round(every_s / dt))))
        r1 = lambda a: [round(float(x), 1) for x in a[idx]]   # noqa: E731
        return {"t_s": r1(self.t_s), "own": [r1(self.north_m), r1(self.east_m)],
                "guided": [self.mode[i] == "GUIDED" for i in idx],
                "targets": [{"name": tg.name, "n": r1(tg.north_m), "e": r1(tg.east_m)} for tg in self.targets],
                "waypoints": [list(w) for w in self.waypoints], "safety_radius_m": self.safety_radius_m}


class TruthSampler:
    """Samples a :class:`sim.plant.Plant` every ``every`` calls (lockstep mode)."""

    def __init__(self, plant: Any) -> None:
        self.plant = plant
        self._rows: list[tuple] = []
        self._tg: list[list[tuple]] = [[] for _ in plant.traffic.vessels]
        self._mode: list[str] = []
        self.t_mission_complete_s: float | None = None

    def sample(self) -> None:
        p = self.plant
        s = p.state
        self._rows.append((p.t_s, s.north_m, s.east_m, s.cog_rad, s.sog_mps))
        ap = p.autopilot
        self._mode.append(ap.mode)
        if self.t_mission_complete_s is None and ap.mission_complete:
            self.t_mission_complete_s = p.t_s
        for lst, v in zip(self._tg, p.traffic.vessels):
            lst.append((v.north_m, v.east_m, v.course_rad, v.speed_mps))

    def truth(self, scenario: Any, meta: dict | None = None) -> GroundTruth:
        a = np.array(self._rows, float).reshape(-1, 5)
        targets = []
        for v, lst in zip(self.plant.traffic.vessels, self._tg):
            b = np.array(lst, float).reshape(-1, 4)
            targets.append(TargetTruth(v.cfg.name, v.cfg.mmsi, b[:, 0], b[:, 1], b[:, 2] % (2 * math.pi),
                                       b[:, 3], v.cfg.length_m, v.cfg.beam_m))
        return GroundTruth.with_scenario(
            scenario, t_s=a[:, 0], north_m=a[:, 1], east_m=a[:, 2], cog_rad=a[:, 3] % (2 * math.pi),
            sog_mps=a[:, 4], mode=tuple(self._mode), targets=tuple(targets),
            t_mission_complete_s=self.t_mission_complete_s, meta=dict(meta or {}))


__all__ = ["GroundTruth", "TargetTruth", "TruthSampler"]
