"""service.app with a fake autopilot (sped up 10-20x) and fake or real decide(): the whole loop."""

from __future__ import annotations

import asyncio
import dataclasses
import json
import math
import os
import socket
import sys
import time

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from service_fake_autopilot import AUTO, GUIDED, MANUAL, FakeAutopilot  # noqa: E402

from service.app import ColavService  # noqa: E402
from service.config import load_config  # noqa: E402
from service.decision.types import (  # noqa: E402
    Action, Decision, Encounter, Role, Side, TargetAssessment,
)
from service.guidance import State  # noqa: E402


def make_cfg(url, tmp_path, records=None, **guidance):
    g = dict(clear_cycles=3, clear_time_s=1.0, mode_timeout_s=0.5, shutdown_timeout_s=3.0)
    g.update(guidance)
    return load_config(
        None,
        vessel={"name": "t1"},
        mavlink={"url": url, "heartbeat_period_s": 0.1, "heartbeat_timeout_s": 1.0,
                 "command_timeout_s": 0.3, "command_retries": 2},
        ais={"nmea_udp": "127.0.0.1:0"},
        zenoh={"enabled": False},
        guidance=g,
        records={"dir": str(tmp_path / "run"), **(records or {})},
    )


class ScriptedDecide:
    """decide() stand-in: AVOID to 045 deg at 2 m/s while ``threat``, else KEEP with the target past CPA."""

    def __init__(self):
        self.threat = False
        self.calls = 0
        self.fail = False

    def __call__(self, own, targets, settings):
        self.calls += 1
        if self.fail:
            raise RuntimeError("boom")
        if self.threat:
            a = TargetAssessment("mmsi:123", Encounter.HEAD_ON, Role.GIVE_WAY, Side.PORT, 300.0, 0.0, 0.0,
                                 10.0, 60.0, True, True, True)
            return Decision(Action.AVOID, math.radians(45.0), 2.0, math.radians(45.0), -1.0, 1.0, True, (a,))
        a = TargetAssessment("mmsi:123", Encounter.NO_RISK, Role.NONE, Side.ANY, 300.0, 0.0, 0.0,
                             200.0, -30.0, False, False, False)
        return Decision(Action.KEEP, own.course_rad, own.speed_mps, 0.0, 0.0, 0.0, True, (a,))


async def until(pred, timeout_s=5.0, step=0.01):
    for _ in range(int(timeout_s / step)):
        if pred():
            return True
        await asyncio.sleep(step)
    return pred()


class Rig:
    def __init__(self, ap, svc, task, fake):
        self.ap, self.svc, self.task, self.fake = ap, svc, task, fake

    async def stop(self, timeout_s=6.0):
        self.svc.request_stop()
        t0 = time.monotonic()
        rc = await asyncio.wait_for(self.task, timeout_s)
        return rc, time.monotonic() - t0


async def start_rig(tmp_path, *, time_scale=10.0, decide=None, records=None, **guidance):
    ap = FakeAutopilot(time_scale=time_scale, hb_period_s=0.05)
    url = await ap.start()
    fake = decide if decide is not None else ScriptedDecide()
    svc = ColavService(make_cfg(url, tmp_path, records, **guidance), decide_fn=fake, warm_up=False)
    task = asyncio.create_task(svc.run())
    assert await until(lambda: svc.guidance.state is State.TRANSIT, 5.0), svc.guidance.reason
    return Rig(ap, svc, task, fake)


@pytest.fixture
async def rig(tmp_path):
    r = await start_rig(tmp_path)
    try:
        yield r
    finally:
        if not r.task.done():
            r.svc.request_stop()
            await asyncio.wait_for(r.task, 10)
        await r.ap.close()


def _autopilot_intervals(setpoints, t_from):
    ts = [t for t, _ in setpoints if t >= t_from]
    return [b - a for a, b in zip(ts, ts[1:])]


