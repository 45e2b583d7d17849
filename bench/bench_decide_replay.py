"""Record every ``decide()`` call of a few lockstep runs, then replay them: the same Decisions? how fast?

    python -m bench.bench_decide_replay record calls.pkl     # on the reference tree (e.g. main)
    python -m bench.bench_decide_replay replay calls.pkl     # on the tree under test: identical? us/call

``record`` runs the canonical mixed_traffic, crossing_port, head_on, overtaking and clutter_20 and the
first four generated cases with 4-5 targets in lockstep, keeping each call's inputs (own ship,
targets, settings, encounter memory, time) and its Decision.  ``replay`` calls ``decide()`` on every
recorded input and compares the Decision with the recorded one (every field but the compute time),
then times the whole replay in CPU time (best of ``--repeat``).  A change meant to be a pure
speed-up must replay identically; it is a quick check before the campaign's track-by-track one
(docs/campaign.md "Speed").  The pickle holds this tree's types: record and replay with the same
``service.decision.types``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pickle
import time
import tomllib


def record(path: str) -> int:
    import service.decision as sd
    from service.decision.decide import decide as _decide
    calls = []

    def rec(own, targets=(), settings=None, memory=None, now_s=None):
        d = _decide(own, targets, settings, memory=memory, now_s=now_s)
        calls.append(((own, list(targets), settings, memory, now_s), d))
        return d

    sd.decide = rec           # ColavService takes service.decision.decide when it is built
    from campaign.lockstep import LockstepRun, lockstep_config
    from campaign.runner import DEFAULT_CONFIG
    from campaign.sources import SCENARIO_DIR, random_scenario, to_toml
    from service.config import load_config
    from sim.scenario import load_scenario, parse_scenario
    base = load_config(DEFAULT_CONFIG)
    scen = [load_scenario(SCENARIO_DIR / f"{n}.toml")
            for n in ("mixed_traffic", "crossing_port", "head_on", "overtaking", "clutter_20")]
    i = k = 0
    while k < 4:
        _, d = random_scenario(99, i, kind="mixed")
        i += 1
        if len(d["targets"]) >= 4:
            scen.append(parse_scenario(tomllib.loads(to_toml(d))))
            k += 1
    for sc in scen:
        LockstepRun(sc, lockstep_config(base, sc)).run()
        print(f"{sc.scenario.name}: {len(calls)} calls so far", flush=True)
    with open(path, "wb") as f:
        pickle.dump(calls, f)
    return 0


def replay(path: str, repeat: int) -> int:
    from service.decision.decide import decide, warmup
    with open(path, "rb") as f:
        calls = pickle.load(f)
    warmup(calls[0][0][2])
    bad = 0
    for args, ref in calls:
        own, targets, settings, memory, now_s = args
        d = decide(own, targets, settings, memory=memory, now_s=now_s)
        if dataclasses.replace(d, compute_time_s=0.0) != dataclasses.replace(ref, compute_time_s=0.0):
            bad += 1
            if bad <= 3:
                print("DIFF", d, "\nREF ", ref)
    print(f"{len(calls) - bad}/{len(calls)} identical decisions")
    best = float("inf")
    for _ in range(repeat):
        c0 = time.process_time()
        for args, _ in calls:
            own, targets, settings, memory, now_s = args
            decide(own, targets, settings, memory=memory, now_s=now_s)
        best = min(best, time.process_time() - c0)
    print(f"{1e6 * best / len(calls):.1f} us CPU per decide() (best of {repeat}, {len(calls)} calls), "
          "load %.2f %.2f %.2f" % os.getloadavg())
    return 1 if bad else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("record", "replay"))
    ap.add_argument("path")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    return record(a.path) if a.what == "record" else replay(a.path, a.repeat)


if __name__ == "__main__":
    raise SystemExit(main())
