"""``make mutation``: mutmut over the safety core (docs/testing.md), scoped, optionally sampled.

Scope (issue 12): all of service/guidance.py (with guidance_events.py and guidance_text.py), the track table (service/tracktable/*.py, composed
by service/tracks.py), service/ownship.py, service/decision/colregs.py, the encounter memory,
seamanship and resolution (service/decision/memory.py, seamanship.py, resolve.py), the return leg
(service/returnleg.py) and the MAVLink-trust modules of issue 10 (service/modewatch.py,
service/operator.py); ``decide()`` and its emergency search (service/decision/decide.py, solve.py)
and the side/turn constraints and safety score of service/decision/fitness.py (``SCOPE`` below,
mutmut mutant-name patterns: mutmut 3 mutates per function).  The test selection is pyproject's
``[tool.mutmut] pytest_add_cli_args_test_selection`` (mutmut runs, per mutant, only the selected
tests that cover the mutated function, stopping at the first failure).

    python tools/mutation.py                  # every mutant in scope
    python tools/mutation.py --sample 60      # a seeded random sample of up to 60 per module
    python tools/mutation.py --sample 40 --seed 12,13 --rerun-unkilled
                                              # union of two samples; only mutants not yet killed run
    python tools/mutation.py --report         # only print the table of the last run
    python tools/mutation.py --only service/returnleg.py,service/app_return.py
                                              # only these modules of the scope

Runs mutmut at ``nice -n 10`` with ``--max-children`` workers, then prints mutmut's own result
per module (tools/mutation_score.py: score = (killed + timeout) / (total - skipped)).
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import os
import random
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent

# mutmut 3 names: <module>.x_<function>__mutmut_<n>, <module>.xǁ<Class>ǁ<method>__mutmut_<n> ('?' = ǁ)
SCOPE = {
    "service/guidance.py": ["service.guidance.*"],
    "service/guidance_events.py": ["service.guidance_events.*"],   # settings, stats (split from guidance.py)
    "service/guidance_text.py": ["service.guidance_text.*"],       # the operator's words
    "service/tracktable/model.py": ["service.tracktable.model.*"],
    "service/tracktable/store.py": ["service.tracktable.store.*"],
    "service/tracktable/ais.py": ["service.tracktable.ais.*"],
    "service/tracktable/external.py": ["service.tracktable.external.*"],
    "service/tracktable/views.py": ["service.tracktable.views.*"],
    "service/tracktable/lost.py": ["service.tracktable.lost.*"],
    "service/tracktable/manoeuvre.py": ["service.tracktable.manoeuvre.*"],   # manoeuvring targets
    "service/ownship.py": ["service.ownship.*"],
    "service/decision/colregs.py": ["service.decision.colregs.*"],
    "service/decision/decide.py": [          # the use of the emergency search, commitment and memory in decide()
        "service.decision.decide.x__binding__mutmut_*", "service.decision.decide.x_decide__mutmut_*",
        "service.decision.decide.x__result__mutmut_*",
    ],
    "service/decision/solve.py": [           # the emergency (least-bad) search
        "service.decision.solve.x__emergency_offsets__mutmut_*", "service.decision.solve.x__emergency__mutmut_*",
        "service.decision.solve.x__emergency_numpy__mutmut_*",
    ],
    "service/decision/memory.py": ["service.decision.memory.*"],          # latches, past and clear
    "service/decision/seamanship.py": ["service.decision.seamanship.*"],  # commitment, course alone, Rule 17(c)
    "service/decision/resolve.py": ["service.decision.resolve.*"],        # time to clear
    "service/returnleg.py": ["service.returnleg.*"],
    "service/decision/rule17c.py": ["service.decision.rule17c.*"],        # no port return before her CPA
    "service/decision/rule15.py": ["service.decision.rule15.*"],          # no return across a bow (session 16)
    "service/app_return.py": [               # the return to the mission: handing back, advancing past a waypoint
        "service.app_return.x__clear__mutmut_*", "service.app_return.x?ReturnToLeg?*",
    ],
    "service/app_arrival.py": ["service.app_arrival.*"],                  # the stop at the last waypoint (session 23)
    "service/modewatch.py": ["service.modewatch.*"],                      # mode changes believed from heartbeats
    "service/operator.py": ["service.operator.*"],                        # rate-limited operator texts
    "service/decision/fitness.py": [         # side (pass port/starboard) and turn/Rule 8 constraints, safety score
        "service.decision.fitness.x?Fitness?target_violations__mutmut_*",
        "service.decision.fitness.x?Fitness?global_violations__mutmut_*",
        "service.decision.fitness.x?Fitness?violation_numpy__mutmut_*",
        "service.decision.fitness.x?Fitness?safety_score__mutmut_*",
        "service.decision.fitness.x?Fitness?safety_score_numpy__mutmut_*",
    ],
}
PATTERNS = [p for ps in SCOPE.values() for p in ps]
# a cheap mutant, to make mutmut generate the mutants (and collect its test stats) on a first run
BOOTSTRAP = "service.decision.colregs.x__assign__mutmut_1"


def _meta_file(path: str) -> Path:
    """mutmut's result file of a source file."""
    return ROOT / "mutants" / (path + ".meta")


