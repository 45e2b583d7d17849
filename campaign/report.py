"""``usv-colav campaign report DIR``: a self-contained HTML page and a markdown summary.

``DIR/report.html``: the goals table (PASS / FAIL) per source set and overall, the failing runs worst
first with the command that replays each, a trajectory thumbnail per case (inline SVG: own ship, its
GUIDED stretches, targets, the safety circle at the closest approach) and histograms of the minimum
separation and the path ratio.  No scripts, no external files.  ``DIR/summary.md``: the same figures.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

from campaign.aggregate import by_source, figures, fmt, judge
from campaign.runner import load_results
from campaign.score import severity

COLOURS = ("#d62728", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22")


def _replay_cmd(out: Path, r: dict) -> str:
    return f"usv-colav campaign replay {out} {r['case']}   # or: make demo DEMO_ARGS=\"--scenario {r['scenario']}\""


def _thumb(r: dict, size: int = 180) -> str:
    tr = r.get("track") or {}
    own = tr.get("own") or [[], []]
    pts = [(n, e) for n, e in zip(*own)]
    if not pts:
        return "<svg width='%d' height='%d'></svg>" % (size, size)
    tg = tr.get("targets", [])
    # crop to the encounter: the own track plus targets within 600 m of it
    ns = [p[0] for p in pts]
    es = [p[1] for p in pts]
    lo_n, hi_n, lo_e, hi_e = min(ns) - 100, max(ns) + 100, min(es) - 100, max(es) + 100
    span = max(hi_n - lo_n, hi_e - lo_e, 200.0)
    cn, ce = (lo_n + hi_n) / 2, (lo_e + hi_e) / 2
    k = size / span

    def xy(n, e):   # north up, east right, pixels
        return (e - (ce - span / 2)) * k, (cn + span / 2 - n) * k

    def line(seq, colour, width=1.2, dash=""):
        if len(seq) < 2:
            return ""
        d = " ".join(f"{x:.1f},{y:.1f}" for x, y in (xy(n, e) for n, e in seq))
        return f"<polyline points='{d}' fill='none' stroke='{colour}' stroke-width='{width}' {dash}/>"

    parts = [f"<svg xmlns='http://www.w3.org/2000/svg' width='{size}' height='{size}' "
             f"style='background:#f4f8fb;border:1px solid #ccd'>"]
    wps = tr.get("waypoints") or []
    if len(wps) > 1:
        parts.append(line([tuple(w) for w in wps], "#999", 1, "stroke-dasharray='4 3'"))
    sc = r.get("score", {})
    for i, t in enumerate(tg):
        seq = [(n, e) for n, e in zip(t["n"], t["e"]) if abs(n - cn) < span and abs(e - ce) < span]
        parts.append(line(seq, COLOURS[i % len(COLOURS)]))
    parts.append(line(pts, "#1f77b4", 1.6))
    guided = tr.get("guided") or []
    run: list = []
    for p, g in zip(pts, guided):
        if g:
            run.append(p)
        elif run:
            parts.append(line(run, "#2ca02c", 3))
            run = []
    if run:
        parts.append(line(run, "#2ca02c", 3))
    # safety circle around the closest target at its closest approach
    tmin = None
    for t in sc.get("targets", []):
        if tmin is None or (t["min_separation_m"] or 1e9) < (tmin["min_separation_m"] or 1e9):
            tmin = t
    if tmin is not None and tr.get("t_s"):
        ts = tr["t_s"]
        j = min(range(len(ts)), key=lambda i: abs(ts[i] - tmin["t_min_separation_s"]))
        x, y = xy(pts[j][0], pts[j][1])
        rad = (sc.get("safety_radius_m") or 50.0) * k
        parts.append(f"<circle cx='{x:.1f}' cy='{y:.1f}' r='{rad:.1f}' fill='none' stroke='#d62728' "
                     f"stroke-dasharray='2 2'/>")
    parts.append("</svg>")
    return "".join(parts)


def _hist(values: list[float], title: str, unit: str, lines: tuple = (), bins: int = 24) -> str:
    w, h, pad = 420, 180, 30
    vals = [v for v in values if v is not None and math.isfinite(v)]
    if not vals:
        return f"<p>{html.escape(title)}: no data</p>"
    lo, hi = min(vals + [x for x, _ in lines]), max(vals + [x for x, _ in lines])
    if hi - lo < 1e-9:
        hi = lo + 1.0
    counts = [0] * bins
    for v in vals:
        counts[min(bins - 1, int((v - lo) / (hi - lo) * bins))] += 1
    cmax = max(counts)
    bw = (w - 2 * pad) / bins
    out = [f"<figure><svg xmlns='http://www.w3.org/2000/svg' width='{w}' height='{h}' style='background:#fff'>"]
    for i, c in enumerate(counts):
        bh = (h - 2 * pad) * c / cmax
        out.append(f"<rect x='{pad + i * bw:.1f}' y='{h - pad - bh:.1f}' width='{bw - 1:.1f}' height='{bh:.1f}' "
                   f"fill='#4c78a8'><title>{c}</title></rect>")
    for x, label in lines:
        px = pad + (x - lo) / (hi - lo) * (w - 2 * pad)
        out.append(f"<line x1='{px:.1f}' x2='{px:.1f}' y1='{pad - 10}' y2='{h - pad}' stroke='#d62728'/>"
                   f"<text x='{px + 3:.1f}' y='{pad - 12}' font-size='10' fill='#d62728'>{html.escape(label)}</text>")
    out.append(f"<text x='{pad}' y='{h - 8}' font-size='11'>{lo:.3g}</text>"
               f"<text x='{w - pad - 30}' y='{h - 8}' font-size='11'>{hi:.3g} {html.escape(unit)}</text>")
    out.append(f"</svg><figcaption>{html.escape(title)} ({len(vals)} runs, tallest bar {cmax})</figcaption></figure>")
    return "".join(out)


def _goal_rows(groups: dict) -> tuple[list[str], list[list[str]]]:
    names = list(groups)
    judged = {k: judge(figures(v)) for k, v in groups.items()}
    rows = []
    for i, g in enumerate(judged[names[-1]]):
        row = [g["goal"]]
        for k in names:
            j = judged[k][i]
            row.append(f"{fmt(j['value'])} {j['verdict']}")
        rows.append(row)
    return names, rows


def write_report(out: str | Path) -> tuple[Path, Path]:
    out = Path(out)
    results = load_results(out)
    if not results:
        raise FileNotFoundError(f"no results in {out / 'results'}")
    meta = {}
    if (out / "campaign.json").exists():
        meta = json.loads((out / "campaign.json").read_text())
    groups = by_source(results)
    names, rows = _goal_rows(groups)
    fig_all = figures(results)
    fails = sorted((r for r in results if r["score"].get("flags")), key=lambda r: -severity(r["score"]))
    # ---------------------------------------------------------------- markdown
    md = [f"# Campaign {out.name}", "",
          f"{len(results)} runs ({', '.join(f'{k} {len(v)}' for k, v in groups.items() if k != 'all')}); "
          f"mode {meta.get('mode', '?')}; wall {meta.get('wall_s', '?')} s for the last {meta.get('ran', '?')} "
          f"case(s) on {meta.get('workers', '?')} worker(s).", "",
          "| goal | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    md += ["| " + " | ".join(r) + " |" for r in rows]
    md += ["", "| figure (all runs) | value |", "|---|---:|"]
    md += [f"| {k} | {fmt(v)} |" for k, v in fig_all.items() if not isinstance(v, dict)]
    md += ["", f"encounters at onset: {json.dumps(fig_all['encounters'])}", "",
           f"## Failing runs, worst first ({len(fails)})", "",
           "| case | source | min sep [m] | R [m] | flags | replay |", "|---|---|---:|---:|---|---|"]
    for r in fails[:40]:
        s = r["score"]
        md.append(f"| {r['case']} | {r['source']} | {fmt(s['min_separation_m'])} | {fmt(s['safety_radius_m'])} | "
                  f"{', '.join(s['flags'])} | `make demo DEMO_ARGS=\"--scenario {r['scenario']}\"` |")
    md_path = out / "summary.md"
    md_path.write_text("\n".join(md) + "\n", encoding="utf-8")
    # ---------------------------------------------------------------- html
    e = html.escape
    h = ["<!doctype html><html><head><meta charset='utf-8'><title>usv-colav campaign " + e(out.name) + "</title>",
         "<style>body{font-family:sans-serif;margin:1.5em;color:#222}table{border-collapse:collapse;margin:1em 0}"
         "td,th{border:1px solid #bbb;padding:3px 7px;font-size:13px}th{background:#e8eef4}"
         ".PASS{background:#dff0d8}.FAIL{background:#f2dede}.thumbs{display:flex;flex-wrap:wrap;gap:8px}"
         ".thumbs div{font-size:11px;width:184px}figure{display:inline-block;margin:0 1em}code{font-size:11px}</style>",
         "</head><body>", f"<h1>Campaign {e(out.name)}</h1>",
         f"<p>{len(results)} runs; mode {e(str(meta.get('mode', '?')))}; sources {e(', '.join(meta.get('sources', [])))}. "
         "Every figure is from the plant's ground truth (as another vessel sees the own ship).</p>",
         "<h2>Goals</h2><table id='goals'><tr><th>goal</th>" + "".join(f"<th>{e(n)} ({len(groups[n])})</th>" for n in names) + "</tr>"]
    for r in rows:
        cells = "".join(f"<td class='{c.rsplit(' ', 1)[-1]}'>{e(c)}</td>" for c in r[1:])
        h.append(f"<tr><td>{e(r[0])}</td>{cells}</tr>")
    h.append("</table>")
    h.append(_hist([r["score"]["min_separation_m"] for r in results], "minimum separation", "m",
                   lines=((50.0, "R"), (60.0, "1.2R"))))
    h.append(_hist([r["score"]["path_ratio"] for r in results if r["score"]["path_ratio"] is not None],
                   "path ratio", "", lines=((1.05, "1.05"), (1.25, "1.25"))))
    h.append("<h2>Figures (all runs)</h2><table>")
    h += [f"<tr><td>{e(k)}</td><td>{e(fmt(v) if not isinstance(v, dict) else json.dumps(v))}</td></tr>"
          for k, v in fig_all.items()]
    h.append("</table>")
    h.append(f"<h2>Failing runs, worst first ({len(fails)})</h2><table id='failures'><tr><th>case</th><th>source</th>"
             "<th>min sep [m]</th><th>flags</th><th>replay</th></tr>")
    for r in fails[:200]:
        s = r["score"]
        h.append(f"<tr><td>{e(r['case'])}</td><td>{e(r['source'])}</td><td>{e(fmt(s['min_separation_m']))}</td>"
                 f"<td>{e(', '.join(s['flags']))}</td><td><code>{e(_replay_cmd(out, r))}</code></td></tr>")
    h.append("</table><h2>Every case</h2><p>blue: own ship (green where the autopilot was in GUIDED), grey dashes: "
             "the mission, colours: targets, red dashes: the safety radius at the closest approach.</p><div class='thumbs'>")
    for r in sorted(results, key=lambda r: -severity(r["score"]))[:400]:
        s = r["score"]
        h.append(f"<div>{_thumb(r)}<br><b>{e(r['case'])}</b> {e(fmt(s['min_separation_m']))} m "
                 f"{e(' '.join(s['flags']))}</div>")
    h.append("</div></body></html>")
    html_path = out / "report.html"
    html_path.write_text("\n".join(h), encoding="utf-8")
    return html_path, md_path


__all__ = ["write_report"]
