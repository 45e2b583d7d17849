"""Service + plant on each canonical encounter and the paper's Table 3 scenario (real sockets, sped up).

What each test asserts is the seaman's reading of COLREGS Rules 13-17 (the service's default profile):
no separation below the plant's collision radius, the prescribed manoeuvre where the rules prescribe one,
stand-on held where they prescribe it, the mission completed and AUTO resumed.
"""

from __future__ import annotations

import pytest

from e2e_harness import ROVER_AUTO, ROVER_GUIDED, SCENARIOS, assert_safe_and_completed, run_closed_loop

pytestmark = pytest.mark.e2e


def _assert_safe_and_resumed(run) -> None:
    assert_safe_and_completed(run)
    assert run.service.stats.decide_errors == 0


def _first_alteration_deg(run) -> float:
    cmds = run.avoid_decisions()
    assert cmds, "the service never commanded"
    return cmds[0]["decision"]["delta_course_deg"]


def _stood_on_until_in_extremis(run):
    """Rule 17(a)(i): stand-on reported, and no command before the in-extremis gate (17(a)(ii)/(b):
    within its TCPA window, or - a vessel crossing from port - its range).  Returns the first commanded
    decision (None if the service never had to act)."""
    assert any(d["decision"]["action"] == "stand_on" for d in run.decisions), "never reported stand-on"
    first_cmd = next((d for d in run.decisions if d["commanded"] is not None), None)
    if first_cmd is not None:
        s = run.service.settings
        acting = [a for a in first_cmd["decision"]["assessments"] if a["risk"] and a["role"] == "in_extremis"]
        assert acting, "acted with no vessel in extremis"
        assert any(a["tcpa_s"] <= s.in_extremis_tcpa_s + 5.0 or (
            a["encounter"] == "crossing_stand_on" and a["range_m"] <= s.in_extremis_range_m + 5.0)
                   for a in acting), "acted before in extremis"
    return first_cmd


def _took_over(run) -> bool:
    return any(m == ROVER_GUIDED for _, m in run.modes)


async def test_head_on_alters_to_starboard(tmp_path):
    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path)
    assert _took_over(run)
    assert _first_alteration_deg(run) > 5.0        # Rule 14: alter course to starboard
    assert all(d["decision"]["delta_course_deg"] >= 0 for d in run.avoid_decisions()
               if d["decision"]["action"] == "avoid")
    enc = {a["encounter"] for d in run.decisions for a in d["decision"]["assessments"] if a["risk"]}
    assert "head_on" in enc
    _assert_safe_and_resumed(run)
    # handed back: GUIDED was followed by AUTO again
    modes = [m for _, m in run.modes]
    assert modes.index(ROVER_GUIDED) < len(modes) - 1 and modes[-1] == ROVER_AUTO


async def test_crossing_from_starboard_gives_way_to_starboard_and_passes_astern(tmp_path):
    run = await run_closed_loop(SCENARIOS / "crossing_starboard.toml", tmp_path)
    assert _took_over(run)
    assert _first_alteration_deg(run) > 5.0        # Rules 15/16: give way, to starboard
    enc = {a["encounter"] for d in run.decisions for a in d["decision"]["assessments"] if a["risk"]}
    assert "crossing_give_way" in enc
    # passed astern: when the target crossed the own ship's track line the own ship was still south of it
    crossed = [ln for ln in _truth(tmp_path) if ln["targets"][0]["east_m"] <= ln["own"]["east_m"]]
    assert crossed, "the target never crossed ahead of/behind the own ship"
    first = crossed[0]
    assert first["own"]["north_m"] < first["targets"][0]["north_m"], "own ship crossed ahead of the target"
    _assert_safe_and_resumed(run)


async def test_crossing_from_port_stands_on(tmp_path):
    run = await run_closed_loop(SCENARIOS / "crossing_port.toml", tmp_path)
    # Rule 17(a)(i): keep course and speed while the give-way vessel may still act; the service only
    # acts in extremis (17(a)(ii)/(b)) and then not to port for a vessel on its port side (17(c)).
    first_cmd = _stood_on_until_in_extremis(run)
    if first_cmd is not None:
        assert all(d["decision"]["delta_course_deg"] >= -1.0 for d in run.avoid_decisions()), "turned to port"
    _assert_safe_and_resumed(run)


async def test_overtaking_keeps_clear(tmp_path):
    run = await run_closed_loop(SCENARIOS / "overtaking.toml", tmp_path)
    assert _took_over(run)                           # Rule 13: the overtaking vessel keeps out of the way
    enc = {a["encounter"] for d in run.decisions for a in d["decision"]["assessments"] if a["risk"]}
    assert "overtaking" in enc
    _assert_safe_and_resumed(run)


async def test_being_overtaken_stands_on(tmp_path):
    run = await run_closed_loop(SCENARIOS / "being_overtaken.toml", tmp_path)
    enc = {a["encounter"] for d in run.decisions for a in d["decision"]["assessments"] if a["risk"]}
    assert "being_overtaken" in enc
    # Rule 13(d): drawing abeam does not make the overtaking vessel a crossing one (the own ship
    # would become the give-way vessel of a crossing from starboard)
    assert enc == {"being_overtaken"}, enc
    _stood_on_until_in_extremis(run)
    _assert_safe_and_resumed(run)


async def test_table3_multi_obstacle(tmp_path):
    run = await run_closed_loop(SCENARIOS / "table3.toml", tmp_path)
    assert _took_over(run)
    _assert_safe_and_resumed(run)
    assert len({a["id"] for d in run.decisions for a in d["decision"]["assessments"]}) == 4


def _truth(tmp_path):
    import json

    return [json.loads(ln) for ln in (tmp_path / "truth.jsonl").read_text().splitlines() if ln.strip()]
