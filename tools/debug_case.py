"""Run one scenario in lockstep with decision records and print the guidance timeline (a debugging aid).

    .venv/bin/python tools/debug_case.py SCENARIO.toml [OUT_DIR] [--every N]
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from campaign.lockstep import LockstepRun, lockstep_config
from campaign.score import score_run
from service.config import load_config
from sim.scenario import load_scenario


def main(argv: list[str]) -> int:
    path = Path(argv[0])
    out = Path(argv[1]) if len(argv) > 1 and not argv[1].startswith("--") else Path("/tmp/debug_case")
    every = int(argv[argv.index("--every") + 1]) if "--every" in argv else 5
    sc = load_scenario(path)
    cfg = lockstep_config(load_config(Path(__import__("os").environ.get("DBG_CFG", "config/usv-colav.toml"))), sc, records_dir=out)
    res = LockstepRun(sc, cfg).run()
    s = score_run(res.truth)
    last = None
    for i, line in enumerate((out / "decisions.jsonl").read_text().splitlines()):
        r = json.loads(line)
        d = r["decision"]
        mem = r.get("memory") or {}
        key = (r["state"], d["action"], round(d["course_deg"]), (mem.get("manoeuvre") or {}).get("turn"))
        if key != last or i % (every * 25) == 0:
            risky = [f"{a['id'][-4:]}:{a['encounter'][:8]}/{a['role'][:5]} r{a['range_m']:.0f} d{a['dcpa_m']:.0f} "
                     f"t{a['tcpa_s']:.0f}" for a in d["assessments"] if a["risk"]]
            act = [f"{m['id'][-4:]}:{m['encounter'][:8]}/{m['role'][:5]}" for m in mem.get("targets", [])]
            print(f"t={r['t_s']:6.1f} {r['state']:8s} {d['action']:9s} cmd={d['course_deg']:5.1f} "
                  f"v={d['speed_mps']:.2f} own={r['own']['course_deg']:5.1f} {d.get('reason', '')[:60]!r} "
                  f"risk={risky} mem={act}")
            last = key
    keys = ("min_separation_m", "weaving", "excursions", "separate_encounters", "guided_s", "engagements",
            "never_handed_back", "mission_completed", "mission_reachable", "path_ratio", "flags")
    print({k: v for k, v in s.to_dict().items() if k in keys})
    for t in s.targets:
        print(t)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
