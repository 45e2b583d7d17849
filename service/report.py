"""``usv-colav report RUN_DIR``: summary table and plots of a run.

Inputs found in RUN_DIR:

* ``decisions.jsonl`` (required) - the service's decision log (one line per cycle, see service.app),
  with its rotated parts ``decisions.<k>.jsonl`` read first, oldest first (service.records);
* the plant's ground truth, if present (``sim.records`` format): a JSON-lines log whose lines carry
  ``own.cog_deg`` and ``setpoint`` (any ``*.jsonl`` other than the decision log), and a summary JSON
  with ``collisions`` (any ``*.json``).

Outputs (written to RUN_DIR or ``--out``):

* ``report.md`` - the summary table (also printed);
* ``trajectories.png`` - the encounter, cropped to it: own ship and targets (one name and colour
  each, ground truth and the service's view), time ticks every 30 s, safety circles at each closest
  approach, and a row of snapshot panels (takeover, closest approach, hand-back, end) as in the
  paper's Fig 10;
* ``course_speed.png`` - commanded, decided and actual course and speed over time, as in the paper's
  Fig 11 (course hidden below 0.5 m/s over ground).

Plots use matplotlib's Agg backend (no display).  The plant's frame is translated onto the
service's frame through the own ship's lat/lon (a translation is exact enough over a few km).
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import threading
import traceback
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from service.records import parts

DECISIONS = "decisions.jsonl"
_NUMBERED = re.compile(r"\.[1-9]\d*\.jsonl$")   # a rotated part (service.records)


class ReportError(Exception):
    pass


@dataclass
class RunData:
    run_dir: Path
    decisions: list[dict]
    truth: list[dict] = field(default_factory=list)
    truth_path: Path | None = None
    summary: dict | None = None
    summary_path: Path | None = None
    bad_lines: int = 0
    rejections: dict | None = None     # rejections.json: rejected input by edge.reason (issue 10)


def _read_jsonl(path: Path) -> tuple[list[dict], int]:
    out, bad = [], 0
    with path.open(encoding="utf-8") as fh:
        for line in fh:
            line = line.strip()
            if not line:
                continue
            try:
                obj = json.loads(line)
            except ValueError:
                bad += 1
                continue
            if isinstance(obj, dict):
                out.append(obj)
            else:
                bad += 1
    return out, bad


def load_run(run_dir: str | Path, decisions_file: str = DECISIONS) -> RunData:
    d = Path(run_dir)
    if not d.is_dir():
        raise ReportError(f"run directory not found: {d}")
    dp = d / decisions_file
    logs = parts(dp)             # rotated parts (service.records) oldest first, then the current file
    if not logs:                 # another records.decisions_file: its current file (not a numbered part)
        cands = [p for p in sorted(d.glob("*decisions*.jsonl")) if not _NUMBERED.search(p.name)]
        if not cands:
            raise ReportError(f"no {decisions_file} in {d}")
        logs = parts(cands[0])
    decisions, bad = [], 0
    for lp in logs:
        recs, b = _read_jsonl(lp)
        decisions += recs
        bad += b
    run = RunData(d, decisions, bad_lines=bad)
    for p in sorted(d.glob("*.jsonl")):
        if p in logs:
            continue
        try:
            with p.open(encoding="utf-8") as fh:
                first = json.loads(fh.readline() or "{}")
        except (ValueError, OSError):
            continue
        if isinstance(first, dict) and "setpoint" in first and "cog_deg" in first.get("own", {}):
            run.truth, _ = _read_jsonl(p)
            run.truth_path = p
            break
    for p in sorted(d.glob("*.json")):
        try:
            obj = json.loads(p.read_text(encoding="utf-8"))
        except (ValueError, OSError):
            continue
        if isinstance(obj, dict) and obj.get("kind") == "usv-colav rejections":
            run.rejections = {str(k): int(v) for k, v in (obj.get("rejections") or {}).items()}
        elif isinstance(obj, dict) and "collisions" in obj and "targets" in obj and run.summary is None:
            run.summary, run.summary_path = obj, p
    return run


def _truth_shift(run: RunData) -> tuple[float, float]:
    """(dn, de) to add to plant NED positions to land in the service's frame."""
    if not run.truth or not run.decisions:
        return 0.0, 0.0
    origin = next((r.get("origin") for r in run.decisions if r.get("origin")), None)
    first = next((t for t in run.truth if t.get("own", {}).get("lat_deg") is not None), None)
    if origin is None or first is None:
        return 0.0, 0.0
    from protocols.geo import LocalFrame

    fr = LocalFrame(origin[0], origin[1])
    n, e = fr.to_ned(first["own"]["lat_deg"], first["own"]["lon_deg"])
    return n - first["own"]["north_m"], e - first["own"]["east_m"]


