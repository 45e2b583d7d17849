"""Seamanship regressions through the real loop (issue 9), judged from the plant's ground truth as
another vessel sees the own ship: ``campaign.lockstep`` runs the real service against the plant in
virtual time (deterministic, a few seconds per run) and ``campaign.score`` scores the truth.

Each scenario reproduces a symptom seen before the encounter memory: weaving, dithering without end,
Rule 17(c) port turns, alterations that fall short of 30 deg over ground, speed cuts as first action,
taking the helm without a manoeuvre, and not getting back onto the track."""

from __future__ import annotations

from pathlib import Path

import pytest

from campaign.lockstep import LockstepRun, lockstep_config
from campaign.runner import DEFAULT_CONFIG
from campaign.score import score_run
from service.config import load_config
from sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
CANON = ROOT / "config" / "scenarios"
DATA = ROOT / "tests" / "data" / "seamanship"


def run(path: Path, decision: dict | None = None, **guidance):
    """One scenario in lockstep on the shipped configuration (``guidance``: [guidance] keys changed;
    ``decision``: [decision] keys changed)."""
    sc = load_scenario(path)
    cfg = load_config(DEFAULT_CONFIG)
    if guidance:
        cfg = cfg.model_copy(update={"guidance": cfg.guidance.model_copy(update=guidance)})
    if decision:
        cfg = cfg.model_copy(update={"decision": cfg.decision.model_copy(update=decision)})
    res = LockstepRun(sc, lockstep_config(cfg, sc)).run()
    return res, score_run(res.truth)


def risk_targets(s):
    return [t for t in s.targets if t.risk]


def assert_seamanlike(res, s):
    assert s.min_separation_m >= 1.2 * s.safety_radius_m, s.min_separation_m
    assert not s.weaving, f"weaving: {s.side_reversals} reversals"
    assert s.excursions <= max(1, s.separate_encounters)
    assert s.mission_completed and not s.never_handed_back, (s.mission_completed, s.never_handed_back)
    assert res.truth.mode[-1] == "AUTO"


def test_head_on_one_apparent_alteration_to_starboard_then_back_on_the_leg():
    res, s = run(DATA / "head_on_long.toml")
    assert_seamanlike(res, s)
    (t,) = risk_targets(s)
    assert t.encounter == "head_on" and t.action == "course" and t.first_side == "starboard"
    assert t.observed_alteration_deg >= 30.0            # Rule 8(b), over ground (was 29.6-29.9)
    assert s.engagements == 1 and s.side_reversals <= 1  # out and back: one alteration, one return
    assert s.path_ratio <= 1.10
    assert s.regain_s is not None and s.regain_s <= 30.0  # handed back on the leg, not off it


def test_crossing_from_starboard_gives_way_astern_with_a_course_alteration():
    res, s = run(CANON / "crossing_starboard.toml")
    assert_seamanlike(res, s)
    (t,) = risk_targets(s)
    assert t.encounter == "crossing_give_way" and t.action == "course" and t.first_side == "starboard"
    assert t.observed_alteration_deg >= 30.0 and t.crossed_ahead is False


def test_crossing_from_port_stands_on_then_never_turns_to_port_for_her():
    res, s = run(CANON / "crossing_port.toml")
    assert_seamanlike(res, s)
    (t,) = risk_targets(s)
    assert t.encounter == "crossing_stand_on" and t.held_until_extremis      # Rule 17(a)(i)
    assert t.port_turn is False                                                # Rule 17(c), to her CPA
    assert t.action in ("none", "course") and t.first_side in (None, "starboard")


def test_converging_alongside_is_resolved_and_the_helm_handed_back():
    res, s = run(DATA / "converging_alongside.toml")
    assert_seamanlike(res, s)
    (t,) = risk_targets(s)
    assert t.held_until_extremis and t.port_turn is False
    assert s.engagements == 1 and s.guided_s <= 150.0    # one action that ends it (was: never handed back)


def test_the_return_straight_for_the_waypoint_hands_back_once_steady_on_it():
    res, s = run(DATA / "return_to_waypoint.toml")
    assert_seamanlike(res, s)
    assert s.engagements == 1 and s.mission_completed and not s.never_handed_back
    assert s.path_ratio <= 1.25 and s.guided_s <= 200.0     # was 1.32 and 318 s (steered to the waypoint)


def test_no_takeover_for_a_ship_passing_clear_inside_the_risk_gate():
    res, s = run(DATA / "head_on_inside_gate.toml")
    assert s.engagements == 0 and res.service["setpoints"] == 0          # the mission is left alone
    assert s.mission_completed and s.min_separation_m >= 1.2 * s.safety_radius_m


