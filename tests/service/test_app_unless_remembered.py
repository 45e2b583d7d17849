"""The way back's decisions that count only when clear come from ``decide_unless_remembered`` (the
service's own ``decide``, inline or on the worker thread): the same decision as ``_call_decide``'s, or
None where that one is not clear for a remembered encounter; a stand-in ``decide_fn`` still decides."""

from __future__ import annotations

import asyncio
import concurrent.futures
import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from service.app import ColavService
from service.app_return import ReturnToLeg, _clear
from service.decision import DecisionSettings, OwnShip, Target, decide
from service.decision.memory import EncounterMemory


class _Svc(ReturnToLeg):
    _call_decide = ColavService._call_decide
    _run_decide = ColavService._run_decide

    def __init__(self, decide_fn, in_thread: bool, memory):
        self.decide_fn, self._decide_has_memory, self.memory = decide_fn, True, memory
        self.cfg = SimpleNamespace(decision=SimpleNamespace(run_in_thread=in_thread))
        self._executor = concurrent.futures.ThreadPoolExecutor(1)


async def _both(svc, own, targets, s, t_s):
    svc._loop = asyncio.get_running_loop()
    return await svc._call_unless_remembered(own, targets, s, t_s), await svc._call_decide(own, targets, s, t_s)


@pytest.mark.parametrize("in_thread", [False, True])
def test_call_unless_remembered_is_call_decide(in_thread):
    rng = np.random.default_rng(7)
    s = DecisionSettings()
    answers = set()
    for _ in range(60):
        own = OwnShip(0.0, 0.0, float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(1.0, 6.0)))
        tgts = [Target(f"t{k}", float(rng.uniform(-600, 600)), float(rng.uniform(-600, 600)),
                       float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(0.0, 8.0)), 20.0, 0.0)
                for k in range(int(rng.integers(0, 4)))]
        memory = None if rng.random() < 0.2 else decide(own, tgts, s, EncounterMemory(), 0.0).memory
        svc = _Svc(decide, in_thread, memory)
        got, want = asyncio.run(_both(svc, own, tgts, s, 1.0))
        svc._executor.shutdown()
        if got is None:
            assert want.memory.active
        else:
            assert repr(dataclasses.replace(got, compute_time_s=0.0)) == repr(
                dataclasses.replace(want, compute_time_s=0.0))
        answers.add("none" if got is None else _clear(got))
    assert answers >= {"none", True}


def test_a_stand_in_decide_is_still_asked():
    asked = []

    def fake(own, targets, settings, memory=None, now_s=None):
        asked.append(now_s)
        return SimpleNamespace(action=None, memory=None)

    svc = _Svc(fake, False, None)
    got, want = asyncio.run(_both(svc, OwnShip(0.0, 0.0, 0.0, 5.0), [], DecisionSettings(), 3.0))
    assert got == want and asked == [3.0, 3.0]


@pytest.mark.parametrize("in_thread", [False, True])
def test_the_settings_memory_and_time_are_passed_on(monkeypatch, in_thread):
    """What the service hands ``decide_unless_remembered`` (mutation round, session 18): the settings
    it was given (the way back's, with the margin - not the defaults), the service's encounter memory,
    the cycle's time; on the service's own worker thread when ``run_in_thread``."""
    import threading

    import service.app_return as app_return
    seen = []

    def spy(own, targets, settings, memory=None, now_s=None):
        seen.append((settings, memory, now_s, threading.current_thread().name))
        return decide(own, targets, settings, memory, now_s)

    monkeypatch.setattr(app_return, "decide_unless_remembered", spy)
    s = DecisionSettings(safety_radius_m=80.0, dcpa_threshold_m=150.0)
    memory = EncounterMemory(t_s=2.0)
    svc = _Svc(decide, in_thread, memory)
    svc._executor = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="colav-decide-test")
    try:
        asyncio.run(_both(svc, OwnShip(0.0, 0.0, 0.0, 5.0), [Target("a", 900.0, 30.0, math.pi, 5.0)], s, 3.0))
    finally:
        svc._executor.shutdown()
    assert len(seen) == 1 and seen[0][:3] == (s, memory, 3.0)
    assert seen[0][3].startswith("colav-decide-test") is in_thread
