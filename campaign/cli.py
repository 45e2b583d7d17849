"""``usv-colav campaign ...`` (also ``python -m campaign ...``).

::

    usv-colav campaign run --source random:1000 --source trafficgen --source config/scenarios \\
        --mode lockstep --workers 2 --out runs/campaign-NAME [--seed 0] [--scheduler tcp://HOST:8786]
    usv-colav campaign report DIR [--rescore]  # DIR/report.html + DIR/summary.md; prints the goals
    usv-colav campaign replay DIR CASE     # one case in full mode (two processes, loopback) + plots
    usv-colav campaign compare DIR_A DIR_B # same outcomes case by case? (e.g. lockstep vs full mode)

The ``usv-colav`` command finds this one through the ``usv_colav.commands`` entry point: the service
itself never imports the campaign (which imports both the service and the plant).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="usv-colav campaign",
                                description="COLREGS scenario campaigns scored from ground truth")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a campaign (resumable: cases done by the same code and config are skipped)")
    r.add_argument("--source", action="append", required=True,
                   help="random:N | trafficgen[:DIR] | a scenario folder or file (repeatable)")
    r.add_argument("--mode", choices=["lockstep", "full"], default="lockstep")
    r.add_argument("--workers", type=int, default=2, help="local Dask worker processes (default 2)")
    r.add_argument("--scheduler", help="a running Dask scheduler, e.g. tcp://HOST:8786 (instead of a local one)")
    r.add_argument("--out", required=True, help="campaign directory")
    r.add_argument("--seed", type=int, default=0, help="seed of the random source")
    r.add_argument("--config", help="service configuration (default config/usv-colav.toml)")
    r.add_argument("--limit", type=int, help="run only the first N cases")
    r.add_argument("--speedup", type=float, default=20.0, help="full mode: the plant's speed-up (default 20)")
    r.add_argument("--no-progress", action="store_true")
    rep = sub.add_parser("report", help="write DIR/report.html and DIR/summary.md")
    rep.add_argument("dir")
    rep.add_argument("--rescore", action="store_true", help="score every case again from DIR/truth/*.npz")
    cp = sub.add_parser("compare", help="two campaigns: the goals side by side over their common cases (before / "
                        "after a change), then case by case outcomes (e.g. lockstep vs full)")
    cp.add_argument("a")
    cp.add_argument("b")
    cp.add_argument("--tol-m", type=float, default=5.0, help="minimum-separation tolerance (default 5 m)")
    cp.add_argument("--changed", action="store_true", help="list only the cases whose outcome differs or whose path "
                    "ratio moved by more than --path-tol")
    cp.add_argument("--path-tol", type=float, default=0.02, help="path-ratio change listed with --changed (default 0.02)")
    rp = sub.add_parser("replay", help="replay one case in full mode (real processes) with its plots")
    rp.add_argument("dir")
    rp.add_argument("case")
    rp.add_argument("--speedup", type=float, default=20.0)
    return p


def _print_goals(out: Path) -> None:
    from campaign.aggregate import by_source, figures, fmt, judge
    from campaign.runner import load_results

    groups = by_source(load_results(out))
    judged = {k: judge(figures(v)) for k, v in groups.items()}
    names = list(groups)
    w = max(len(g["goal"]) for g in judged["all"]) + 1     # the whole goal: a newcomer read a cut one
    print(f"{'goal':<{w}}" + "".join(f"{n + ' (' + str(len(groups[n])) + ')':>22}" for n in names))
    for i, g in enumerate(judged["all"]):
        print(f"{g['goal']:<{w}}" + "".join(
            f"{fmt(judged[n][i]['value']) + ' ' + judged[n][i]['verdict']:>22}" for n in names))


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "run":
        from campaign.runner import DEFAULT_CONFIG, CampaignSpec, run_campaign

        spec = CampaignSpec(sources=args.source, out=Path(args.out), mode=args.mode, workers=max(1, args.workers),
                            seed=args.seed, config=Path(args.config) if args.config else DEFAULT_CONFIG,
                            scheduler=args.scheduler, limit=args.limit, speedup=args.speedup)
        try:
            rec = run_campaign(spec, progress=not args.no_progress)
        except (FileNotFoundError, ValueError) as exc:
            print(f"usv-colav campaign: {exc}", file=sys.stderr)
            return 2
        print(f"campaign: {rec['cases']} cases, ran {rec['ran']} (skipped {rec['skipped']} done by this code, "
              f"ran again {rec['stale']} made by other code or config), "
              f"{len(rec['errors'])} errors, wall {rec['wall_s']} s, {rec['sim_s']} s simulated "
              f"({rec['throughput_sim_per_wall']}x on {rec['workers'] or 'the cluster'})")
        for k, v in list(rec["errors"].items())[:10]:
            print(f"  error {k}: {v}", file=sys.stderr)
        if rec.get("host_not_ok"):
            print(f"campaign: WARNING the host fell behind in {len(rec['host_not_ok'])} full-mode run(s) (plant "
                  f"overruns or skipped decision periods): {', '.join(rec['host_not_ok'][:10])}; their figures "
                  f"are not a fair measure - re-run them on a quieter machine or with a lower --speedup",
                  file=sys.stderr)
        from campaign.report import write_report

        html, md = write_report(spec.out)
        _print_goals(spec.out)
        print(f"written: {html}\n         {md}")
        return 1 if rec["errors"] else 0
    if args.command == "report":
        from campaign.report import write_report

        if args.rescore:
            from campaign.runner import rescore

            print(f"re-scored {rescore(Path(args.dir))} case(s) from their ground truth")
        try:
            html, md = write_report(args.dir)
        except FileNotFoundError as exc:
            print(f"usv-colav campaign: {exc}", file=sys.stderr)
            return 2
        _print_goals(Path(args.dir))
        print(f"written: {html}\n         {md}")
        return 0
    if args.command == "compare":
        from campaign.aggregate import compare, fmt, goals_side_by_side
        from campaign.runner import load_results

        a, b = load_results(Path(args.a)), load_results(Path(args.b))
        for d, res in ((args.a, a), (args.b, b)):
            if not res:
                print(f"usv-colav campaign: no results in {Path(d) / 'results'}", file=sys.stderr)
                return 2
        n, goals = goals_side_by_side(a, b)
        if n == 0:
            print(f"usv-colav campaign: {args.a} and {args.b} have no case in common", file=sys.stderr)
            return 2
        print(f"| goal ({n} cases in both) | A: {args.a} | B: {args.b} |\n|---|---|---|")
        for g in goals:
            print(f"| {g['goal']} | {fmt(g['a'])} {g['a_verdict']} | {fmt(g['b'])} {g['b_verdict']} |")
        rows = compare(a, b, args.tol_m)

        def moved(r) -> bool:
            pa, pb = r["path_a"], r["path_b"]
            return (pa is None) != (pb is None) or (pa is not None and abs(pa - pb) > args.path_tol)
        shown = [r for r in rows if not r["same"] or moved(r)] if args.changed else rows
        print("\n| case | min sep A [m] | min sep B [m] | diff [m] | path A | path B | same outcome |"
              "\n|---|---:|---:|---:|---:|---:|---|")
        for r in shown:
            print(f"| {r['case']} | {r['sep_a_m']} | {r['sep_b_m']} | {r['dsep_m']} | {fmt(r['path_a'])} | "
                  f"{fmt(r['path_b'])} | {'yes' if r['same'] else 'no: ' + '; '.join(r['diffs'])} |")
        same = sum(r["same"] for r in rows)
        listed = f" ({len(shown)} listed: outcome changed or path ratio moved by > {args.path_tol:g})" if args.changed else ""
        print(f"\n{same} of {len(rows)} cases with the same outcomes (min separation within {args.tol_m:g} m){listed}")
        return 0 if same == len(rows) else 1
    if args.command == "replay":
        from campaign.runner import run_full
        from campaign.score import score_run
        from campaign.truth import GroundTruth
        from sim.scenario import load_scenario

        out = Path(args.dir)
        scen = out / "scenarios" / f"{args.case}.toml"
        if not scen.is_file():
            print(f"usv-colav campaign: no case {args.case!r} in {out / 'scenarios'}", file=sys.stderr)
            return 2
        run_dir = out / "replay" / args.case
        truth = run_full(scen, run_dir, speedup=args.speedup)
        from campaign.runner import host_health

        health = host_health(run_dir)
        if not health["host_ok"]:
            print(f"replay: WARNING the host fell behind ({health}): not a fair measure of the service",
                  file=sys.stderr)
        score = score_run(GroundTruth.from_truth_jsonl(truth, load_scenario(scen))).to_dict()
        (run_dir / "score.json").write_text(json.dumps(score, indent=1))
        print((run_dir / "demo.log").read_text(errors="replace")[-4000:])
        print(f"score (ground truth, full mode): min separation {score['min_separation_m']} m, "
              f"flags {score['flags'] or 'none'}; {run_dir / 'score.json'}")
        return 0
    return 2  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