async def test_avoid_and_resume_cycle(rig, tmp_path):
    ap, svc, fake = rig.ap, rig.svc, rig.fake
    # decisions run at 5 Hz of *autopilot* time: 10x SITL -> ~50 cycles per wall second
    assert await until(lambda: svc.stats.decisions >= 10)
    assert ap.mode == AUTO and not ap.setpoints
    fake.threat = True
    assert await until(lambda: ap.mode == GUIDED and svc.guidance.state is State.AVOID)
    assert any("COLAV: give-way head-on MMSI 123" in t for t in ap.statustexts)
    # setpoints stream at >= 2 Hz in autopilot time, velocity only, course 045 at 2 m/s
    t_guided = ap.mode_log[-1][0]
    assert await until(lambda: len([1 for t, _ in ap.setpoints if t > t_guided + 3.0]) >= 3)
    gaps = _autopilot_intervals(ap.setpoints, t_guided)
    assert max(gaps) <= 0.5 + 0.11, gaps     # + one fake-autopilot tick of jitter
    _, sp = ap.setpoints[-1]
    assert sp.type_mask == 3527
    assert math.degrees(math.atan2(sp.vy, sp.vx)) == pytest.approx(45.0, abs=0.01)
    assert math.hypot(sp.vx, sp.vy) == pytest.approx(2.0, abs=1e-4)
    # the fake follows the setpoint; own ship course in the service follows
    assert await until(lambda: svc.last_own is not None and abs(math.degrees(svc.last_own.course_rad) - 45) < 1)
    # threat passes: resume AUTO after the hysteresis (3 cycles and 1 s of autopilot time)
    fake.threat = False
    assert await until(lambda: ap.mode == AUTO and svc.guidance.state is State.TRANSIT)
    assert await until(lambda: any(t == "COLAV: resumed AUTO" for t in ap.statustexts))   # sent on confirmation: in flight
    n = len(ap.setpoints)
    await asyncio.sleep(0.2)
    assert len(ap.setpoints) == n            # no setpoints once handed back
    rc, dt = await rig.stop()
    assert rc == 0 and dt < 4.0
    lines = (tmp_path / "run" / "decisions.jsonl").read_text().splitlines()
    recs = [json.loads(x) for x in lines]
    assert len(recs) == svc.stats.decisions >= 20
    states = {r["state"] for r in recs}
    assert {"transit", "avoid"} <= states
    avoid = [r for r in recs if r["state"] == "avoid" and r["decision"]["action"] == "avoid"]
    assert avoid and avoid[-1]["commanded"]["course_deg"] == pytest.approx(45.0)
    # while engaged, decide() alters the mission velocity (000 at 3 m/s), not the altered one
    assert avoid[-1]["reference"]["course_deg"] == pytest.approx(0.0, abs=1.0)
    assert avoid[-1]["reference"]["speed_mps"] == pytest.approx(3.0, abs=0.05)
    kept = [r for r in recs if r["state"] == "avoid" and r["decision"]["action"] == "keep"]
    assert kept and kept[-1]["commanded"]["course_deg"] == pytest.approx(0.0, abs=1.0)   # back to the mission
    assert all(b["t_s"] >= a["t_s"] for a, b in zip(recs, recs[1:]))
    assert recs[0]["own"]["lat_deg"] == pytest.approx(59.9, abs=0.01)


async def test_operator_override_is_never_fought(rig):
    ap, svc, fake = rig.ap, rig.svc, rig.fake
    fake.threat = True
    assert await until(lambda: svc.guidance.state is State.AVOID)
    ap.mode = MANUAL                          # the operator flips to MANUAL on the RC
    assert await until(lambda: svc.guidance.state is State.OVERRIDE)
    n_sp, n_cmd = len(ap.setpoints), len(ap.commands)
    await asyncio.sleep(0.5)                  # ~5 s of autopilot time, threat still there
    assert len(ap.setpoints) <= n_sp + 1      # (one might have been in flight)
    assert [c for c in ap.commands[n_cmd:] if c.command == 176] == []
    assert ap.mode == MANUAL
    ap.mode = AUTO                            # back to the mission: the service may engage again
    assert await until(lambda: ap.mode == GUIDED)


