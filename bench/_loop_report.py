"""``bench.bench_service_loop``'s analysis of a case's raw material and the markdown it renders
(docs/bench_service_loop.md)."""

from __future__ import annotations

import argparse
import bisect
import contextlib
import math
import os
import platform
import statistics
import subprocess
from pathlib import Path
from typing import Any

import numpy as np


from bench._loop_setup import PERIOD_S, ROOT, Case



# ----------------------------------------------------------------------------------------- analysis
def pct(xs: list[float], q: float) -> float:
    if not xs:
        return math.nan
    return float(np.percentile(np.asarray(xs, dtype=float), q))


def med(xs: list[float]) -> float:
    return float(statistics.median(xs)) if xs else math.nan


def analyse(case: Case, raw: dict) -> dict:
    from service.link import velocity_ned

    recs, calls = raw["records"], raw["calls"]
    # align the wrapper's calls with the records: one record per successful decide(), in order
    n = min(len(recs), len(calls))
    aligned = sum(1 for r, c in zip(recs, calls) if abs(r["decision"]["compute_ms"] - c[3] * 1000.0) < 1e-6)
    ap_t = [r["t_s"] for r in recs]
    d_ap_ms = [(b - a) * 1000.0 for a, b in zip(ap_t, ap_t[1:])]
    nominal_wall_ms = PERIOD_S * 1000.0 / case.speedup
    entry = [c[0] for c in calls[:n]]
    d_wall_ms = [(b - a) * 1000.0 for a, b in zip(entry, entry[1:])]
    jit_ap = [d - PERIOD_S * 1000.0 for d in d_ap_ms]
    jit_wall = [d - nominal_wall_ms for d in d_wall_ms]
    compute_ms = [r["decision"]["compute_ms"] for r in recs]
    wrap_ms = [(c[1] - c[0]) * 1000.0 for c in calls[:n]]
    ntg = [len(r["targets"]) for r in recs]
    full = [r["decision"]["compute_ms"] for r in recs if len(r["targets"]) >= 0.9 * case.n_targets]
    cmp_avoid = [r["decision"]["compute_ms"] for r in recs if r["decision"]["action"] in ("avoid", "emergency")]
    cmp_quiet = [r["decision"]["compute_ms"] for r in recs if r["decision"]["action"] not in ("avoid", "emergency")]
    states: dict[str, int] = {}
    for r in recs:
        states[r["state"]] = states.get(r["state"], 0) + 1

    # --- wire latency
    gpi_b: list[int] = []
    gpi_t: list[float] = []
    first_stamp: dict[int, float] = {}
    sps: list[dict] = []
    counts = None
    for w in raw["wire"]:
        if "counts" in w:
            counts = w
            continue
        if w["d"] == 0:
            first_stamp.setdefault(w["b"], w["t"])
            if w["m"] == "GLOBAL_POSITION_INT" and (not gpi_b or w["b"] > gpi_b[-1]):
                gpi_b.append(w["b"])
                gpi_t.append(w["t"])
        else:
            sps.append(w)
    sp_t = [s["t"] for s in sps]
    used: set[int] = set()
    newer = 0            # paired setpoints stamped later than their cycle's trigger (input read during decide)
    lat_gpi, lat_trig, lat_in, lat_out, lat_dec, lat_fresh = [], [], [], [], [], []
    for r, c in zip(recs[:n], calls[:n]):
        i = bisect.bisect_left(sp_t, c[1])
        if i >= len(sps) or i in used:
            continue
        s = sps[i]
        if s["t"] - c[1] > 0.5:
            continue
        vx, vy = velocity_ned(math.radians(r["decision"]["course_deg"]), r["decision"]["speed_mps"])
        if abs(s["vx"] - vx) > 2e-3 or abs(s["vy"] - vy) > 2e-3 or s["b"] < r["boot_ms"]:
            continue
        j = bisect.bisect_right(gpi_b, r["boot_ms"]) - 1
        if j < 0:
            continue
        used.add(i)
        newer += s["b"] > r["boot_ms"]
        tg = gpi_t[j]
        lat_gpi.append((s["t"] - tg) * 1000.0)
        if r["boot_ms"] in first_stamp:
            lat_trig.append((s["t"] - first_stamp[r["boot_ms"]]) * 1000.0)
        if s["b"] in first_stamp:
            lat_fresh.append((s["t"] - first_stamp[s["b"]]) * 1000.0)
        lat_in.append((c[0] - tg) * 1000.0)
        lat_dec.append((c[1] - c[0]) * 1000.0)
        lat_out.append((s["t"] - c[1]) * 1000.0)
    # input lag: GPI read by the relay -> GPI handled by the service (split: decide() running or not)
    gpi_wire = dict(zip(gpi_b, gpi_t))
    busy = sorted((c[0], c[1]) for c in calls)
    starts = [b[0] for b in busy]
    lag_idle, lag_busy = [], []
    for th, b in raw.get("handled", []):
        tw = gpi_wire.get(b)
        if tw is None:
            continue
        k = bisect.bisect_right(starts, tw) - 1
        during = k >= 0 and busy[k][0] <= tw < busy[k][1]
        (lag_busy if during else lag_idle).append((th - tw) * 1000.0)
    # event-loop responsiveness: overshoot of asyncio.sleep(2 ms), by whether decide() was running at its end
    ov_idle, ov_busy = [], []
    t_first, t_last = (calls[0][0], calls[-1][1]) if calls else (0.0, 0.0)
    for a, b in raw.get("probe", []):
        if not (t_first <= a <= t_last):
            continue
        k = bisect.bisect_right(starts, b) - 1
        during = k >= 0 and busy[k][0] <= b < busy[k][1] + 1e-4
        (ov_busy if during else ov_idle).append((b - a - 0.002) * 1000.0)
    summ = raw["summary"]
    runner = summ.get("runner", {}) if isinstance(summ, dict) else {}
    # ground truth, restricted to the measured window (the plant runs on briefly after the service stops)
    t_end_s = recs[-1]["boot_ms"] / 1000.0 if recs else 0.0
    in_window = [t for t in (summ.get("targets", []) if isinstance(summ, dict) else [])
                 if t.get("min_separation_m") is not None and (t.get("t_min_separation_s") or 0.0) <= t_end_s]
    min_sep = min((t["min_separation_m"] for t in in_window), default=math.nan)
    st = raw["stats"]
    return {
        "n": case.n_targets, "x": case.speedup, "zenoh": case.zenoh, "inproc": case.inproc, "thread": case.thread, "cycles": len(recs), "aligned": aligned,
        "ap_s": raw["ap_s"], "wall_s": raw["wall_run_s"], "clock_rate": raw["clock_rate"],
        "ntg_min": min(ntg, default=0), "ntg_med": med(ntg), "ntg_max": max(ntg, default=0),
        "states": states,
        "jit_ap_med": med(jit_ap), "jit_ap_p99": pct([abs(x) for x in jit_ap], 99),
        "jit_ap_max": max((abs(x) for x in jit_ap), default=math.nan),
        "ivl_ap_max": max(d_ap_ms, default=math.nan),
        "jit_wall_med": med(jit_wall), "jit_wall_p99": pct([abs(x) for x in jit_wall], 99),
        "jit_wall_max": max((abs(x) for x in jit_wall), default=math.nan), "nominal_wall_ms": nominal_wall_ms,
        "late_ap": sum(1 for d in d_ap_ms if d > 1.5 * PERIOD_S * 1000.0),
        "cmp_med": med(compute_ms), "cmp_p99": pct(compute_ms, 99), "cmp_max": max(compute_ms, default=math.nan),
        "cmp_full_med": med(full), "cmp_full_p99": pct(full, 99),
        "cmp_avoid_med": med(cmp_avoid), "n_avoid": len(cmp_avoid), "cmp_quiet_med": med(cmp_quiet),
        "n_quiet": len(cmp_quiet),
        "wrap_med": med(wrap_ms), "wrap_p99": pct(wrap_ms, 99),
        "over_period": sum(1 for x in compute_ms if x > PERIOD_S * 1000.0),
        "over_wall": sum(1 for x in wrap_ms if x > nominal_wall_ms),
        "busy_skips": st.get("busy_skips", 0), "sched_skipped": raw["sched"].get("skipped", 0),
        "decide_errors": st.get("decide_errors", 0), "setpoints_sent": st.get("setpoints", 0),
        "sp_wire": len(sps), "sp_paired": len(lat_gpi), "sp_streamed": len(sps) - len(lat_gpi), "sp_newer": newer,
        "lat_gpi_med": med(lat_gpi), "lat_gpi_p99": pct(lat_gpi, 99), "lat_gpi_max": max(lat_gpi, default=math.nan),
        "lat_trig_med": med(lat_trig), "lat_trig_p99": pct(lat_trig, 99),
        "lat_fresh_med": med(lat_fresh), "lat_fresh_p99": pct(lat_fresh, 99),
        "lat_in_med": med(lat_in), "lat_in_p99": pct(lat_in, 99),
        "lat_dec_med": med(lat_dec), "lat_dec_p99": pct(lat_dec, 99),
        "lat_out_med": med(lat_out), "lat_out_p99": pct(lat_out, 99),
        "lag_idle_med": med(lag_idle), "lag_idle_p99": pct(lag_idle, 99), "n_lag_idle": len(lag_idle),
        "lag_busy_med": med(lag_busy), "lag_busy_p99": pct(lag_busy, 99), "lag_busy_max": max(lag_busy, default=math.nan),
        "n_lag_busy": len(lag_busy),
        "ov_idle_med": med(ov_idle), "ov_idle_p99": pct(ov_idle, 99), "ov_idle_max": max(ov_idle, default=math.nan),
        "ov_busy_n": len(ov_busy), "ov_idle_n": len(ov_idle),
        "plant_rtf": (runner.get("sim_s", 0) / runner["wall_s"]) if runner.get("wall_s") else math.nan,
        "plant_overruns": runner.get("overruns"), "min_sep_m": min_sep,
        "engagements": raw["guidance"]["engagements"], "resumes": raw["guidance"]["resumes"],
        "load_before": raw["load_before"], "load_after": raw["load_after"],
        "wire_counts": counts,
    }


