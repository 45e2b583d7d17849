"""``decide_unless_remembered`` is ``decide()`` - the same decision - except that it says None, without
solving, exactly where that decision remembers an encounter (``Decision.memory.active``: the service's
"clear" is then no), on random multi-target encounters carried over several cycles with their
encounter memory (remembered targets, committed manoeuvres, stand-on cases, both profiles), and it
raises the errors ``decide()`` raises."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from service.decision import Action, DecisionSettings, OwnShip, Target, decide, decide_unless_remembered
from service.decision import memory as _mem
from service.decision.decide import build_problem
from service.decision.memory import EncounterMemory


def _case(rng: np.random.Generator):
    own = OwnShip(float(rng.uniform(-50, 50)), float(rng.uniform(-50, 50)), float(rng.uniform(0, 2 * math.pi)),
                  0.0 if rng.random() < 0.05 else float(rng.uniform(0.5, 8.0)))
    tgts = []
    for k in range(int(rng.integers(0, 6))):
        r, b = float(rng.uniform(30.0, 1500.0)), float(rng.uniform(0, 2 * math.pi))
        speed = 0.0 if rng.random() < 0.1 else float(rng.uniform(0.1, 10.0))
        tgts.append(Target(f"t{k}", own.north_m + r * math.cos(b), own.east_m + r * math.sin(b),
                           float(rng.uniform(0, 2 * math.pi)), speed, float(rng.uniform(0.0, 150.0)), 0.0))
    return own, tgts


def _moved(own: OwnShip, tgts: list, d, dt: float):
    """The own ship on the decided velocity and the targets on theirs, ``dt`` later."""
    c, v = d.course_rad, d.speed_mps
    own = dataclasses.replace(own, north_m=own.north_m + v * math.cos(c) * dt,
                              east_m=own.east_m + v * math.sin(c) * dt, course_rad=c, speed_mps=v)
    tgts = [dataclasses.replace(t, north_m=t.north_m + t.speed_mps * math.cos(t.course_rad) * dt,
                                east_m=t.east_m + t.speed_mps * math.sin(t.course_rad) * dt) for t in tgts]
    return own, tgts


def _same_decision(a, b) -> bool:
    """Equal but for the compute time (``repr``: NaN-safe, every field and ``extra`` value)."""
    return repr(dataclasses.replace(a, compute_time_s=0.0)) == repr(dataclasses.replace(b, compute_time_s=0.0))


def _check(s: DecisionSettings) -> dict:
    rng = np.random.default_rng(20261225)
    seen = {"none": 0, "keep": 0, "stand_on": 0, "avoid": 0, "emergency": 0, "clear": 0}
    for _ in range(120):
        own, tgts = _case(rng)
        memory, now = (None if rng.random() < 0.2 else EncounterMemory()), 0.0
        for _cycle in range(int(rng.integers(1, 12))):
            # a variant of this cycle's situation, as the service asks it (the way back's own ship)
            alt = dataclasses.replace(own, course_rad=float(rng.uniform(0, 2 * math.pi))) if rng.random() < 0.5 \
                else own
            got, want = decide_unless_remembered(alt, tgts, s, memory, now), decide(alt, tgts, s, memory, now)
            if got is None:
                assert want.memory.active and bool(build_problem(alt, tgts, s, memory, now).memory_targets)
                seen["none"] += 1
            else:
                assert _same_decision(got, want)
                seen[got.action.value] += 1
                seen["clear"] += got.action is Action.KEEP and not got.memory.active
            d = decide(own, tgts, s, memory, now)
            if memory is not None:
                memory = d.memory
            own, tgts = _moved(own, tgts, d, float(rng.uniform(0.5, 20.0)))
            now += 1.0
    return seen


@pytest.mark.parametrize("profile", ["colregs", "paper"])
def test_decide_unless_remembered_is_decide(profile):
    seen = _check(DecisionSettings(profile=profile))
    assert seen["none"] and seen["keep"] and seen["clear"], seen


def test_decide_unless_remembered_decides_when_nothing_is_remembered(monkeypatch):
    """A risk to act on is always remembered (``memory.recall``): with a recall that remembers nothing
    (``decide`` too) every decision is made, the avoidances among them."""
    recall = _mem.recall
    monkeypatch.setattr(_mem, "recall", lambda *a, **k: (recall(*a, **k)[0], ()))
    seen = _check(DecisionSettings())
    assert not seen["none"] and seen["avoid"] and seen["clear"], seen


def test_decide_unless_remembered_raises_as_decide():
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    for args in ((own, [Target("a", float("nan"), 0.0, 0.0, 1.0)]), (own, ["not a target"]),
                 (OwnShip(0.0, 0.0, 0.0, -1.0), []), (own, [], DecisionSettings(dcpa_threshold_m=-1.0)),
                 (own, [], None, "not a memory", 0.0), (own, [], None, "not a memory"),
                 (own, [], None, None, float("inf"))):
        with pytest.raises(Exception) as want:
            decide(*args)
        with pytest.raises(Exception) as got:
            decide_unless_remembered(*args)
        assert (type(got.value), str(got.value)) == (type(want.value), str(want.value))


@pytest.mark.parametrize("fn", [decide, decide_unless_remembered])
def test_without_a_time_the_memory_s_time_is_now(monkeypatch, fn):
    """``now_s`` omitted: the memory's time (its last decision's), else 0 (mutation round, session 18)."""
    import importlib
    dd = importlib.import_module("service.decision.decide")    # (the package's ``decide`` is the function)
    seen = []
    real = dd.build_problem

    def spy(own, targets, settings, memory, now_s):
        seen.append(now_s)
        return real(own, targets, settings, memory, now_s)

    monkeypatch.setattr(dd, "build_problem", spy)
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    fn(own, [], DecisionSettings(), EncounterMemory(t_s=42.5))
    fn(own, [], DecisionSettings())
    fn(own, [], DecisionSettings(), EncounterMemory(t_s=42.5), 50.0)
    assert seen == [42.5, 0.0, 50.0]
