"""Campaign figures and the goals they are judged against (pure: result dicts in, figures out).

The goals are the seamanship issue's (COLREGS Rules 8, 13-17 as another vessel sees them), computed
per source set (random, trafficgen, canonical) and over all runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

GIVE_WAY_TURN = ("head_on", "crossing_give_way")
STAND_ON = ("crossing_stand_on", "being_overtaken")


@dataclass(frozen=True)
class Goal:
    key: str
    text: str
    op: str          # "<=" | ">=" | "=="
    target: float
    unit: str = "%"


GOALS = (
    Goal("below_radius", "runs below the safety radius", "==", 0, "runs"),
    Goal("margin_ok_pct", "runs with separation >= 1.2 x the radius", ">=", 99.0),
    Goal("weaving_pct", "weaving runs (course swinging > 15 deg stbd <-> port)", "<=", 1.0),
    Goal("one_excursion_pct", "runs with at most one excursion per separate encounter", ">=", 95.0),
    Goal("missions_completed_pct", "missions completed (of those reachable)", ">=", 100.0),
    Goal("path_ratio_mean", "path ratio, mean", "<=", 1.05, ""),
    Goal("path_ratio_max", "path ratio, max", "<=", 1.25, ""),
    Goal("give_way_stbd_apparent_pct", "give-way first alterations to starboard and >= 30 deg observed "
         "(head-on / crossing, course altered)", ">=", 95.0),
    Goal("crossed_ahead", "crossing give-way targets whose bow was crossed, close quarters (< 4 R)", "==", 0, "targets"),
    Goal("stand_on_held_pct", "stand-on held until in extremis (pure stand-on runs)", ">=", 95.0),
    Goal("rule17c_port_turns", "Rule 17(c) port turns for a vessel crossing from port (close quarters, < 4 R)", "==", 0,
         "targets"),
)


def _pct(n: int, d: int) -> float | None:
    return None if d == 0 else 100.0 * n / d


def figures(results: list[dict]) -> dict:
    """The campaign figures of a list of per-case results (each with its ``score``)."""
    runs = [r["score"] for r in results]
    n = len(runs)
    tg = [t for s in runs for t in s["targets"]]
    risk = [t for t in tg if t.get("risk")]
    gw = [t for t in risk if t["encounter"] in GIVE_WAY_TURN and t["action"] == "course"]
    gw_ok = [t for t in gw if t["first_side"] == "starboard" and (t["observed_alteration_deg"] or 0) >= 30.0]
    gw_all = [t for t in risk if t["encounter"] in ("head_on", "crossing_give_way", "overtaking")]
    obs = sorted(t["observed_alteration_deg"] for t in gw if t["observed_alteration_deg"] is not None)
    pure = [s for s in runs if any(t.get("risk") for t in s["targets"])
            and all(t["encounter"] in STAND_ON for t in s["targets"] if t.get("risk"))]
    pure_t = [t for s in pure for t in s["targets"] if t.get("risk")]
    held = [t for t in pure_t if t.get("held_until_extremis")]
    reach = [s for s in runs if s["mission_reachable"]]
    done = [s for s in reach if s["mission_completed"]]
    pr = [s["path_ratio"] for s in runs if s.get("path_ratio") is not None]
    sep = [s["min_separation_m"] for s in runs if s.get("min_separation_m") is not None]
    with_enc = [s for s in runs if s["separate_encounters"]]
    first_speed = [t for t in gw_all if t["action"] == "speed"]
    enc_counts: dict[str, int] = {}
    for t in risk:
        enc_counts[t["encounter"]] = enc_counts.get(t["encounter"], 0) + 1
    return {
        "runs": n,
        "targets": len(tg), "risk_encounters": len(risk), "encounters": enc_counts,
        "below_radius": sum(bool(s["below_radius"]) for s in runs),
        "near_misses": sum(bool(s["near_miss"]) for s in runs),
        "collisions": sum(bool(s["collision"]) for s in runs),
        "margin_ok_pct": _pct(sum(not s["below_margin"] for s in runs), n),
        "min_separation_m": min(sep) if sep else None,
        "weaving_runs": sum(bool(s["weaving"]) for s in runs), "weaving_pct": _pct(sum(bool(s["weaving"]) for s in runs), n),
        "one_excursion_pct": _pct(sum(s["excursions"] <= s["separate_encounters"] for s in with_enc), len(with_enc)),
        "never_handed_back": sum(bool(s["never_handed_back"]) for s in runs),
        "missions_reachable": len(reach), "missions_not_completed": len(reach) - len(done),
        "missions_waypoint_occupied": sum(s.get("waypoint_occupied_by") is not None for s in runs),
        "missions_completed_pct": _pct(len(done), len(reach)),
        "path_ratio_mean": sum(pr) / len(pr) if pr else None, "path_ratio_max": max(pr) if pr else None,
        "give_way_course_actions": len(gw), "give_way_stbd_apparent_pct": _pct(len(gw_ok), len(gw)),
        "give_way_stbd_pct": _pct(sum(t["first_side"] == "starboard" for t in gw), len(gw)),
        "give_way_apparent_pct": _pct(sum((t["observed_alteration_deg"] or 0) >= 30 for t in gw), len(gw)),
        "give_way_observed_deg_median": obs[len(obs) // 2] if obs else None,
        "give_way_first_action_speed": len(first_speed),
        "give_way_no_action": sum(t["action"] == "none" for t in gw_all),
        "crossed_ahead": sum(bool(t.get("crossed_ahead")) for t in risk),
        "crossed_ahead_any_range": sum(bool(t.get("crossed_ahead_any", t.get("crossed_ahead"))) for t in risk),
        "ahead_of_beam_at_cpa": sum(bool(t.get("ahead_of_beam_at_cpa")) for t in risk),
        "pure_stand_on_runs": len(pure), "stand_on_held_pct": _pct(len(held), len(pure_t)),
        "rule17c_port_turns": sum(bool(t.get("port_turn")) for t in risk),
        "port_turns_wherever_she_was": sum(bool(t.get("port_turn_class_at_onset", t.get("port_turn"))) for t in risk),
        "port_turns_at_any_range": sum(bool(t.get("port_turn_after_onset", t.get("port_turn"))) for t in risk),
        "port_turns_incl_under_way_at_onset": sum(bool(t.get("port_turn_any", t.get("port_turn"))) for t in risk),
        "guided_s_mean": sum(s["guided_s"] for s in runs) / n if n else None,
        "regain_s_mean": _mean([s["regain_s"] for s in runs if s.get("regain_s") is not None]),
    }


def _mean(xs):
    return sum(xs) / len(xs) if xs else None


def judge(fig: dict) -> list[dict]:
    """Each goal with its measured value and PASS / FAIL (``n/a`` when nothing was measured)."""
    out = []
    for g in GOALS:
        v = fig.get(g.key)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            verdict = "n/a"
        elif g.op == "<=":
            verdict = "PASS" if v <= g.target + 1e-9 else "FAIL"
        elif g.op == ">=":
            verdict = "PASS" if v >= g.target - 1e-9 else "FAIL"
        else:
            verdict = "PASS" if abs(v - g.target) < 1e-9 else "FAIL"
        out.append({"key": g.key, "goal": f"{g.text} {g.op} {g.target:g}{(' ' + g.unit) if g.unit else ''}",
                    "value": v, "verdict": verdict})
    return out


def by_source(results: list[dict]) -> dict[str, list[dict]]:
    groups: dict[str, list[dict]] = {}
    for r in results:
        groups.setdefault(r.get("source", "?"), []).append(r)
    order = {"random": 0, "trafficgen": 1, "canonical": 2}
    out = {k: groups[k] for k in sorted(groups, key=lambda k: order.get(k, 9))}
    out["all"] = list(results)
    return out


def fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.3f}" if abs(v) < 10 else f"{v:.1f}"
    return str(v)


__all__ = ["GOALS", "figures", "judge", "by_source", "fmt", "compare", "goals_side_by_side"]


def goals_side_by_side(a: list[dict], b: list[dict]) -> tuple[int, list[dict]]:
    """The goals (``judge``) of two campaigns over the cases both have - the figures a change to the
    decision or the guidance is quoted with, before and after: ``(cases, rows)``, each row the goal's
    text and its value and verdict in ``a`` and in ``b``."""
    common = {r["case"] for r in a} & {r["case"] for r in b}
    ja = judge(figures([r for r in a if r["case"] in common]))
    jb = judge(figures([r for r in b if r["case"] in common]))
    return len(common), [{"goal": x["goal"], "a": x["value"], "a_verdict": x["verdict"], "b": y["value"],
                          "b_verdict": y["verdict"]} for x, y in zip(ja, jb)]


def compare(a: list[dict], b: list[dict], tol_m: float = 5.0) -> list[dict]:
    """Case by case, do two campaigns (e.g. lockstep and full mode) reach the same outcomes?  Same
    encounter class, first action and side per target, same flags, mission outcome and engagements,
    and minimum separation within ``tol_m``.  Each row also has both path ratios (``path_a`` /
    ``path_b``, None where not measured), which do not count in ``same``."""
    bb = {r["case"]: r["score"] for r in b}
    out = []
    for r in a:
        sb = bb.get(r["case"])
        if sb is None:
            continue
        sa = r["score"]
        diffs = []
        for ta, tb in zip(sa["targets"], sb["targets"]):
            for k in ("encounter", "action", "first_side"):
                if ta[k] != tb[k]:
                    diffs.append(f"{ta['name']}.{k}: {ta[k]} / {tb[k]}")
        for k in ("mission_completed", "engagements", "never_handed_back"):
            if sa[k] != sb[k]:
                diffs.append(f"{k}: {sa[k]} / {sb[k]}")
        if set(sa["flags"]) != set(sb["flags"]):
            diffs.append(f"flags: {sorted(sa['flags'])} / {sorted(sb['flags'])}")
        dsep = abs((sa["min_separation_m"] or 0.0) - (sb["min_separation_m"] or 0.0))
        if dsep > tol_m:
            diffs.append(f"min separation {sa['min_separation_m']} / {sb['min_separation_m']} m")
        out.append({"case": r["case"], "sep_a_m": sa["min_separation_m"], "sep_b_m": sb["min_separation_m"],
                    "dsep_m": round(dsep, 2), "path_a": sa.get("path_ratio"), "path_b": sb.get("path_ratio"),
                    "same": not diffs, "diffs": diffs})
    return out