async def test_shutdown_hands_control_back(rig):
    ap, svc, fake = rig.ap, rig.svc, rig.fake
    fake.threat = True
    assert await until(lambda: svc.guidance.state is State.AVOID and ap.mode == GUIDED)
    rc, dt = await rig.stop()
    assert rc == 0 and dt < 3.5
    assert ap.mode == AUTO                    # handed back to the mode it came from
    assert any("shutting down, back to AUTO" in t for t in ap.statustexts)
    assert svc.stopped.is_set()


async def test_decide_failure_is_counted_not_fatal(rig):
    svc, fake = rig.svc, rig.fake
    fake.fail = True
    assert await until(lambda: svc.stats.decide_errors >= 3)
    fake.fail = False
    n = svc.stats.decisions
    assert await until(lambda: svc.stats.decisions > n + 3)
    assert not rig.task.done()


async def test_tracks_from_ais_vessel_and_nmea_udp(rig):
    import pyais

    ap, svc = rig.ap, rig.svc
    ap.targets.append({"mmsi": 257000123, "north_m": 800.0, "east_m": 0.0, "course_deg": 180.0, "speed_mps": 3.0})
    assert await until(lambda: "mmsi:257000123" in {v.target_id for v in svc.tracks.tracks(svc.now_s())})
    lat, lon = svc.ownship.frame.to_geodetic(-500.0, 200.0)
    sentences = pyais.encode_dict({"type": 1, "mmsi": 244660000, "lat": lat, "lon": lon, "speed": 5.0,
                                   "course": 90.0, "heading": 90}, talker_id="AI", sentence_type="VDM")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for line in sentences:
            s.sendto((line + "\r\n").encode(), ("127.0.0.1", svc.nmea_port))
        s.sendto(b"!AIVDM,1,1,,A,garbage*00\r\n", ("127.0.0.1", svc.nmea_port))
    assert await until(lambda: "mmsi:244660000" in {v.target_id for v in svc.tracks.tracks(svc.now_s())})
    v = next(v for v in svc.tracks.tracks(svc.now_s()) if v.target_id == "mmsi:244660000")
    assert v.source == "nmea" and v.speed_mps == pytest.approx(5.0 * 1852 / 3600, abs=0.06)
    assert svc.stats.nmea_datagrams == 2 and svc.nmea_stats().get("bad_checksum", 0) >= 1
    # the records carry the targets
    assert await until(lambda: svc.stats.records_written > 0)


async def test_autopilot_reboot_is_survived(rig):
    ap, svc = rig.ap, rig.svc
    assert await until(lambda: svc.stats.decisions > 3)
    t_before = svc.now_s()
    ap.reboot()
    assert await until(lambda: svc.stats.reboots == 1)
    assert svc.now_s() >= t_before
    n = svc.stats.decisions
    assert await until(lambda: svc.stats.decisions > n + 5)


async def test_real_decide_head_on_over_ais(tmp_path):
    """Real decision core: a head-on target from AIS_VESSEL makes the service alter to starboard."""
    r = await start_rig(tmp_path, time_scale=20.0, decide=None)
    from service.decision import decide
    r.svc.decide_fn = decide
    try:
        ap, svc = r.ap, r.svc
        # own ship sails north at 3 m/s (the fake's mission); the target comes south down our track
        ap.targets.append({"mmsi": 244000001, "north_m": ap.north_m + 900.0, "east_m": ap.east_m + 5.0,
                           "course_deg": 180.0, "speed_mps": 3.0})
        assert await until(lambda: ap.mode == GUIDED and ap.setpoints, 10.0)
        d = svc.last_decision
        assert d.action in (Action.AVOID, Action.EMERGENCY)
        assert d.delta_course_rad > 0           # Rule 14: alter to starboard
        assert d.assessments[0].encounter is Encounter.HEAD_ON
        _, sp = ap.setpoints[-1]
        assert math.atan2(sp.vy, sp.vx) > 0     # commanded course east of north
    finally:
        r.svc.request_stop()
        await asyncio.wait_for(r.task, 10)
        await r.ap.close()