@pytest.mark.parametrize("name", ["table3", "being_overtaken", "overtaking"])
def test_multi_ship_and_overtaking_encounters_do_not_weave(name):
    res, s = run(CANON / f"{name}.toml")
    assert_seamanlike(res, s)
    _rules_kept(s)


def test_mixed_traffic_keeps_the_rules():
    """Five vessels, two legs: no weaving, starboard for head-on / crossing give-way, no port turn towards
    a vessel on the port side that comes close."""
    res, s = run(CANON / "mixed_traffic.toml")
    assert s.min_separation_m >= 1.2 * s.safety_radius_m and not s.weaving
    _rules_kept(s)


def test_mixed_traffic_completes_the_mission_without_turning_back_for_a_passed_waypoint():
    """The avoidance carries the boat past the first leg's waypoint, well off the leg.  Handing back
    there, the service first makes the next item current (as Rover's finish-line rule would have):
    one engagement, no second encounter, the mission completed (was: AUTO turned back ~100 deg for
    the passed waypoint, into the traffic, and never finished).  The anchored vessel is kept clear of,
    never stood on for (was: crossing stand-on, latched in extremis)."""
    res, s = run(CANON / "mixed_traffic.toml")
    assert s.mission_completed and not s.never_handed_back
    assert s.engagements == 1 and res.service["mission_advances"] == 1
    anchored = next(t for t in s.targets if t.name == "AT ANCHOR")
    assert anchored.encounter == "not_under_way" and anchored.held_until_extremis is None


def _rules_kept(s):
    for t in risk_targets(s):
        # Rule 17(c) for a vessel crossing from port that comes close (within 3 R: the evaluator also
        # flags a return to the track while such a vessel is still hundreds of metres off)
        if t.encounter == "crossing_stand_on" and t.min_separation_m < 3.0 * s.safety_radius_m:
            assert t.port_turn is False, t.name
        if t.encounter in ("head_on", "crossing_give_way") and t.action == "course":
            assert t.first_side == "starboard", t.name


@pytest.mark.parametrize("name", ["head_on_long", "crossing_vessel_stops", "speed_held_at_last_waypoint"])
def test_every_cycle_replays_from_the_decision_log(tmp_path, name):
    """decisions.jsonl holds each cycle's decide() inputs and the memory it returned: re-running any
    cycle with the previous record's memory gives the logged decision (issue 9: memory in the log).
    With a vessel that stops, the report times that confirm her stop are in the log too (session 21).
    A cycle stopped at the last waypoint (session 23) replays to the decision it stopped: the speed
    reduction at the mission velocity (AVOID) or the clear KEEP, its record saying ``hold`` and 0 m/s."""
    import json

    from service.cyclelog import replay_cycle

    sc = load_scenario(DATA / f"{name}.toml")
    cfg = lockstep_config(load_config(DEFAULT_CONFIG), sc, records_dir=tmp_path)
    LockstepRun(sc, cfg).run()
    recs = [json.loads(x) for x in (tmp_path / "decisions.jsonl").read_text().splitlines()]
    settings = cfg.decision_settings()
    acting = stops = 0
    for prev, rec in zip([None] + recs[:-1], recs):
        d = replay_cycle(rec, prev, settings)
        assert d.action.value == rec["decision"]["action"], rec["t_s"]
        assert d.course_rad == pytest.approx(__import__("math").radians(rec["decision"]["course_deg"]), abs=1e-9)
        if rec["decision"].get("hold") == "waypoint_stop":
            stops += 1
            assert rec["decision"]["speed_mps"] == 0.0 and d.speed_mps > 0.0
            assert d.action.value == "keep" or d.speed_mps < rec["input"]["own"][3]
        else:
            assert d.speed_mps == pytest.approx(rec["decision"]["speed_mps"], abs=1e-9)
        assert (d.memory.to_dict() if d.memory else None) == rec["memory"]
        acting += d.action.value in ("avoid", "emergency")
    assert len(recs) > 1000 and acting > 50
    assert (stops > 20) is (name == "speed_held_at_last_waypoint"), stops
    if name == "crossing_vessel_stops":      # her stop was seen with its report time, then released
        mems = [(r["t_s"], m) for r in recs for m in (r["memory"] or {}).get("targets", ())]
        seen = [t for t, m in mems if "stopped_report_s" in m]
        assert seen and not any(t > max(seen) and m["encounter"] == "crossing_give_way" for t, m in mems)
        assert all(len(t) == 9 for r in recs for t in r["input"]["targets"])