def meta(path: str) -> dict:
    f = _meta_file(path)
    return json.loads(f.read_text()) if f.exists() else {}


def stale(path: str) -> bool:
    """The source changed since mutmut last wrote its results: its mutant names (so a sample) are
    not known until mutmut has generated the mutants again."""
    f = _meta_file(path)
    return not f.exists() or (ROOT / path).stat().st_mtime > f.stat().st_mtime


def names_in_scope(path: str) -> list[str]:
    keys = meta(path).get("exit_code_by_key", {})
    return sorted(k for k in keys if any(fnmatch.fnmatch(k, p) for p in SCOPE[path]))


def selection(sample: int, seeds: str) -> list[str]:
    """Up to ``sample`` mutants per module for each seed (union over the seeds), sorted."""
    out: set[str] = set()
    for seed in (int(x) for x in str(seeds).split(",")):
        for path in SCOPE:
            # one stream per module: adding a module to SCOPE, or a change in another module's
            # mutants, does not redraw this module's sample (a shared stream did, until issue 12)
            rng = random.Random(f"{seed}/{path}")
            names = names_in_scope(path)
            out.update(rng.sample(names, min(sample, len(names))))
    return sorted(out)


_EXIT: dict[str, int | None] = {}


def killed(name: str) -> bool:
    if not _EXIT:
        for path in SCOPE:
            _EXIT.update(meta(path).get("exit_code_by_key", {}))
    from mutmut.stats import status_by_exit_code
    return status_by_exit_code[_EXIT.get(name)] in ("killed", "timeout")


def mutmut(args: list[str], max_children: int, env: dict) -> int:
    cmd = ["nice", "-n", "10", str(BIN / "mutmut"), "run", "--max-children", str(max_children)] + args
    return subprocess.call(cmd, cwd=ROOT, env=env)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=0, help="up to N random mutants per module (0 = all)")
    ap.add_argument("--seed", default="12", help="sample seed(s), comma-separated: the union is taken")
    ap.add_argument("--rerun-unkilled", action="store_true",
                    help="run only mutants not already killed (results of killed ones stand: tests only grow)")
    ap.add_argument("--max-children", type=int, default=2)
    ap.add_argument("--report", action="store_true", help="print the last results only")
    ap.add_argument("--only", default="", help="comma-separated module paths of the scope to run and report")
    a = ap.parse_args(argv)
    global SCOPE, PATTERNS
    if a.only:
        keep = [x.strip() for x in a.only.split(",") if x.strip()]
        unknown = sorted(set(keep) - set(SCOPE))
        if unknown:
            ap.error(f"--only: not in the mutation scope: {', '.join(unknown)} (scope: {', '.join(SCOPE)})")
        SCOPE = {k: v for k, v in SCOPE.items() if k in keep}
        PATTERNS = [p for ps in SCOPE.values() for p in ps]
    env = dict(os.environ)
    env.setdefault("USV_COLAV_MODEL_EXAMPLES", "40")   # the guidance model test, per mutant
    if not a.report:
        if not all(meta(p) for p in SCOPE) or any(stale(p) for p in SCOPE):
            # generate the mutants first: a sample drawn from the old names would not be this seed's
            # (session 9: after a fix to views.py the first run drew from the stale numbering)
            mutmut([BOOTSTRAP], a.max_children, env)
            _EXIT.clear()
        chosen = selection(a.sample, a.seed) if a.sample else None
        if a.rerun_unkilled:
            chosen = [n for n in (chosen or [n for p in SCOPE for n in names_in_scope(p)]) if not killed(n)]
        if chosen is None:
            mutmut(PATTERNS, a.max_children, env)
        elif chosen:
            print(f"mutation: {len(chosen)} mutants to run (sample {a.sample or 'all'}, seed {a.seed})", flush=True)
            mutmut(chosen, a.max_children, env)
    names = selection(a.sample, a.seed) if a.sample else [n for p in SCOPE for n in names_in_scope(p)]
    sys.path.insert(0, str(ROOT / "tools"))
    import mutation_score
    os.chdir(ROOT)
    return mutation_score.main(names)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
