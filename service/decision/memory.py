"""Encounter memory: what a seaman remembers between two decisions (pure data, no I/O).

``decide()`` is a pure function; the state that must survive from one cycle to the next is this
explicit value, passed in (``decide(..., memory=m)``) and returned (``Decision.memory``).  It is
frozen and serialisable (``to_dict`` / ``from_dict``): the service writes it to decisions.jsonl, so
any cycle can be replayed from the log with the previous record's memory.

Per target (``TargetMemory``), from the first cycle in which it is a risk until it is *past and
clear*:

* the **encounter class, role and passing side latched** as first classified.  COLREGS Rule 13(d):
  "any subsequent alteration of the bearing between the two vessels shall not make the overtaking
  vessel a crossing vessel ... until she is finally past and clear"; the same holds for a crossing or
  head-on situation whose bearing is changed by the own ship's own alteration (Rule 8(d): the action
  is held "until the other vessel is finally past and clear").  So there is no flip-flop at the
  112.5 deg sector edge, at the head-on tolerance or when the TCPA sign flickers abeam.
* the **in-extremis latch**: once a stand-on vessel acts (Rule 17(a)(ii)/(b)) it acts until past and
  clear (it does not return to "stand on" because its own action opened the TCPA again).
* first and last seen (autopilot time).

Per manoeuvre (``Manoeuvre``): the committed course and speed (absolute), the side turned to and
since when; ``decide()`` holds it while it stays feasible, may enlarge it on the same side, and
changes side or kind only when that is infeasible (see ``decide``, "commitment").

**Past and clear** (``past_and_clear``), judged at the velocity ``decide()`` is given (in the service,
the course it would return to the track on): passed, or passing clear of the risk gate (widened by
``clear_margin_frac``: hysteresis) on the side its encounter requires, or too slow to matter.  A
CPA still ahead on the wrong side is never "clear", however large the DCPA.  A target that stays
alongside inside the gate is not clear, and ``decide`` resolves that deliberately (``resolve``).  A remembered target missing from the input for more than ``FORGET_S`` is forgotten
(the track table holds lost tracks itself, with a growing uncertainty: see docs/tracks.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import colregs as _col
from ._fastinit import fast_frozen_init
from .types import DecisionSettings, Encounter, Role

__all__ = ["TargetMemory", "Manoeuvre", "EncounterMemory", "past_and_clear", "passes_outside_gate", "recall",
           "FORGET_S", "FAR_CLEAR_GATES", "UNDER_WAY_AGAIN_FACTOR", "STOP_CONFIRM_S", "LATER_REPORT_S"]

#: a remembered target absent from the input this long is forgotten (s of autopilot time)
FORGET_S = 10.0
#: a vessel the own ship stands on for (or acted for in extremis) whose CPA is still ahead but this many
#: widened risk gates off (220 m at the defaults; 3 R and more at the campaign's hull-scaled radius,
#: where its evaluator draws close quarters at 4 R_min = 200 m) is past and clear: no close-quarters
#: situation is left in which Rule 17(c) could matter (Rule 8(d); Rule 17 applies while risk of
#: collision exists).  3 gates (330 m, session 14) held in-extremis alterations for minutes with her
#: CPA at the mission course 190-320 m off (random-0-0946: 78 deg for 170 s, path 1.73; at 2: 1.17,
#: and on the whole campaign path mean 1.0570 -> 1.0544, no flag changed - session 20).
#: Before, she had to have passed, and a vessel on the port side 1 km off with her CPA 1 km off held
#: the helm for 340 s (random-0-0654, 0893: the missions were not completed).  Only while she is under
#: way: the return's leg passed two stopped ones 170-190 m off, inside close quarters, on a port swing
#: before they were passed (random-0-0457, 0505: Rule 17(c) in the campaign; since session 20 a
#: remembered vessel that stops is released from her stand-on class first: ``recall``).  A give-way encounter
#: keeps its side rule (passing ahead of a crossing vessel stays unclear however far), and
#: ``resolve.time_to_clear`` does not count it (``postponed=False``): there a far CPA is reached by
#: sailing away, and rewarding it replaced a speed reduction by a 46 deg excursion (trafficgen 40)
FAR_CLEAR_GATES = 2.0

#: a vessel remembered as not under way is a new encounter once making this many times
#: ``colregs.NOT_UNDER_WAY_SPEED_MPS`` (0.5 m/s, ~1 kn) again: hysteresis against the stop's release
UNDER_WAY_AGAIN_FACTOR = 2.0

#: a remembered vessel under way is released as stopped only once her stop is confirmed: she has been
#: reported stopped for longer than this (s of autopilot time, from the first cycle that saw her so)
#: *and*, where report times are known (``Target.report_s``), by more than one report - a later one
#: says so too.  One report is not enough, nor two sent close together: a forged or garbled "SOG 0"
#: is followed, within this time, by her next genuine report, which says she is under way and
#: restarts the count (a seaman, too, confirms by radar or eye that a vessel has really stopped
#: before treating her as an obstacle).  Under way she reports at least every 10 s (class A) or 30 s
#: (class B above 2 kn; ITU-R M.1371), and 5 s more is for the delivery (the autopilot forwards
#: AIS_VESSEL at 1 Hz).  A class B vessel making 2 kn or less reports every 3 min: her stop waits for
#: that next report.  Not covered: genuine reports of hers dropped, one after another, by the track
#: table's 0.5 s rate limit because forged ones came just before them (a spoofer timing a vessel's
#: slots for the whole time).  Getting under way again needs no confirmation: she is classified
#: afresh at once, the cautious side.
STOP_CONFIRM_S = 35.0
#: ... a report this much later than another is a later one (s): the track table takes at most one
#: report per vessel and source in 0.5 s, and the log rounds report times to the millisecond (a cycle
#: replayed from it must not take the same report for a new one)
LATER_REPORT_S = 0.1

_ENC = {e.value: e for e in Encounter}
_ROLE = {r.value: r for r in Role}


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class TargetMemory:
    target_id: str
    encounter: Encounter      # latched at the first risk cycle (Rules 13(d), 8(d))
    role: Role                # GIVE_WAY / STAND_ON / IN_EXTREMIS (the latter latched, Rule 17)
    side: int                 # passing-side sign as colregs.classify: -1 port, +1 starboard, 0 any
    turn: int                 # turn restriction: +1 no port alteration, -1 no starboard, 0 free
    first_seen_s: float
    last_seen_s: float
    stopped_since_s: float | None = None   # under way when latched, reported stopped since (STOP_CONFIRM_S)
    stopped_report_s: float | None = None  # ... the report time of the first such report (None: unknown)

    def to_dict(self) -> dict:
        d = {"id": self.target_id, "encounter": self.encounter.value, "role": self.role.value,
             "side": self.side, "turn": self.turn, "first_seen_s": round(self.first_seen_s, 3),
             "last_seen_s": round(self.last_seen_s, 3)}
        if self.stopped_since_s is not None:
            d["stopped_since_s"] = round(self.stopped_since_s, 3)
            if self.stopped_report_s is not None:
                d["stopped_report_s"] = round(self.stopped_report_s, 3)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "TargetMemory":
        since, rep = d.get("stopped_since_s"), d.get("stopped_report_s")
        return cls(str(d["id"]), _ENC[d["encounter"]], _ROLE[d["role"]], int(d["side"]), int(d["turn"]),
                   float(d["first_seen_s"]), float(d["last_seen_s"]), None if since is None else float(since),
                   None if rep is None else float(rep))


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class Manoeuvre:
    course_rad: float         # committed compass course (absolute)
    speed_mps: float          # committed speed
    turn: int                 # side altered to: +1 starboard, -1 port, 0 course held
    since_s: float            # when this side/kind was chosen

    def to_dict(self) -> dict:
        # (course and speed unrounded: a speed change alone is held at the reference course, and a course
        # read back 1e-5 deg off it replayed as an alteration of 1e-5 deg - session 23)
        return {"course_deg": math.degrees(self.course_rad) % 360.0,
                "speed_mps": self.speed_mps, "turn": self.turn, "since_s": round(self.since_s, 3)}

    @classmethod
    def from_dict(cls, d: dict) -> "Manoeuvre":
        return cls(math.radians(float(d["course_deg"])), float(d["speed_mps"]), int(d["turn"]),
                   float(d["since_s"]))


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class EncounterMemory:
    t_s: float = 0.0
    targets: tuple[TargetMemory, ...] = ()
    manoeuvre: Manoeuvre | None = None
    #: the decision that made this memory sailed the mission velocity as a parallel leg (``decide``): the
    #: leg is left only once a vessel closes inside ``PARALLEL_LEAVE_FRAC`` of the gate (hysteresis)
    parallel: bool = False

    def get(self, target_id: str) -> TargetMemory | None:
        for m in self.targets:
            if m.target_id == target_id:
                return m
        return None

    @property
    def active(self) -> bool:
        """Some encounter is not yet past and clear."""
        return bool(self.targets)

    @property
    def active_ids(self) -> frozenset:
        return frozenset(m.target_id for m in self.targets)

    def to_dict(self) -> dict:
        d = {"t_s": round(self.t_s, 3), "targets": [m.to_dict() for m in self.targets],
             "manoeuvre": None if self.manoeuvre is None else self.manoeuvre.to_dict()}
        if self.parallel:
            d["parallel"] = True          # (only when set: logs written before read back the same)
        return d

    @classmethod
    def from_dict(cls, d: dict | None) -> "EncounterMemory | None":
        if d is None:
            return None
        man = d.get("manoeuvre")
        return cls(float(d.get("t_s", 0.0)), tuple(TargetMemory.from_dict(x) for x in d.get("targets", ())),
                   None if man is None else Manoeuvre.from_dict(man), bool(d.get("parallel", False)))


def past_and_clear(in_cone, dcpa_m, tcpa_s, range_m, rel_speed_mps, cpa_starboard_m, side,
                   s: DecisionSettings, postponed: bool = True, passing=True, under_way=True,
                   margin_frac: float | None = None) -> np.ndarray:
    """Per target: finally past and clear (Rule 8(d)) at the velocity of the assessment (in the
    service: the course it would return on), outside the exact collision cone and one of:

    * **passed**: the CPA is behind (TCPA < 0) and the range is at least the risk gate's DCPA widened
      by ``clear_margin_frac``;
    * **passing clear on the agreed side**: the CPA is ahead but at least that far off, with the
      target on the side its encounter requires (``side``: -1 the own port side, +1 starboard, 0 any;
      ``cpa_starboard_m``: the target's offset to starboard of the own course at the CPA) - a head-on
      vessel passing starboard-to-starboard at this velocity is *not* clear, it must first pass.
      Only where ``passing`` (per target) is true: the service's give-way encounters.  A vessel the
      own ship stands on for (crossing from port, overtaking her) must have passed: returning to the
      track before would be an alteration towards her (Rule 17(c));
    * **passing far off** (a vessel the own ship stands on for, under way: ``under_way`` per target):
      the CPA is ahead but ``FAR_CLEAR_GATES`` widened gates off or more, on either side;
    * **too slow to matter**: its CPA is beyond the TCPA gate; or it keeps station (relative speed
      ~0) at least that far off.  ``postponed=False`` leaves this and *passing far off* out: the
      encounter must really end (``resolve.time_to_clear``: a manoeuvre that merely stretches the CPA
      past the gate postpones it, one that pushes it far off is an excursion).

    ``margin_frac`` (default ``clear_margin_frac``): the gate's widening; 0 for the plain gate, negative
    for a narrowed one (the parallel leg's tests, ``passes_outside_gate``).
    """
    dcpa, tcpa, rng, w, stb, sd = (np.asarray(a, dtype=float) for a in
                                   (dcpa_m, tcpa_s, range_m, rel_speed_mps, cpa_starboard_m, side))
    wide = s.dcpa_threshold_m * (1.0 + (s.clear_margin_frac if margin_frac is None else margin_frac))
    station = w < 0.05
    passed = (tcpa < 0.0) & (rng >= wide)
    give = np.asarray(passing, bool)
    passing = (tcpa >= 0.0) & (dcpa >= wide) & ((sd == 0) | (np.sign(stb) == sd)) & give
    far = (tcpa >= 0.0) & (dcpa >= FAR_CLEAR_GATES * wide) & ~give & np.asarray(under_way, bool) & postponed
    slow = (tcpa > s.tcpa_threshold_s) & postponed
    return ~np.asarray(in_cone, bool) & np.where(station, rng >= wide, passed | passing | far | slow)


#: ``passes_outside_gate``: a remembered vessel passing slower than this relative to the own ship keeps the
#: committed alteration (a vessel alongside at the gate would hold a parallel leg beside her for minutes)
PARALLEL_MIN_REL_SPEED_MPS = 0.5
#: ... and once on the parallel leg it is left for the committed alteration only when a vessel's pass at
#: the mission velocity comes inside the gate narrowed by this fraction (90 m for the 100 m gate): a
#: 1 deg error in her reported course moves a DCPA 80 s ahead by ~7 m, and without the band a pass
#: reported at 99.6 / 100.6 m on alternate cycles flipped the setpoint between 000 and 033 (review)
PARALLEL_LEAVE_FRAC = 0.1


def passes_outside_gate(active, in_cone, dcpa_m, tcpa_s, range_m, rel_speed_mps, cpa_starboard_m, side,
                        s: DecisionSettings, passing, staying: bool) -> bool:
    """Every encounter in ``active`` (at least one) passes at the velocity of the assessment outside the
    plain risk gate (``dcpa_threshold_m``, not widened by ``clear_margin_frac``) on the side it requires,
    or has passed and is that far off, with a relative speed of at least ``PARALLEL_MIN_REL_SPEED_MPS``
    (she does get past).  Not "passing far off" or "too slow to matter" (``past_and_clear``'s
    ``postponed=False``): a vessel the own ship stands on for must have passed.  Rule 8(d), "passing at a
    safe distance", at the mission course: ``decide`` sails it (a parallel leg) instead of the committed
    alteration, and the encounter still ends only past and clear, with the margin (docs/decision.md,
    Session 22).  (Whether she is under way matters only to "far off", left out here.)  ``staying``:
    already on the parallel leg - the gate narrowed by ``PARALLEL_LEAVE_FRAC`` (hysteresis).  The
    arrays are per target, as ``past_and_clear``'s."""
    act = np.asarray(active, bool)
    if not act.any():
        return False
    w = np.asarray(rel_speed_mps, dtype=float)
    ok = past_and_clear(in_cone, dcpa_m, tcpa_s, range_m, w, cpa_starboard_m, side, s, postponed=False,
                        passing=passing, margin_frac=-PARALLEL_LEAVE_FRAC if staying else 0.0)
    return bool(np.all((ok & (w >= PARALLEL_MIN_REL_SPEED_MPS))[act]))


_NOT_STOPPED = (None, None)


def recall(memory: EncounterMemory | None, ids: list[str], now_s: float, enc: np.ndarray, role: np.ndarray,
           side: np.ndarray, turn: np.ndarray, risk: np.ndarray, clear_of, extremis: np.ndarray,
           colregs: bool, speed_mps: np.ndarray | None = None, report_of=None, near: np.ndarray | None = None):
    """Apply the memory to this cycle's geometric classification (arrays changed in place) and
    return ``(active, targets)``: the mask of targets in a remembered, not yet clear encounter, and
    the ``TargetMemory`` tuple to carry on.

    ``clear_of(side, role)``: ``past_and_clear`` per target for passing-side and role-code arrays
    (``colregs`` codes); ``extremis``: the Rule 17(a)(ii) gate per target
    (current DCPA/TCPA inside the in-extremis thresholds); ``near`` (optional): its range gate per
    target (DCPA below the threshold, before her CPA, within ``in_extremis_range_m``), which counts
    for an encounter latched as a crossing from port only (``colregs.classify``: not for a vessel
    overtaking us, whatever her bearing has become - and for a crossing whatever it has become).  A
    remembered target keeps its latched class, role and side and counts as a risk until it is past
    and clear; a stand-on one becomes in extremis when the gate closes and stays so; a new risk
    target is remembered as classified.

    ``speed_mps`` (per target, ``colregs`` profile): the latch holds only while she keeps the way she
    was latched with.  Rules 13-15 and 17 are rules between vessels under way (Rule 3(i)): a remembered
    crossing, head-on or overtaking encounter with a vessel that has since stopped (slower than
    ``colregs.NOT_UNDER_WAY_SPEED_MPS``) is released, and she is taken as classified now - not under
    way, passed on either side, or no risk at all (campaign random-0-0996: a vessel crossing from
    starboard stopped off the leg; holding the latched "pass astern of her" kept a 33 deg alteration
    90 s longer, path 1.32) - once her stop is confirmed (``STOP_CONFIRM_S``): more than that time of
    being reported stopped, and a later report of hers than the first that said so (``report_of(j)``:
    target ``j``'s report time, None where unknown; ``TargetMemory.stopped_since_s`` /
    ``stopped_report_s``; until then the latch holds: one forged report is no release).  Making way
    again (``UNDER_WAY_AGAIN_FACTOR`` x the threshold) restarts the count; drifting between the two
    speeds does not.  Likewise a vessel remembered as not under way that is making way again
    (``UNDER_WAY_AGAIN_FACTOR`` x that speed: hysteresis, so a vessel drifting about the threshold
    keeps whichever class she has) is a new encounter, classified as she is now - her Rule 15 side
    comes back.
    """
    n = len(ids)
    active = np.zeros(n, dtype=bool)
    out: list[TargetMemory] = []
    E, R = _col.ENCOUNTERS, _col.ROLES
    mem = {m.target_id: m for m in memory.targets} if memory is not None else {}
    cand = np.asarray(risk).nonzero()[0].tolist()
    sd, rl = side, role
    since_of = {}                                        # a remembered vessel under way, stopped since
    if mem:
        release = colregs and speed_mps is not None
        if release:
            v = np.asarray(speed_mps, dtype=float)
            still = (v < _col.NOT_UNDER_WAY_SPEED_MPS).tolist()
            going = (v >= UNDER_WAY_AGAIN_FACTOR * _col.NOT_UNDER_WAY_SPEED_MPS).tolist()
        pos = {}
        for j, tid in enumerate(ids):
            m = mem.get(tid)
            if m is None:
                continue
            if release:                                 # Rule 3(i): the latched class no longer applies
                if m.encounter is Encounter.NOT_UNDER_WAY:
                    if going[j]:
                        del mem[tid]
                        continue
                elif still[j]:
                    rep = report_of(j) if report_of is not None else None
                    since, rep0 = (now_s, rep) if m.stopped_since_s is None else (m.stopped_since_s,
                                                                                 m.stopped_report_s)
                    if now_s - since > STOP_CONFIRM_S and (rep is None or rep0 is None or rep > rep0 + LATER_REPORT_S):
                        del mem[tid]
                        continue
                    since_of[tid] = (since, rep0)
                elif not going[j] and m.stopped_since_s is not None:    # drifting: the count goes on
                    since_of[tid] = (m.stopped_since_s, m.stopped_report_s)
                # (making way: no entry, the count restarts)
            pos[j] = m
        cand = sorted(set(cand) | set(pos))
        if pos:
            sd, rl = side.copy(), role.copy()
            for j, m in pos.items():
                sd[j], rl[j] = m.side, R.index(m.role)
    clear = clear_of(sd, rl) if cand else np.zeros(n, dtype=bool)
    for j in cand:
        tid = ids[j]
        m = mem.get(tid)
        if clear[j]:
            continue                                       # finally past and clear: forgotten
        if m is not None:
            rl = m.role
            tn = m.turn
            if rl is Role.STAND_ON and (extremis[j] or (
                    near is not None and near[j] and m.encounter is Encounter.CROSSING_STAND_ON)):
                rl = Role.IN_EXTREMIS                       # Rule 17(a)(ii)/(b), latched from now on
                if colregs and m.encounter is Encounter.CROSSING_STAND_ON:
                    tn = 1                                  # Rule 17(c): no alteration to port
            enc[j], role[j] = E.index(m.encounter), R.index(rl)
            side[j], turn[j] = m.side, tn
            risk[j] = True
            active[j] = True
            out.append(TargetMemory(tid, m.encounter, rl, m.side, tn, m.first_seen_s, now_s,
                                    *since_of.get(tid, _NOT_STOPPED)))
        elif enc[j] != _col.E_NO:
            active[j] = True
            out.append(TargetMemory(tid, E[int(enc[j])], R[int(role[j])], int(side[j]), int(turn[j]), now_s, now_s))
    if mem:   # remembered but absent this cycle: kept for a short grace
        present = set(ids)
        out.extend(m for m in memory.targets if m.target_id not in present and now_s - m.last_seen_s <= FORGET_S)
    return active, tuple(out)
