"""The virtual clock and the lockstep run: sleeps cost no wall time, timers keep their order, threads
still wake the loop, and a lockstep run is deterministic (the same ground truth twice)."""

from __future__ import annotations

import asyncio
import threading
import time

import numpy as np

from campaign.lockstep import LockstepRun, lockstep_config
from campaign.runner import DEFAULT_CONFIG
from campaign.sources import SCENARIO_DIR
from campaign.vclock import VirtualTimeLoop
from service.config import load_config
from sim.scenario import load_scenario


def _run(coro_fn):
    loop = VirtualTimeLoop()
    try:
        return loop.run_until_complete(coro_fn())
    finally:
        loop.close()


def test_an_hour_of_sleeps_takes_no_wall_time_and_keeps_order():
    order = []

    async def main():
        loop = asyncio.get_running_loop()

        async def ticker(name, period, n):
            for _ in range(n):
                await asyncio.sleep(period)
                order.append((round(loop.time(), 6), name))
        await asyncio.gather(ticker("fast", 0.25, 14400), ticker("slow", 60.0, 60))
        return loop.time()

    w0 = time.perf_counter()
    end = _run(main)
    assert abs(end - 3600.0) < 1e-6
    assert time.perf_counter() - w0 < 20.0
    assert order == sorted(order, key=lambda x: x[0])            # virtual time never runs backwards
    assert (60.0, "slow") in order and (60.0, "fast") in order


def test_wait_for_times_out_in_virtual_time():
    async def main():
        loop = asyncio.get_running_loop()
        t0 = loop.time()
        try:
            await asyncio.wait_for(asyncio.sleep(100.0), 3.0)
        except asyncio.TimeoutError:
            return loop.time() - t0
        return None

    assert abs(_run(main) - 3.0) < 1e-6


def test_work_on_a_thread_holds_the_clock():
    # decision.run_in_thread: the decision runs on a worker thread while timers are pending; the
    # virtual clock must not jump over them while the thread works (it takes no virtual time)
    async def main():
        loop = asyncio.get_running_loop()
        t0 = loop.time()
        fired = []
        loop.call_later(0.2, fired.append, "timer")
        value = await asyncio.wait_for(loop.run_in_executor(None, lambda: (time.sleep(0.3), 42)[1]), 1e6)
        return value, loop.time() - t0, fired

    value, dt, fired = _run(main)
    assert value == 42 and dt < 1e-6 and fired == []


def test_a_bare_thread_still_wakes_the_loop():
    async def main():
        loop = asyncio.get_running_loop()
        fut = loop.create_future()
        threading.Thread(target=lambda: (time.sleep(0.05), loop.call_soon_threadsafe(fut.set_result, 42))).start()
        return await fut                       # nothing scheduled: the loop blocks on the real selector

    assert _run(main) == 42


def test_lockstep_run_is_deterministic_and_closes_the_loop():
    sc = load_scenario(SCENARIO_DIR / "crossing_starboard.toml")
    cfg = lockstep_config(load_config(DEFAULT_CONFIG), sc)
    run_a = LockstepRun(sc, cfg)
    a = run_a.run()
    b = LockstepRun(sc, cfg).run()
    assert np.array_equal(a.truth.north_m, b.truth.north_m) and np.array_equal(a.truth.east_m, b.truth.east_m)
    assert a.truth.mode == b.truth.mode
    assert a.service["engagements"] == 1 and a.service["resumes"] == 1 and a.service["exit_code"] == 0
    # the service really flew it: GUIDED for part of the run, then the mission completed in AUTO
    assert "GUIDED" in a.truth.mode and a.truth.mode[-1] == "AUTO" and a.truth.t_mission_complete_s
    # ended 10 s after the mission (or at the scenario's end, whichever is first)
    assert a.sim_s <= min(sc.scenario.duration_s, a.truth.t_mission_complete_s + 10.0) + 0.1
    # the telemetry the service asked for, and only that (docs/campaign.md "Speed"): own ship at
    # 10 Hz, the default streams it never reads stopped on its link (a few frames of them go out
    # before the request is acknowledged)
    seen = run_a.svc.link.stats.by_type
    for name in ("GLOBAL_POSITION_INT", "ATTITUDE"):
        assert abs(seen[name] - 10.0 * a.sim_s) <= 3, (name, seen[name], a.sim_s)
    for name in ("SYS_STATUS", "GPS_RAW_INT", "LOCAL_POSITION_NED", "POSITION_TARGET_GLOBAL_INT"):
        assert seen.get(name, 0) <= 2, (name, seen.get(name))


