"""Running a campaign: cases on a Dask cluster, one result file per case, resumable.

Engine: **Dask distributed** (``docs/campaign.md`` says why: pure Python, a ``LocalCluster`` of worker
*processes* on 127.0.0.1 needs no daemon, the same code reaches a real cluster with
``--scheduler tcp://HOST:8786``, and futures + ``as_completed`` give a progress bar and per-case
results as they finish).  The local cluster has one single-threaded worker process per core asked for
(``--workers``); every port (scheduler, workers, the scheduler's HTTP health routes) is a free one on
127.0.0.1, and no dashboard is installed.

Layout of ``--out DIR``::

    scenarios/<case>.toml     every case as a scenario file (make demo DEMO_ARGS="--scenario FILE")
    results/<case>.json       one per finished case: score, a thumbnail track, run figures
    truth/<case>.npz          its ground truth, every sample (``campaign report --rescore`` re-scores)
    results.jsonl             all results (written at the end of every run)
    campaign.json             what was asked (sources, mode, seed, config) and the run's throughput

A re-run with the same ``--out`` skips every case that already has its result file.
"""

from __future__ import annotations

import gc
import hashlib
import json
import logging
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from campaign.sources import ROOT, Case, resolve, to_toml

log = logging.getLogger("usv_colav.campaign")
DEFAULT_CONFIG = ROOT / "config" / "usv-colav.toml"


@dataclass
class CampaignSpec:
    sources: Sequence[str]
    out: Path
    mode: str = "lockstep"
    workers: int = 2
    seed: int = 0
    config: Path = DEFAULT_CONFIG
    scheduler: str | None = None
    limit: int | None = None
    speedup: float = 20.0           # full mode: the plant's speed-up


# ------------------------------------------------------------------------------------- one case
_WARM: dict = {}


def _service_config(config_path: str, scenario):
    from campaign.lockstep import lockstep_config
    from service.config import load_config

    base = _WARM.get(("cfg", config_path))
    if base is None:
        base = _WARM[("cfg", config_path)] = load_config(config_path)
    return lockstep_config(base, scenario)


#: the code a case's result depends on: results made by other code are stale (``code_fingerprint``)
FINGERPRINT_PATHS = ("service", "sim", "protocols", "campaign", "tools/demo.py")