# --------------------------------------------------------------------------------------------- report
def _f(x: Any, nd: int = 1) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return "nan" if math.isnan(x) else f"{x:.{nd}f}"
    return str(x)


def table(headers: list[str], rows: list[list[Any]]) -> str:
    cells = [[_f(c) for c in r] for r in rows]
    w = [max(len(h), *(len(r[i]) for r in cells)) for i, h in enumerate(headers)]
    line = "| " + " | ".join(h.ljust(w[i]) for i, h in enumerate(headers)) + " |"
    sep = "|" + "|".join("-" * (x + 2) for x in w) + "|"
    body = ["| " + " | ".join(c.rjust(w[i]) for i, c in enumerate(r)) + " |" for r in cells]
    return "\n".join([line, sep, *body])


def machine() -> dict:
    cpu = "?"
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    git = "?"
    with contextlib.suppress(Exception):
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "service", "sim", "protocols"], cwd=ROOT,
                               capture_output=True, text=True, timeout=10).stdout.split("\n")
        dirty = [ln[3:] for ln in dirty if ln.strip()]
        git = head + (f" + uncommitted changes in {', '.join(dirty)}" if dirty else " (service/sim/protocols clean)")
    return {"nproc": os.cpu_count(), "cpu": cpu, "python": platform.python_version(),
            "kernel": platform.release(), "load": os.getloadavg(), "git": git}


