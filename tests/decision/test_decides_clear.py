"""``decides_clear`` is what the service's "clear" says of ``decide()``'s answer (``Action.KEEP`` and
no encounter remembered), on random multi-target encounters carried over several cycles with their
encounter memory (remembered targets, committed manoeuvres, stand-on cases, both profiles), and it
raises the errors ``decide()`` raises."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from service.decision import Action, DecisionSettings, OwnShip, Target, decide, decides_clear
from service.decision.decide import build_problem
from service.decision import memory as _mem
from service.decision.memory import EncounterMemory


def _clear(d) -> bool:                 # service.app_return._clear
    return d.action is Action.KEEP and (d.memory is None or not d.memory.active)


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


@pytest.mark.parametrize("profile", ["colregs", "paper"])
def test_decides_clear_is_decides_answer(profile):
    _check(DecisionSettings(profile=profile), decided=False)


def test_decides_clear_decides_when_nothing_is_remembered(monkeypatch):
    """A risk to act on is always remembered (``memory.recall``): the branch that calls ``decide`` is
    for one that is not - run here with a recall that remembers nothing (``decide`` too)."""
    recall = _mem.recall
    monkeypatch.setattr(_mem, "recall", lambda *a, **k: (recall(*a, **k)[0], ()))
    _check(DecisionSettings(), decided=True)


def _check(s: DecisionSettings, decided: bool) -> None:
    rng = np.random.default_rng(20261225)
    seen = {"remembered": 0, "no_action": 0, "decided": 0, "clear": 0, "not_clear": 0}
    for _ in range(120):
        own, tgts = _case(rng)
        memory, now = (None if rng.random() < 0.2 else EncounterMemory()), 0.0
        for _cycle in range(int(rng.integers(1, 12))):
            # a variant of this cycle's situation, as the service asks it (the way back's own ship)
            alt = dataclasses.replace(own, course_rad=float(rng.uniform(0, 2 * math.pi))) if rng.random() < 0.5 \
                else own
            got = decides_clear(alt, tgts, s, memory, now)
            assert got == _clear(decide(alt, tgts, s, memory, now))
            p = build_problem(alt, tgts, s, memory, now)
            seen["remembered" if p.memory_targets else "no_action" if not p.needs_action else "decided"] += 1
            seen["clear" if got else "not_clear"] += 1
            d = decide(own, tgts, s, memory, now)
            if memory is not None:
                memory = d.memory
            own, tgts = _moved(own, tgts, d, float(rng.uniform(0.5, 20.0)))
            now += 1.0
    if decided:
        assert seen["decided"] and not seen["remembered"] and seen["clear"] and seen["not_clear"], seen
    else:
        assert all(seen[k] for k in ("remembered", "no_action", "clear", "not_clear")), seen


def test_decides_clear_raises_as_decide():
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    for args in ((own, [Target("a", float("nan"), 0.0, 0.0, 1.0)]), (own, ["not a target"]),
                 (OwnShip(0.0, 0.0, 0.0, -1.0), []), (own, [], DecisionSettings(dcpa_threshold_m=-1.0)),
                 (own, [], None, "not a memory", 0.0), (own, [], None, "not a memory"),
                 (own, [], None, None, float("inf"))):
        with pytest.raises(Exception) as want:
            decide(*args)
        with pytest.raises(Exception) as got:
            decides_clear(*args)
        assert (type(got.value), str(got.value)) == (type(want.value), str(want.value))
