"""The operator's words (service.guidance): one STATUSTEXT per state change or plan change, ASCII, at
most 50 characters, naming only a target that is a threat in that cycle (README: "STATUSTEXT")."""

from __future__ import annotations

import math

from service.decision.types import Action, Decision, Encounter, Role, TargetAssessment


_ENC_TEXT = {
    Encounter.HEAD_ON: "head-on", Encounter.CROSSING_GIVE_WAY: "crossing",
    Encounter.CROSSING_STAND_ON: "crossing", Encounter.OVERTAKING: "overtaking",
    Encounter.BEING_OVERTAKEN: "overtaken", Encounter.NOT_UNDER_WAY: "not under way", Encounter.NO_RISK: "",
}
_ROLE_TEXT = {Role.GIVE_WAY: "give-way", Role.STAND_ON: "stand-on", Role.IN_EXTREMIS: "in-extremis",
              Role.NONE: ""}
STATUSTEXT_MAX = 50

#: why the way back is held off once every encounter is past and clear (``Decision.extra["hold"]``, set by
#: ``service.app_return``): the words after "COLAV: clear, holding NNN: " (within ``STATUSTEXT_MAX``)
HOLD_TEXT = {
    "rule15": "way back crosses a bow",      # Rule 15: the avoidance course held, not across her bow
    "rule17c": "port vessel crossing",       # Rule 17(c): the parallel leg held, no port turn across her
}


def _clip(text: str, n: int = STATUSTEXT_MAX) -> str:
    return text if len(text) <= n else text[: n - 1] + "~"


def _target_label(target_id: str) -> str:
    kind, sep, rest = target_id.partition(":")
    if sep and kind.lower() == "mmsi":
        return f"MMSI {rest}"
    return target_id[:14]


def _primary(d: Decision, among: frozenset | None = None) -> TargetAssessment | None:
    """The threat that drives the manoeuvre: the most urgent binding threat, else the most urgent
    threat (``among``: only those ids); None when nothing is at risk in this cycle (a binding target
    that is not a threat is never named)."""
    risky = [a for a in d.assessments if a.risk and (among is None or a.target_id in among)]
    pool = [a for a in risky if a.binding] or risky
    if not pool:
        return None
    return min(pool, key=lambda a: (a.tcpa_s if a.tcpa_s >= 0 else math.inf, a.range_m))


def _primary_key(d: Decision) -> tuple:
    a = _primary(d)
    return (d.action, a.target_id if a is not None else None)


def _action_words(d: Decision) -> str:
    """``alter CCC`` (the new course) or, when only the speed changes, ``speed S.S m/s``."""
    course_deg = int(round(math.degrees(d.course_rad))) % 360
    if abs(d.delta_course_rad) >= math.radians(0.5) or abs(d.delta_speed_mps) < 0.05:
        return f"alter {course_deg:03d}"
    return f"speed {d.speed_mps:.1f} m/s"


def describe(d: Decision) -> str:
    """One STATUSTEXT (ASCII, <= 50 chars): ``COLAV: [EMERGENCY|role] [encounter] [target,] alter CCC``
    (or ``speed S.S m/s`` when only the speed changes), e.g. ``COLAV: give-way head-on MMSI 123,
    alter 035``; the encounter word is left out when the text would be longer than 50."""
    a = _primary(d)
    parts = ["COLAV:"]
    if d.action is Action.EMERGENCY:
        parts.append("EMERGENCY")
    if a is not None:
        role = _ROLE_TEXT.get(a.role, "")
        enc = _ENC_TEXT.get(a.encounter, "")
        if role and d.action is not Action.EMERGENCY:
            parts.append(role)
        if enc:
            parts.append(enc)
        parts.append(_target_label(a.target_id) + ",")
    action = _action_words(d)
    text = " ".join(parts) + " " + action
    if len(text) > STATUSTEXT_MAX:   # drop the encounter word first
        text = " ".join(p for p in parts if p not in _ENC_TEXT.values()) + " " + action
    return _clip(text.replace(" ,", ","))