def test_a_vessel_between_the_boat_and_its_last_waypoint_is_let_draw_ahead_not_sailed_past():
    res, s = run(DATA / "blocked_last_waypoint.toml")
    assert_seamanlike(res, s)
    assert s.engagements == 1 and s.path_ratio <= 1.10          # was 3 engagements, a weave, 1.40
    assert res.service["slow_approach_cycles"] > 0               # it slackened speed to get there


def test_a_ship_stopped_short_of_the_last_waypoint_costs_one_takeover():
    res, s = run(DATA / "stopped_near_last_waypoint.toml")
    assert_seamanlike(res, s)
    assert s.engagements == 1 and s.path_ratio <= 1.10          # was 6 takeovers, never handed back


def test_the_return_to_the_leg_is_no_port_turn_before_a_crossing_vessels_cpa():
    """Rule 17(c) on the way back (service.decision.rule17c; campaign trafficgen 48: handed back on a
    course 43 deg to port 9 s before the CPA of a vessel crossing from port, 199.45 m off)."""
    res, s = run(DATA / "port_return_before_cpa.toml")
    assert_seamanlike(res, s)
    assert not any(t.port_turn for t in s.targets)
    assert res.service["port_return_waits"] > 0


def test_the_way_back_to_the_last_waypoint_not_clear_is_avoided_from_not_sailed_past():
    """Session 15 (service.app_return._avoid_on_the_way_back; campaign random-0-0536): the parallel
    leg held until the way back was clear, handed back, taken again - five engagements and a weave.
    The avoidance from the course back is what mended it at the 30 deg return of then; at the
    shipped 15 deg the return meets the vessel differently (session 19), so the mechanism is
    checked at 30 and the outcome at both."""
    for deg in (30.0, None):
        res, s = run(DATA / "overtaken_on_the_way_back.toml", **({"return_intercept_deg": deg} if deg else {}))
        assert_seamanlike(res, s)
        assert s.engagements <= 2 and s.side_reversals <= 1
        if deg:
            assert res.service["return_avoid_cycles"] > 0


def test_past_the_last_waypoint_with_a_slow_ship_between_it_slows_and_lets_her_draw_ahead():
    """Session 15 (service.app_return._near_waypoint; campaign random-0-0375): the parallel leg passed
    the waypoint 330 m off with a slow ship between and sailed on 1.3 km; never handed back."""
    res, s = run(DATA / "slow_ship_past_last_waypoint.toml")
    assert_seamanlike(res, s)
    assert s.engagements == 1 and s.path_ratio <= 1.45
    assert res.service["slow_approach_cycles"] > 0


def test_the_way_back_to_the_leg_does_not_cross_the_bow_of_a_vessel_from_starboard():
    """Session 16 (service.decision.rule15; campaign random-0-0303): back on the leg 36 s after the
    alteration, across the bow of a second vessel crossing from starboard outside the risk gate (124 m
    CPA), 235 m ahead of her, passing 110 m off."""
    res, s = run(DATA / "return_across_a_bow.toml")
    assert_seamanlike(res, s)
    assert not any(t.crossed_ahead_any for t in s.targets if t.encounter == "crossing_give_way")
    assert res.service["bow_crossing_holds"] > 0


def test_an_alteration_for_one_vessel_does_not_cross_the_bow_of_another_from_starboard():
    """Session 16 (colregs.crossing_ahead_forbidden; campaign random-0-0777): 33 deg to starboard for a
    vessel being overtaken took the boat 366 m ahead of the bow of another crossing from starboard,
    passing 92 m off."""
    res, s = run(DATA / "alteration_across_a_bow.toml")
    assert_seamanlike(res, s)
    crossing = [t for t in s.targets if t.encounter == "crossing_give_way"]
    assert crossing and not any(t.crossed_ahead_any for t in crossing)


def test_an_in_extremis_alteration_does_not_cross_the_bow_of_a_vessel_converging_from_the_beam():
    """Session 17 (colregs.CROSSING_TO_PORT_RAD; campaign random-0-0834): 33 deg to starboard in extremis
    took the boat 85 m ahead of a vessel on the starboard beam converging at 12 deg."""
    res, s = run(DATA / "converging_across_a_bow.toml")
    assert_seamanlike(res, s)
    crossing = [t for t in s.targets if t.encounter == "crossing_give_way"]
    assert crossing and not any(t.crossed_ahead for t in crossing)
    assert not any(t.port_turn for t in s.targets)


