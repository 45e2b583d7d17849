"""One decision cycle as a log record (pure): what decisions.jsonl holds, and how to replay it.

``decision_record`` builds the JSON line ``ColavService`` writes every cycle: the own ship and the
tracks as the service saw them, the decision with every assessment, what was commanded, and - so
that any cycle can be replayed - the exact ``decide()`` inputs (``"input"``: the own ship and the
targets it was given, with the effective speed limit) and the encounter memory it returned
(``"memory"``; the *input* memory of a cycle is the previous record's).  ``replay_cycle`` rebuilds
the call from a record and its predecessor.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Sequence

from service.decision.memory import EncounterMemory
from service.decision.types import Decision, DecisionSettings, OwnShip, Target

__all__ = ["decision_record", "decide_inputs", "replay_cycle"]


def _finite(x):
    return None if x is None or not math.isfinite(x) else x


def decide_inputs(own: OwnShip, targets: Sequence[Target], settings: DecisionSettings) -> dict:
    """The exact arguments of one decide() call, as plain JSON."""
    return {"own": [own.north_m, own.east_m, own.course_rad, own.speed_mps, own.length_m, own.beam_m],
            "targets": [_target_row(t) for t in targets],
            "max_speed_mps": settings.max_speed_mps}


def _target_row(t: Target) -> list:
    """``Target(*row)`` gives ``t`` back: its report time, where known, after the Rule 13(d) hint's
    place (which the service leaves empty); rows of older logs end at ``beam_m``."""
    row = [t.target_id, t.north_m, t.east_m, t.course_rad, t.speed_mps, t.length_m, t.beam_m]
    if t.report_s is not None:
        row += [None, t.report_s]
    return row


def decision_record(*, seq: int, t_s: float, boot_ms: int, utc_iso: str, state: str, mode: str, own: OwnShip,
                    latlon: tuple, views: Sequence[Any], decision: Decision, commanded: Any,
                    safety_radius_m: float, reference: tuple | None, origin: list | None,
                    inputs: dict | None) -> dict:
    """The decisions.jsonl line of one cycle (``own``: the actual own ship; ``inputs``: decide_inputs)."""
    return {
        "seq": seq, "t_s": round(t_s, 3), "boot_ms": boot_ms, "utc": utc_iso, "state": state, "mode": mode,
        "own": {"north_m": own.north_m, "east_m": own.east_m, "lat_deg": latlon[0], "lon_deg": latlon[1],
                "course_deg": math.degrees(own.course_rad) % 360.0, "speed_mps": own.speed_mps,
                "heading_deg": None if own.heading_rad is None else math.degrees(own.heading_rad) % 360.0,
                "length_m": own.length_m, "beam_m": own.beam_m},
        "targets": [{"id": v.target_id, "source": v.source, "north_m": v.north_m, "east_m": v.east_m,
                     "course_deg": math.degrees(v.course_rad) % 360.0, "speed_mps": v.speed_mps,
                     "length_m": v.length_m, "beam_m": v.beam_m, "shape": v.shape, "age_s": v.age_s,
                     "uncertainty_m": v.uncertainty_m, "lost": v.lost}
                    for v in views],
        "decision": {
            "action": decision.action.value, "course_deg": math.degrees(decision.course_rad) % 360.0,
            "speed_mps": decision.speed_mps, "delta_course_deg": math.degrees(decision.delta_course_rad),
            "delta_speed_mps": decision.delta_speed_mps, "cost": _finite(decision.cost),
            "feasible": decision.feasible, "reason": decision.reason,
            "compute_ms": decision.compute_time_s * 1000.0,
            "assessments": [{"id": a.target_id, "encounter": a.encounter.value, "role": a.role.value,
                             "side": a.required_side.value, "range_m": a.range_m,
                             "dcpa_m": _finite(a.dcpa_m), "tcpa_s": _finite(a.tcpa_s), "risk": a.risk,
                             "in_cone": a.in_cone, "binding": a.binding,
                             "dcpa_after_m": _finite(a.dcpa_after_m)} for a in decision.assessments],
            # the service's hold on the decision flown (rule15 / rule17c / waypoint_stop: the input's
            # decision, then flown at the held course or, for waypoint_stop, at speed 0), when there is one
            **({"hold": h} if (h := (decision.extra or {}).get("hold")) else {}),
        },
        "commanded": None if commanded is None else {"course_deg": math.degrees(commanded.course_rad) % 360.0,
                                                     "speed_mps": commanded.speed_mps},
        "safety_radius_m": safety_radius_m,
        "reference": None if reference is None else {"course_deg": math.degrees(reference[0]) % 360.0,
                                                     "speed_mps": reference[1]},
        "memory": None if getattr(decision, "memory", None) is None else decision.memory.to_dict(),
        "input": inputs,
        "origin": origin,
    }


def replay_cycle(record: dict, previous: dict | None, settings: DecisionSettings, decide_fn=None) -> Decision:
    """Re-run one cycle's decide() from its record and the previous record (its memory); the settings
    are the service's, with the record's effective speed limit."""
    if decide_fn is None:
        from service.decision import decide as decide_fn
    inp = record["input"]
    own = OwnShip(*inp["own"])
    targets = [Target(*row) for row in inp["targets"]]
    s = dataclasses.replace(settings, max_speed_mps=float(inp["max_speed_mps"]))
    memory = EncounterMemory.from_dict(previous.get("memory")) if previous is not None else None
    return decide_fn(own, targets, s, memory=memory, now_s=float(record["t_s"]))