def render(results: list[dict], mach: dict, args: argparse.Namespace) -> str:
    def case(r: dict) -> str:
        return (f"{r['n']} @ {r['x']:g}x " + ("thread" if r["thread"] else "inline") + (" +zenoh" if r["zenoh"] else "")
                + (" inproc" if r["inproc"] else ""))

    t1 = table(["case", "cycles", "ap s", "wall s", "targets min/med/max", "transit/avoid/other %",
                "engage/resume", "min sep m", "plant RTF", "load 1m before/after"],
               [[case(r), r["cycles"], r["ap_s"], r["wall_s"], f"{r['ntg_min']}/{r['ntg_med']:g}/{r['ntg_max']}",
                 "/".join(f"{100.0 * v / max(1, r['cycles']):.0f}" for v in (
                     r["states"].get("TRANSIT", r["states"].get("transit", 0)),
                     r["states"].get("AVOID", r["states"].get("avoid", 0)),
                     r["cycles"] - r["states"].get("TRANSIT", r["states"].get("transit", 0))
                     - r["states"].get("AVOID", r["states"].get("avoid", 0)))),
                 f"{r['engagements']}/{r['resumes']}", r["min_sep_m"], r["plant_rtf"],
                 f"{r['load_before'][0]:.2f}/{r['load_after'][0]:.2f}"] for r in results])
    t2 = table(["case", "ap jitter med ms", "ap |jit| p99", "ap |jit| max", "ap ivl > 300 ms",
                "wall nominal ms", "wall jitter med", "wall |jit| p99", "wall |jit| max"],
               [[case(r), r["jit_ap_med"], r["jit_ap_p99"], r["jit_ap_max"], r["late_ap"], r["nominal_wall_ms"],
                 r["jit_wall_med"], r["jit_wall_p99"], r["jit_wall_max"]] for r in results])
    t3 = table(["case", "compute med ms", "p99", "max", "full-picture med/p99",
                "med action avoid (n) / other (n)", "wrapper wall med/p99",
                "> 200 ms", "> wall period", "busy_skips", "sched skipped", "decide errors"],
               [[case(r), r["cmp_med"], r["cmp_p99"], r["cmp_max"], f"{_f(r['cmp_full_med'])}/{_f(r['cmp_full_p99'])}",
                 f"{_f(r['cmp_avoid_med'])} ({r['n_avoid']}) / {_f(r['cmp_quiet_med'])} ({r['n_quiet']})",
                 f"{_f(r['wrap_med'])}/{_f(r['wrap_p99'])}", r["over_period"], r["over_wall"], r["busy_skips"],
                 r["sched_skipped"], r["decide_errors"]] for r in results])
    t4 = table(["case", "setpoints wire (paired/streamed)", "GPI->SP med ms", "p99", "max",
                "trigger->SP med/p99", "GPI->decide in med/p99", "decide med/p99", "decide out->SP med/p99",
                "freshest stamp->SP med/p99"],
               [[case(r), f"{r['sp_wire']} ({r['sp_paired']}/{r['sp_streamed']})", r["lat_gpi_med"], r["lat_gpi_p99"],
                 r["lat_gpi_max"], f"{_f(r['lat_trig_med'])}/{_f(r['lat_trig_p99'])}",
                 f"{_f(r['lat_in_med'])}/{_f(r['lat_in_p99'])}", f"{_f(r['lat_dec_med'])}/{_f(r['lat_dec_p99'])}",
                 f"{_f(r['lat_out_med'], 2)}/{_f(r['lat_out_p99'], 2)}",
                 f"{_f(r['lat_fresh_med'])}/{_f(r['lat_fresh_p99'])}"] for r in results])
    t5 = table(["case", "GPI relay->handled, decide idle: med ms", "p99", "n", "during decide(): med ms", "p99",
                "max", "n", "sleep(2ms) overshoot med/p99/max ms", "probe wake-ups during decide / outside"],
               [[case(r), r["lag_idle_med"], r["lag_idle_p99"], r["n_lag_idle"], r["lag_busy_med"], r["lag_busy_p99"],
                 r["lag_busy_max"], r["n_lag_busy"],
                 f"{_f(r['ov_idle_med'], 2)}/{_f(r['ov_idle_p99'])}/{_f(r['ov_idle_max'])}",
                 f"{r['ov_busy_n']} / {r['ov_idle_n']}"] for r in results])
    head = (f"Machine: {mach['nproc']} CPUs ({mach['cpu']}), Python {mach['python']}, Linux {mach['kernel']}, "
            f"load average at start {mach['load'][0]:.2f} / {mach['load'][1]:.2f} / {mach['load'][2]:.2f} "
            f"(other jobs share the machine).\nCode: git {mach['git']}.\n"
            f"Run: seed {args.seed}, {args.measure_s:g} s of autopilot time per case, decision.rate_hz = 5 "
            f"(period 200 ms), setpoint_rate_hz = 4, Zenoh {'on' if args.zenoh else 'off'}, plant "
            f"{'in the service process (--inproc)' if args.inproc else 'in its own process'}.")
    return "\n\n".join([head, "Table 1 - runs", t1, "Table 2 - decision-cycle interval jitter (interval - nominal)", t2,
                        "Table 3 - decide() time and overruns", t3,
                        "Table 4 - wire latency GLOBAL_POSITION_INT (plant) -> SET_POSITION_TARGET_GLOBAL_INT "
                        "(at the plant), decision-caused setpoints in AVOID", t4,
                        "Table 5 - input lag: GLOBAL_POSITION_INT read by the relay -> handled by the service "
                        "(AutopilotLink's on_message) while decide() runs (inline: on the event loop; thread: on its worker) "
                        "or not; event-loop probe = a task doing asyncio.sleep(2 ms) in the service's loop", t5])