def test_standing_on_past_the_last_waypoint_slows_lets_her_pass_and_completes():
    """Session 17 (app_return._stand_on_arrival; campaign random-0-0232): standing on for a vessel
    alongside to port carried the boat 1 km past its only waypoint, never handed back."""
    res, s = run(DATA / "stand_on_past_last_waypoint.toml")
    assert_seamanlike(res, s)
    assert not any(t.port_turn for t in s.targets)           # the turn back waits for her CPA (Rule 17(c))
    assert res.service["stand_on_arrivals"] > 0


def test_a_crossing_vessel_that_stops_is_passed_clear_without_holding_the_crossing_rule():
    """Session 20 (memory.recall, Rule 3(i); campaign random-0-0996): a vessel crossing from starboard
    stopped off the leg, and the latched "pass astern of her" held a 33 deg alteration long after it
    was needed.  Since session 21 the release waits for her stop to be confirmed (STOP_CONFIRM_S), so
    the scenario has her stop earlier than case 996 (see its header): without the release 246 s in
    GUIDED, path 1.51."""
    res, s = run(DATA / "crossing_vessel_stops.toml")
    assert_seamanlike(res, s)
    (t,) = risk_targets(s)
    assert t.encounter == "crossing_give_way" and t.first_side == "starboard" and t.apparent
    assert s.guided_s <= 150.0, s.guided_s
    assert s.path_ratio <= 1.15, s.path_ratio


def test_the_way_back_holds_an_avoidance_course_that_grazes_a_safety_region():
    """Session 20 (rule15._safe within decide.HOLD_TOLERANCE; campaign random-0-0860): the hold was
    refused for a 0.4 % graze of a vessel's ellipse, and the way back crossed 147 m ahead of the bow of
    a vessel crossing from starboard."""
    res, s = run(DATA / "way_back_across_a_bow_grazing.toml")
    assert_seamanlike(res, s)
    crossing = [t for t in s.targets if t.encounter == "crossing_give_way"]
    assert crossing and not any(t.crossed_ahead_any for t in crossing)
    assert res.service["bow_crossing_holds"] > 0


def test_a_slowly_converging_ship_is_acted_for_at_the_in_extremis_range_by_slackening_speed():
    """Session 23 (Rule 17(b) "so close" in space: ``decision.in_extremis_range_m``; campaign
    random-0-0385): a 112 m ship converging from the port beam at our speed, closing at 1.5 m/s, was
    first acted for 90 m off (TCPA 60 s); 33 deg to starboard then ran beside her for 250 s (path
    1.61).  At 150 m a speed reduction lets her draw ahead and the boat stays on the leg."""
    res, s = run(DATA / "slow_converging_stand_on.toml")
    assert_seamanlike(res, s)
    (t,) = risk_targets(s)
    assert t.encounter == "crossing_stand_on" and t.held_until_extremis and t.port_turn is False
    assert t.action == "speed" and t.apparent                  # Rule 8(e) / 17(a)(ii), >= 25 % of the speed
    assert 120.0 <= t.range_at_action_m <= 155.0, t.range_at_action_m    # at the range, not 90 m
    assert s.min_separation_m >= 1.8 * s.safety_radius_m, s.min_separation_m
    assert s.path_ratio <= 1.01 and s.excursions == 0, (s.path_ratio, s.excursions)
    # without the range gate: acted 90 m off, and the long run beside her
    res0, s0 = run(DATA / "slow_converging_stand_on.toml", decision={"in_extremis_range_m": 0.0})
    (t0,) = risk_targets(s0)
    assert t0.range_at_action_m < 100.0 and s0.path_ratio > 1.3, (t0.range_at_action_m, s0.path_ratio)


def test_a_speed_reduction_held_to_the_last_waypoint_stops_there_and_completes():
    """Session 23 (service.app_arrival; campaign random-0-0662): a speed reduction in extremis for a
    vessel crossing from port, held on the leg until past and clear, carried the boat 219 m past its
    last waypoint and AUTO turned round for it (path 1.32).  It stops at the waypoint instead."""
    res, s = run(DATA / "speed_held_at_last_waypoint.toml")
    assert_seamanlike(res, s)
    risk = [t for t in s.targets if t.encounter == "crossing_stand_on"]
    assert risk and all(t.action == "speed" and t.port_turn is False for t in risk)
    assert res.service["waypoint_stops"] > 0
    assert s.path_ratio <= 1.10, s.path_ratio          # was 1.317: no run past the waypoint and back