def test_the_stored_ground_truth_rescores_to_the_runs_own_score(tmp_path):
    # campaign report --rescore scores truth/<case>.npz: it must be the run's ground truth, every
    # sample and mode (the hand-back in the last samples included), so the scores are the run's
    from campaign.score import score_run
    from campaign.truth import GroundTruth

    sc = load_scenario(SCENARIO_DIR / "crossing_starboard.toml")
    truth = LockstepRun(sc, lockstep_config(load_config(DEFAULT_CONFIG), sc)).run().truth
    truth.save_npz(tmp_path / "case.npz")
    back = GroundTruth.load_npz(tmp_path / "case.npz")
    assert back.mode == truth.mode and "GUIDED" in back.mode
    for name in ("t_s", "north_m", "east_m", "cog_rad", "sog_mps"):
        assert np.array_equal(getattr(back, name), getattr(truth, name)), name
    for a, b in zip(back.targets, truth.targets, strict=True):
        assert (a.name, a.mmsi, a.length_m, a.beam_m) == (b.name, b.mmsi, b.length_m, b.beam_m)
        assert all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("north_m", "east_m", "course_rad", "speed_mps"))
    assert score_run(back).to_dict() == score_run(truth).to_dict()


def test_a_ground_truth_file_from_before_session_20_still_loads(tmp_path):
    # the old layout: every 0.5 s, the mode only as "GUIDED or not" (``guided``), no "modes" in the header
    import json

    from campaign.truth import GroundTruth

    t = np.arange(0.0, 2.0, 0.5)
    head = {"name": "old", "waypoints": [[0.0, 0.0], [100.0, 0.0]], "safety_radius_m": 50.0, "duration_s": 2.0,
            "cruise_speed_mps": 5.0, "wp_radius_m": 5.0, "t_mission_complete_s": None,
            "targets": [["T", 200000001, 30.0, 8.0]]}
    np.savez_compressed(tmp_path / "old.npz", header=np.array(json.dumps(head)), t_s=t, north_m=5.0 * t,
                        east_m=0.0 * t, cog_rad=0.0 * t, sog_mps=5.0 + 0.0 * t,
                        guided=np.array([False, True, True, False]), tg0=np.stack([t, t, 0.0 * t, 1.0 + 0.0 * t]))
    gt = GroundTruth.load_npz(tmp_path / "old.npz")
    assert gt.mode == ("AUTO", "GUIDED", "GUIDED", "AUTO") and np.array_equal(gt.north_m, 5.0 * t)
    assert gt.targets[0].name == "T" and gt.targets[0].length_m == 30.0 and np.array_equal(gt.targets[0].speed_mps, 1.0 + 0.0 * t)


def test_lockstep_config_describes_the_plants_boat(tmp_path):
    """The service plans with 1.2 x the scenario's radius, kept from the plant's hull where the
    scenario gives one (as tools/demo.py and the e2e harness do); else the configuration's hull."""
    import tomllib

    from campaign.sources import random_scenario, to_toml
    from sim.scenario import parse_scenario

    base = load_config(DEFAULT_CONFIG)
    sc = load_scenario(SCENARIO_DIR / "head_on.toml")            # own_ship 8.45 x 2.71 m
    cfg = lockstep_config(base, sc)
    assert (cfg.vessel.length_m, cfg.vessel.beam_m) == (8.45, 2.71)
    assert cfg.decision.safety_radius_m == sc.scenario.safety_radius_m * 1.2
    assert cfg.decision_settings().safety_radius_m == cfg.decision.safety_radius_m + cfg.vessel.hull_radius_m
    _, d = random_scenario(0, 1)                                  # no own hull in the file
    assert "length_m" not in d["own_ship"]
    cfg = lockstep_config(base, parse_scenario(tomllib.loads(to_toml(d))))
    assert (cfg.vessel.length_m, cfg.vessel.beam_m) == (base.vessel.length_m, base.vessel.beam_m)