def _percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    v = sorted(values)
    k = (len(v) - 1) * q / 100.0
    lo, hi = int(k), min(int(k) + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (k - lo)


def _target_rows(recs: list[dict]) -> dict[str, dict[str, Any]]:
    """Per target: the encounters and roles it was assessed in while a risk, what the service did about
    it (the commanded alteration while it was a risk), and the closest range the service saw."""
    rows: dict[str, dict[str, Any]] = {}
    for r in recs:
        d = r["decision"]
        commanded = r.get("commanded") is not None
        for a in d.get("assessments", []):
            row = rows.setdefault(a["id"], {"encounters": Counter(), "roles": Counter(), "risk_cycles": 0,
                                            "max_alter_deg": 0.0, "min_dspeed_mps": 0.0, "commanded_cycles": 0,
                                            "min_range_m": None, "t_min_range_s": None})
            rng = a.get("range_m")
            if rng is not None and (row["min_range_m"] is None or rng < row["min_range_m"]):
                row["min_range_m"] = rng
                # autopilot time since boot: the same clock as the plant's ground truth t_s
                row["t_min_range_s"] = r["boot_ms"] / 1000.0 if r.get("boot_ms") is not None else r["t_s"]
            if not a.get("risk"):
                continue
            row["risk_cycles"] += 1
            row["encounters"][a["encounter"]] += 1
            row["roles"][a["role"]] += 1
            if commanded and d["action"] in ("avoid", "emergency"):
                row["commanded_cycles"] += 1
                dc, dv = d.get("delta_course_deg") or 0.0, d.get("delta_speed_mps") or 0.0
                if abs(dc) > abs(row["max_alter_deg"]):
                    row["max_alter_deg"] = dc
                row["min_dspeed_mps"] = min(row["min_dspeed_mps"], dv)
    out = {}
    for tid, row in rows.items():
        enc = ", ".join(k for k, _ in row["encounters"].most_common()) or "no_risk"
        role = ", ".join(k for k, _ in row["roles"].most_common()) or "-"
        if row["risk_cycles"] == 0:
            action = "none needed"
        elif row["commanded_cycles"] == 0:
            action = "stood on (Rule 17)" if "stand_on" in row["roles"] else "kept course"
        else:
            parts = []
            dc = row["max_alter_deg"]
            if abs(dc) >= 0.5:
                parts.append(f"altered up to {abs(dc):.0f} deg to {'starboard' if dc > 0 else 'port'}")
            if row["min_dspeed_mps"] <= -0.05:
                parts.append(f"slowed by up to {-row['min_dspeed_mps']:.1f} m/s")
            action = ", ".join(parts) or "held course and speed in GUIDED"
            if "in_extremis" in row["roles"]:
                action += " (in extremis)"
        out[tid] = {"encounter": enc, "role": role, "action": action, "risk_cycles": row["risk_cycles"],
                    "min_range_m": None if row["min_range_m"] is None else round(row["min_range_m"], 1),
                    "t_min_range_s": None if row["t_min_range_s"] is None else round(row["t_min_range_s"], 2)}
    return out


def summarise(run: RunData) -> dict[str, Any]:
    recs = run.decisions
    if not recs:
        raise ReportError("the decision log is empty")
    t0, t1 = recs[0]["t_s"], recs[-1]["t_s"]
    actions = Counter(r["decision"]["action"] for r in recs)
    state_time: Counter = Counter()
    for a, b in zip(recs, recs[1:]):
        state_time[a["state"]] += max(0.0, b["t_s"] - a["t_s"])
    engagements = sum(1 for a, b in zip(recs, recs[1:]) if a["state"] != "engaging" and b["state"] == "engaging")
    engagements += 1 if recs[0]["state"] == "engaging" else 0
    comp = [r["decision"].get("compute_ms", 0.0) for r in recs]
    targets = _target_rows(recs)
    out = {
        "decision_log": str(run.run_dir / DECISIONS), "cycles": len(recs), "bad_lines": run.bad_lines,
        "autopilot_time_s": [t0, t1], "duration_s": t1 - t0,
        "actions": dict(actions), "time_in_state_s": {k: round(v, 2) for k, v in state_time.items()},
        "engagements": engagements,
        "compute_ms_mean": sum(comp) / len(comp), "compute_ms_max": max(comp),
        "compute_ms_median": _percentile(comp, 50), "compute_ms_p99": _percentile(comp, 99),
        "targets": targets,
        "min_range_by_target_m": {k: {"range_m": v["min_range_m"], "t_s": v["t_min_range_s"]}
                                  for k, v in sorted(targets.items())},
        "safety_radius_m": recs[-1].get("safety_radius_m"),
        "rejections": dict(sorted((run.rejections or {}).items())),
    }
    if run.summary is not None:
        out["ground_truth_summary"] = {k: run.summary.get(k) for k in
                                       ("scenario", "collisions", "mission_complete", "time_to_final_waypoint_s",
                                        "path_length_m", "final_mode", "duration_s", "safety_radius_m")}
        out["ground_truth_targets"] = run.summary.get("targets", [])
    return out


def format_table(s: dict[str, Any]) -> str:
    g = s.get("ground_truth_summary") or {}
    truth = {f"mmsi:{t.get('mmsi')}": t for t in (s.get("ground_truth_targets") or [])}
    lines = ["# usv-colav run report", ""]
    if g:
        lines += [f"Scenario `{g.get('scenario')}`: {g.get('collisions')} collision(s) (plant ground truth, "
                  f"separation < {g.get('safety_radius_m')} m); mission complete: {g.get('mission_complete')}; "
                  f"final mode {g.get('final_mode')}.", ""]
    lines += ["| target | encounter | role | action | min separation [m] | at t [s] | collision |",
              "|---|---|---|---|---:|---:|---|"]
    for tid, t in sorted(s["targets"].items()):
        gt = truth.get(tid)
        if gt is not None:
            name = f"{gt.get('name')} ({tid})"
            sep, at, col = gt.get("min_separation_m"), gt.get("t_min_separation_s"), gt.get("collision")
        else:   # no ground truth: the closest range the service saw
            name, sep, at, col = tid, t["min_range_m"], t["t_min_range_s"], "-"
        lines.append(f"| {name} | {t['encounter']} | {t['role']} | {t['action']} | {sep} | {at} | {col} |")
    rows = [("decisions", f"{s['cycles']} over {s['duration_s']:.1f} s of autopilot time "
                          f"({', '.join(f'{k} {v}' for k, v in sorted(s['actions'].items()))})"),
            ("engagements", s["engagements"]),
            ("time in state [s]", ", ".join(f"{k} {v:.1f}" for k, v in sorted(s["time_in_state_s"].items()))),
            ("decision latency (decide()) median / p99 / max [ms]",
             f"{s['compute_ms_median']:.2f} / {s['compute_ms_p99']:.2f} / {s['compute_ms_max']:.2f}"),
            ("service safety radius [m] (from the own position: the configured one + the own hull's circle)",
             None if s.get("safety_radius_m") is None else round(float(s["safety_radius_m"]), 1))]
    if g:
        rows += [("time to goal [s]", g.get("time_to_final_waypoint_s")), ("path length [m]", g.get("path_length_m"))]
    rej = s.get("rejections") or {}
    rows.append(("rejected input (edge.reason: count)",
                 ", ".join(f"{k}: {v}" for k, v in rej.items()) if rej else "none"))
    lines += ["", "| item | value |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in rows]
    return "\n".join(lines) + "\n"


def plot_trajectories(run: RunData, path: Path) -> Path:
    """Chart of the encounter with Fig-10-like snapshot panels (:mod:`service.plots`)."""
    from service.plots import plot_trajectories as plot

    return plot(run, path, _truth_shift(run), _truth_time_offset(run))


def plot_course_speed(run: RunData, path: Path) -> Path:
    """Commanded / decided / actual course and speed over time, Fig-11-like (:mod:`service.plots`)."""
    from service.plots import plot_course_speed as plot

    return plot(run, path, _truth_time_offset(run))


def _truth_time_offset(run: RunData) -> float:
    """Service time = plant time + offset.  The service's t_s starts at 0 at the first stamp it saw;
    its ``boot_ms`` is the autopilot's time since boot, which the plant logs as ``t_s``."""
    r0 = next((r for r in run.decisions if r.get("boot_ms") is not None), None)
    if r0 is None:
        return 0.0
    return r0["t_s"] - r0["boot_ms"] / 1000.0


def preload_plotting() -> None:
    """Import the plotting stack (matplotlib, Agg; ~1-2 s) ahead, e.g. while the run is still going."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401

    import service.plots  # noqa: F401


def _render_plots(run: RunData, out: Path, parallel: bool) -> list[Path]:
    """Both plots; with ``parallel`` (POSIX) the course/speed plot in a forked child while this process
    draws the trajectories (each takes ~1-3 s of one core; the child inherits the imported matplotlib).
    Whatever the child does not deliver is drawn here after all, so the result is the same either way.
    Only a single-threaded process forks (a lock held by another thread would stay held in the child)."""
    cs = out / "course_speed.png"
    if not parallel or not hasattr(os, "fork") or threading.active_count() > 1:
        return [plot_trajectories(run, out / "trajectories.png"), plot_course_speed(run, cs)]
    preload_plotting()
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    tmp = cs.with_name(f".{cs.name}.{os.getpid()}.png")
    pid = os.fork()
    if pid == 0:                          # the child: one plot, then leave without running any cleanup
        code = 1
        try:
            plot_course_speed(run, tmp)
            code = 0
        except BaseException:
            traceback.print_exc()
        finally:
            os._exit(code)
    try:
        traj = plot_trajectories(run, out / "trajectories.png")
    finally:
        _, status = os.waitpid(pid, 0)
    if os.waitstatus_to_exitcode(status) == 0 and tmp.is_file():
        tmp.replace(cs)
    else:
        tmp.unlink(missing_ok=True)
        plot_course_speed(run, cs)
    return [traj, cs]


def make_report(run_dir: str | Path, out_dir: str | Path | None = None, *, parallel: bool = False,
                on_table: Callable[[str], None] | None = None) -> tuple[dict, str, list[Path]]:
    """Summary table, report.md/.json and the plots.  ``on_table`` gets the table before the plots are
    drawn (the CLI prints it at once); ``parallel`` draws the two plots at the same time."""
    run = load_run(run_dir)
    out = Path(out_dir) if out_dir else run.run_dir
    out.mkdir(parents=True, exist_ok=True)
    s = summarise(run)
    table = format_table(s)
    (out / "report.md").write_text(table, encoding="utf-8")
    (out / "report.json").write_text(json.dumps(s, indent=2), encoding="utf-8")
    if on_table is not None:
        on_table(table)
    plots = _render_plots(run, out, parallel)
    return s, table, [out / "report.md", out / "report.json", *plots]


__all__ = ["make_report", "preload_plotting", "load_run", "summarise", "format_table", "ReportError"]