DOC_HEAD = """# Service loop benchmark: cycle jitter, overruns, decide() time, wire latency

`python -m bench.bench_service_loop [--quick] [--write-docs]` (this file is written by `--write-docs`).

The plant (`python -m sim`, its own process), a timestamping TCP relay (its own process) and the real
`ColavService` (default config, 5 Hz decision cycle; `decide_fn` is the real `decide()` wrapped with
`perf_counter()` stamps) run over loopback with a seeded clutter scenario: the own ship on an AUTO leg
at 5 m/s, 4 (20 targets) or 6 (50 targets) vessels on collision courses (0-20 m miss) with CPAs at
25-36 s of the 60 s run, the rest background traffic 600-4000 m away passing clear.  AIS by NMEA/UDP and AIS_VESSEL.
See the module docstring of `bench/bench_service_loop.py` for the full method; in short:

* jitter = interval between consecutive decision cycles - nominal (200 ms of autopilot time;
  200 ms / speed-up of wall time); autopilot time from the records' `t_s`, wall time from the decide()
  entry stamps.  Medians are signed, p99/max are of |jitter|.
* overruns: `compute_ms` > 200 ms, wrapper wall time > the wall period, `stats.busy_skips`,
  `scheduler.stats.skipped` (whole periods without a cycle).
* `inline` = `decision.run_in_thread = false` (the service's default since 786ab9d: decide() runs in the
  event loop), `thread` = `true` (decide() on a worker thread); `inproc` = the plant in the service's
  process and event loop (the tests/e2e layout) instead of its own process; `+zenoh` = publishing on.
* latency (AVOID only): a wire setpoint is decision-caused if it is the first the relay sees after a
  decide() returned, carries that decision's vx/vy (2 mm/s) and arrives within 0.5 s; its cause is the
  latest GLOBAL_POSITION_INT with `time_boot_ms` <= the cycle's trigger stamp (the record's `boot_ms`).
  All other setpoints are the guidance's 4 Hz re-sends on ticks ("streamed"): counted, not timed.
  "freshest stamp" = from the stamped message whose `time_boot_ms` the setpoint itself carries (the
  last one the service had read when it sent).
* input lag (Table 5): each GLOBAL_POSITION_INT from the relay's stamp to the service's link handler
  (an instance-level hook on `AutopilotLink._on_message`), split by whether a decide() was running
  when it reached the relay; plus a probe task in the service's loop (asyncio.sleep(2 ms) overshoot,
  and how often it woke up while a decide() was running: 0 = the loop was blocked).

"""


NOTES_MARK = "## Notes"