async def test_cycle_follows_autopilot_time(rig):
    svc = rig.svc
    assert await until(lambda: svc.now_s() > 20.0, 5.0)     # 10x SITL: 20 s of autopilot time in ~2 s
    # the clock measures its rate over 2 wall seconds: a loaded host's plant catching up after a stall
    # can bring 20 s of autopilot time sooner than that
    assert await until(lambda: math.isfinite(svc.clock.rate), 5.0)
    rate = svc.stats.cycles / svc.now_s()
    assert 4.0 <= rate <= 5.3, rate                         # 5 Hz of autopilot time, not of wall time
    assert svc.clock.rate == pytest.approx(10.0, rel=0.15)


async def test_shutdown_is_bounded_when_the_autopilot_is_gone(tmp_path):
    r = await start_rig(tmp_path, shutdown_timeout_s=1.0)
    try:
        r.fake.threat = True
        assert await until(lambda: r.svc.guidance.state is State.AVOID)
        r.ap.silent = True            # the autopilot vanishes (no heartbeat, no ACK reaches us)
        r.ap.ignore_modes = {AUTO}
        r.ap.drop_acks[176] = 100
        rc, dt = await r.stop()
        assert rc == 0 and 0.9 <= dt < 2.5
        assert r.svc.guidance.state is not State.AVOID
    finally:
        await r.ap.close()


class MemoryDecide(ScriptedDecide):
    """A stateful decide() stand-in: returns a memory counting the calls, records what it was given."""

    def __init__(self):
        super().__init__()
        self.seen = []

    def __call__(self, own, targets, settings, memory=None, now_s=None):
        from service.decision.memory import EncounterMemory

        self.seen.append((memory, now_s))
        d = super().__call__(own, targets, settings)
        return dataclasses.replace(d, memory=EncounterMemory(float(now_s), (), None))


async def test_encounter_memory_threads_from_decision_to_decision_and_into_the_log(tmp_path):
    """The service passes each Decision.memory into the next decide() call (with the cycle's autopilot
    time) and writes it to decisions.jsonl, so a cycle can be replayed from the log."""
    fake = MemoryDecide()
    r = await start_rig(tmp_path, decide=fake)
    try:
        assert await until(lambda: len(fake.seen) >= 5)
    finally:
        await r.stop()
        await r.ap.close()
    assert fake.seen[0][0] is None
    for (m_prev, t_prev), (m, t) in zip(fake.seen[1:], fake.seen[2:]):
        assert m is not None and m.t_s == t_prev and t > t_prev
    recs = [json.loads(x) for x in (tmp_path / "run" / "decisions.jsonl").read_text().splitlines()]
    assert recs and all(x["memory"] == {"t_s": round(x["t_s"], 3), "targets": [], "manoeuvre": None}
                        for x in recs)


async def test_decision_log_rotates_by_size(tmp_path):
    """records.max_file_mb / backups: the service's decisions.jsonl rotates, every line is whole JSON."""
    r = await start_rig(tmp_path, records={"max_file_mb": 0.004, "backups": 2})
    try:
        assert await until(lambda: r.svc.stats.record_rotations >= 3, 20.0)
    finally:
        await r.stop()
        await r.ap.close()
    run = tmp_path / "run"
    names = sorted(p.name for p in run.glob("decisions*.jsonl"))
    assert names == ["decisions.1.jsonl", "decisions.2.jsonl", "decisions.jsonl"]
    seqs = []
    for name in ("decisions.2.jsonl", "decisions.1.jsonl", "decisions.jsonl"):
        p = run / name
        assert p.stat().st_size <= 4000
        seqs += [json.loads(ln)["seq"] for ln in p.read_text().splitlines()]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))      # consecutive, oldest part first
    assert r.svc.stats.record_errors == 0