def code_fingerprint(config_path: str | Path, mode: str) -> str:
    """A digest of the code and configuration a case's result comes from: every ``.py`` of the
    service, the plant, the protocols and the campaign (and the demo, full mode's runner), the
    configuration file and the mode.  A re-run into a results directory skips only the cases whose
    result carries the same digest: a result another version of the code made is run again, not
    reported as today's."""
    h = hashlib.sha256()
    for rel in FINGERPRINT_PATHS:
        p = ROOT / rel
        for f in sorted(p.rglob("*.py")) if p.is_dir() else [p]:
            h.update(f.relative_to(ROOT).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    h.update(Path(config_path).read_bytes() + b"\0" + mode.encode())
    return h.hexdigest()[:16]


def run_case(case_id: str, scenario_path: str, source: str, kind: str, mode: str, config_path: str,
             out_dir: str, speedup: float = 20.0, fingerprint: str = "") -> dict:
    """Run one case (in a worker), score it from ground truth, write ``results/<case>.json`` (with the
    runner's ``code_fingerprint``)."""
    from campaign.score import score_run
    from campaign.truth import GroundTruth
    from sim.scenario import load_scenario

    sc = load_scenario(scenario_path)
    t0 = time.perf_counter()
    extra: dict = {}
    if mode == "lockstep":
        from campaign.lockstep import LockstepRun

        cfg = _service_config(config_path, sc)
        if ("warm", config_path) not in _WARM:
            from service.decision import warmup

            warmup(cfg.decision_settings())
            _WARM[("warm", config_path)] = True
            # what the worker has built so far (modules, compiled kernels, configuration) lives as long
            # as it does: out of the cyclic collector's reach, so its full collections during the
            # cases scan only what the cases make
            gc.freeze()
            t0 = time.perf_counter()
        res = LockstepRun(sc, cfg).run()
        truth = res.truth
        extra = {"service": res.service, "real_time_factor": round(res.real_time_factor, 1)}
    elif mode == "full":
        run_dir = Path(out_dir) / "full" / case_id
        truth_path = run_full(scenario_path, run_dir, config_path, speedup=speedup)
        truth = GroundTruth.from_truth_jsonl(truth_path, sc)
        extra = {"run_dir": str(run_dir), **host_health(run_dir)}
    else:
        raise ValueError(f"unknown mode {mode!r} (lockstep | full)")
    wall = time.perf_counter() - t0
    (Path(out_dir) / "truth").mkdir(exist_ok=True)
    truth.save_npz(Path(out_dir) / "truth" / f"{case_id}.npz")
    score = score_run(truth).to_dict()
    rec = {"case": case_id, "source": source, "kind": kind, "mode": mode, "scenario": scenario_path,
           "fingerprint": fingerprint,
           "wall_s": round(wall, 3), "sim_s": round(float(truth.t_s[-1]) if len(truth.t_s) else 0.0, 2),
           **extra, "score": score, "track": truth.decimated(2.0)}
    path = Path(out_dir) / "results" / f"{case_id}.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(rec, separators=(",", ":")), encoding="utf-8")
    os.replace(tmp, path)
    return {k: rec[k] for k in ("case", "source", "kind", "wall_s", "sim_s", "host_ok") if k in rec}


def host_health(run_dir: Path) -> dict:
    """Did the host keep up with a full-mode run?  The plant's overruns (it fell behind its speed-up
    and re-anchored) and the service's skipped decision periods; a run with either is not a fair
    measure of the service (``host_ok`` False: re-run it on a quieter machine or at a lower speed-up)."""
    out: dict = {"plant_overruns": None, "service_skipped_periods": None}
    try:
        out["plant_overruns"] = int(json.loads((run_dir / "plant_summary.json").read_text())["runner"]["overruns"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    try:
        for ln in (run_dir / "service.log").read_text(errors="replace").splitlines():
            if "event=stopped" in ln and "skipped_periods=" in ln:
                out["service_skipped_periods"] = int(ln.split("skipped_periods=", 1)[1].split()[0])
    except (OSError, ValueError):
        pass
    out["host_ok"] = not (out["plant_overruns"] or out["service_skipped_periods"])
    return out


def run_full(scenario_path: str | Path, run_dir: Path, config_path: str | Path = DEFAULT_CONFIG,
             speedup: float = 20.0, timeout_s: float = 900.0) -> Path:
    """Full mode: the real processes over loopback, exactly ``make demo`` (tools/demo.py)."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, str(ROOT / "tools" / "demo.py"), "--scenario", str(scenario_path),
           "--config", str(config_path), "--speedup", str(speedup), "--run-dir", str(run_dir),
           "--timeout-s", str(timeout_s)]
    env = dict(os.environ, MAVLINK20="1", MAVLINK_DIALECT="ardupilotmega")
    with open(run_dir / "demo.log", "w") as fh:
        rc = subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env, cwd=ROOT,
                            timeout=timeout_s + 60).returncode
    truth = run_dir / "truth.jsonl"
    if not truth.is_file():
        raise RuntimeError(f"full-mode run left no ground truth (exit {rc}); see {run_dir / 'demo.log'}")
    return truth


# ------------------------------------------------------------------------------------- campaign
def prepare(spec: CampaignSpec) -> list[Case]:
    """Resolve the sources and write every case's scenario file (existing ones are kept)."""
    cases: list[Case] = []
    seen: set[str] = set()
    for src in spec.sources:
        for c in resolve(src, seed=spec.seed):
            if c.case_id in seen:
                continue
            seen.add(c.case_id)
            cases.append(c)
    if spec.limit is not None:
        cases = cases[: spec.limit]
    sdir = spec.out / "scenarios"
    sdir.mkdir(parents=True, exist_ok=True)
    (spec.out / "results").mkdir(parents=True, exist_ok=True)
    for c in cases:
        p = sdir / f"{c.case_id}.toml"
        if p.exists():
            continue
        if c.data is not None:
            p.write_text(to_toml(c.data, header=f"usv-colav campaign case {c.case_id} ({c.source}, {c.kind})"),
                         encoding="utf-8")
        else:
            p.write_bytes(Path(c.path).read_bytes())
    return cases


#: the local workers' Dask settings: a case is one long pure-Python call on the worker's task thread,
#: and every wake-up of another thread in the worker takes the GIL from it (a forced switch; on a
#: loaded host the task thread then waits for the CPU as well).  Dask's statistical profiler samples
#: every thread's stack every 10 ms, its event loop ticks every 20 ms and its system monitor runs
#: every 500 ms: up to ~1.2x of a case's wall time on a loaded host, ~1.1x of a 2-worker campaign's
#: (docs/campaign.md, session 11).  Nothing reads the profiles (no dashboard); the tick only times
#: the worker's event loop.
QUIET_WORKER = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
                "distributed.admin.system-monitor.interval": "5s"}


def _local_client(workers: int):
    import dask
    from dask.distributed import Client, LocalCluster

    # loopback only, free ports: the scheduler always serves its health routes over HTTP (the bokeh
    # dashboard is not installed); give that a free loopback port too instead of the fixed 8787.
    # (The nannies hand this configuration to the worker processes they start.)
    with dask.config.set(QUIET_WORKER):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address="127.0.0.1:0", scheduler_port=0, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run_campaign(spec: CampaignSpec, progress: bool = True,
                 on_result: Callable[[dict], None] | None = None) -> dict:
    """Run every case not done yet; returns the campaign record (also in ``campaign.json``)."""
    spec.out.mkdir(parents=True, exist_ok=True)
    cases = prepare(spec)
    fp = code_fingerprint(spec.config, spec.mode)
    todo, stale = [], 0
    for c in cases:
        have = _result_fingerprint(spec.out / "results" / f"{c.case_id}.json")
        if have != fp:
            todo.append(c)
            stale += have is not None
    if stale:
        log.warning("event=stale_results n=%d fingerprint=%s: run again (made by other code or config)", stale, fp)
    t0 = time.perf_counter()
    done: list[dict] = []
    errors: dict[str, str] = {}
    args = [(c.case_id, str(spec.out / "scenarios" / f"{c.case_id}.toml"), c.source, c.kind, spec.mode,
             str(spec.config), str(spec.out), spec.speedup, fp) for c in todo]
    if todo:
        from dask.distributed import Client, as_completed

        cluster = None
        client = Client(spec.scheduler) if spec.scheduler else None
        if client is None:
            client, cluster = _local_client(spec.workers)
        bar = None
        try:
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=len(cases), initial=len(cases) - len(todo), unit="case", file=sys.stderr)
            futs = [client.submit(run_case, *a, key=f"case-{a[0]}", pure=False) for a in args]
            for fut in as_completed(futs):
                try:
                    r = fut.result()
                    done.append(r)
                    if on_result:
                        on_result(r)
                except Exception as exc:  # one broken case must not stop the campaign
                    errors[str(fut.key)[5:]] = repr(exc)[:500]
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
            client.close()
            if cluster is not None:
                cluster.close()
    wall = time.perf_counter() - t0
    results = load_results(spec.out)
    with open(spec.out / "results.jsonl", "w", encoding="utf-8") as fh:
        for r in results:
            fh.write(json.dumps(r, separators=(",", ":")) + "\n")
    sim_s = sum(r["sim_s"] for r in done)
    rec = {"sources": list(spec.sources), "mode": spec.mode, "seed": spec.seed, "config": str(spec.config),
           "workers": spec.workers if not spec.scheduler else None, "scheduler": spec.scheduler,
           "cases": len(cases), "ran": len(done), "skipped": len(cases) - len(todo), "stale": stale,
           "fingerprint": fp, "errors": errors,
           "wall_s": round(wall, 1), "sim_s": round(sim_s, 1),
           "throughput_sim_per_wall": round(sim_s / wall, 1) if wall > 0 and done else None,
           "worker_wall_s": round(sum(r["wall_s"] for r in done), 1),
           "host_not_ok": sorted(r["case"] for r in done if r.get("host_ok") is False)}
    prev = {}
    cj = spec.out / "campaign.json"
    if cj.exists():
        try:
            prev = json.loads(cj.read_text())
        except ValueError:
            prev = {}
    rec["history"] = (prev.get("history", []) + [{k: rec[k] for k in ("ran", "wall_s", "sim_s", "workers",
                                                                        "throughput_sim_per_wall")}])[-20:]
    cj.write_text(json.dumps(rec, indent=1), encoding="utf-8")
    return rec


def _result_fingerprint(path: Path) -> str | None:
    """The fingerprint a result file was made with ("" for one from before fingerprints); None when
    there is no readable result."""
    try:
        return json.loads(path.read_text(encoding="utf-8")).get("fingerprint", "")
    except (OSError, ValueError):
        return None


def rescore(out: Path) -> int:
    """Score every case again from its stored ground truth (after a change to the evaluator)."""
    from campaign.score import score_run
    from campaign.truth import GroundTruth

    n = 0
    for p in sorted((Path(out) / "results").glob("*.json")):
        npz = Path(out) / "truth" / f"{p.stem}.npz"
        if not npz.is_file():
            continue
        rec = json.loads(p.read_text(encoding="utf-8"))
        rec["score"] = score_run(GroundTruth.load_npz(npz)).to_dict()
        p.write_text(json.dumps(rec, separators=(",", ":")), encoding="utf-8")
        n += 1
    return n


def load_results(out: Path) -> list[dict]:
    out = Path(out)
    res = []
    for p in sorted((out / "results").glob("*.json")):
        try:
            res.append(json.loads(p.read_text(encoding="utf-8")))
        except ValueError:
            log.warning("event=bad_result_file path=%s", p)
    return res


__all__ = ["CampaignSpec", "run_campaign", "run_case", "run_full", "prepare", "load_results"]
