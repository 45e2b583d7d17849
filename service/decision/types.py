"""Value types of the decision core (pure data, no I/O).

Frames and units (see docs/frames.md):
- Positions are metres in a local NED plane: ``north_m``, ``east_m``.
- Courses are compass radians: clockwise from north, in [0, 2*pi).  The paper's
  anticlockwise-from-X angles are converted once, in ``service.decision.frames``.
- Speeds in m/s, times in s.

These dataclasses are the contract between the decision core and the rest of the
service (tracks, guidance, Zenoh).  Fields may be added; do not rename them.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ._fastinit import fast_frozen_init

if TYPE_CHECKING:   # pragma: no cover
    from .memory import EncounterMemory


class Encounter(str, enum.Enum):
    """COLREGS encounter of the own ship with one target (paper Fig 5; COLREGS Rules 13-15)."""

    NO_RISK = "no_risk"
    HEAD_ON = "head_on"                      # Rule 14
    CROSSING_GIVE_WAY = "crossing_give_way"  # Rule 15: target on own starboard side
    CROSSING_STAND_ON = "crossing_stand_on"  # Rule 15/17: target on own port side
    OVERTAKING = "overtaking"                # Rule 13: own ship is overtaking
    BEING_OVERTAKEN = "being_overtaken"      # Rule 13/17: own ship is being overtaken
    NOT_UNDER_WAY = "not_under_way"          # Rule 3(i): at anchor, moored, aground, stopped - keep clear


class Role(str, enum.Enum):
    """What the rules ask of the own ship for one target."""

    NONE = "none"            # no risk of collision
    GIVE_WAY = "give_way"    # Rule 16: take early and substantial action
    STAND_ON = "stand_on"    # Rule 17(a)(i): keep course and speed
    IN_EXTREMIS = "in_extremis"  # Rule 17(a)(ii)/(b): stand-on vessel now acts


class Side(str, enum.Enum):
    """Side on which the own ship must pass a target (as seen from the own ship)."""

    ANY = "any"
    PORT = "port"            # keep the target on the own ship's port side (own ship alters to starboard)
    STARBOARD = "starboard"  # keep the target on the own ship's starboard side


class Action(str, enum.Enum):
    KEEP = "keep"            # no threat: carry on (hand-off to the mission)
    STAND_ON = "stand_on"    # threats exist but the rules say keep course and speed
    AVOID = "avoid"          # a feasible manoeuvre clears every threat
    EMERGENCY = "emergency"  # no feasible manoeuvre: least-bad one (see decide())


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class OwnShip:
    north_m: float
    east_m: float
    course_rad: float          # course over ground, compass
    speed_mps: float           # speed over ground
    length_m: float = 8.0
    beam_m: float = 3.0
    heading_rad: float | None = None  # hull heading (may differ from COG); informational


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class Target:
    target_id: str             # e.g. "mmsi:244660000" or a Zenoh track id
    north_m: float
    east_m: float
    course_rad: float          # compass, course over ground
    speed_mps: float
    length_m: float = 0.0      # 0 = unknown -> circle of the safety radius
    beam_m: float = 0.0
    # COLREGS Rule 13(d): "any subsequent alteration of the bearing between the two vessels shall not
    # make the overtaking vessel a crossing vessel ... until she is finally past and clear".  decide()
    # is stateless; the caller (the service) remembers an overtaking situation and passes it here.
    # Honoured in the "colregs" profile: OVERTAKING or BEING_OVERTAKEN keep that classification while
    # the target is a risk; None (or any other value) = classify from the geometry alone.
    encounter_hint: "Encounter | None" = None
    # the autopilot time of the report her kinematics come from (the track table's), None = unknown:
    # how the encounter memory tells her next report from the one it has seen (a stop is confirmed by a
    # second report: memory.recall)
    report_s: float | None = None


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class TargetAssessment:
    target_id: str
    encounter: Encounter
    role: Role
    required_side: Side
    range_m: float
    bearing_rad: float          # compass bearing of the target from the own ship
    relative_bearing_rad: float  # bearing relative to own course, in [0, 2*pi)
    dcpa_m: float               # at current velocities
    tcpa_s: float
    risk: bool                  # inside the DCPA/TCPA risk gate
    in_cone: bool               # current relative velocity inside the exact collision cone
    binding: bool = False       # this target's constraint is active at the chosen manoeuvre
    dcpa_after_m: float | None = None   # DCPA with the chosen manoeuvre
    tcpa_after_s: float | None = None


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class OptimizerReport:
    method: str
    nit: int
    nfev: int
    fun: float
    seeded: bool = True


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class Decision:
    action: Action
    course_rad: float           # commanded compass course
    speed_mps: float            # commanded speed
    delta_course_rad: float     # signed: + = to starboard (clockwise)
    delta_speed_mps: float
    cost: float                 # Eq 23 value of (delta_speed, delta_course)
    feasible: bool
    assessments: tuple[TargetAssessment, ...] = ()
    optimizer: OptimizerReport | None = None
    compute_time_s: float = 0.0
    reason: str = ""            # human-readable one-liner (goes into STATUSTEXT / logs)
    extra: dict = field(default_factory=dict)
    # the encounter memory to pass to the next decide() (service.decision.memory; None = stateless call)
    memory: "EncounterMemory | None" = None


@dataclass(frozen=True, slots=True)
class DecisionSettings:
    """Parameters of decide().  Defaults follow the paper where it gives them (§4.4, §6.1).

    The service's pydantic config maps onto this; keep it pure (no pydantic here).
    """

    profile: str = "colregs"            # "colregs" (Rules 13-17, default) | "paper" (Fig 5 exactly)
    constraint_model: str = "exact"     # "exact" collision cone (default) | "linearised" (Eq 24)
    safety_radius_m: float = 50.0       # circle radius / ellipse margin
    dcpa_threshold_m: float = 100.0     # risk gate: DCPA below this ...
    tcpa_threshold_s: float = 300.0     # ... and 0 <= TCPA below this
    horizon_s: float = 300.0            # exact cone: only conflicts within this horizon count
    in_extremis_dcpa_m: float = 60.0    # Rule 17(a)(ii)/(b) thresholds for a stand-on vessel
    in_extremis_tcpa_s: float = 60.0
    in_extremis_range_m: float = 150.0  # ... or her hull this near (Rule 17(b) "so close"; 0 = TCPA alone)
    k1: float = 1.0                     # Eq 23 weight on |delta speed| (per m/s)
    k2: float = 2.0                     # Eq 23 weight on |delta course| (per rad); see decide() docs
    max_course_change_rad: float = 1.5707963267948966  # bound on |delta course|
    min_speed_mps: float = 0.0
    max_speed_mps: float = 10.0
    rule8_min_course_change_rad: float = 0.0  # 0 = off; e.g. radians(30) for Rule 8 "readily apparent"
    rule8_min_speed_change_frac: float = 0.0  # 0 = off; e.g. 0.25
    method: str = "ics"
    population: int = 30
    iterations: int = 100
    seed: int | None = 0
    # --- added by the decision core (see docs/decision.md) ---
    head_on_bearing_tol_rad: float = 0.17453292519943295   # Rule 14: target within +-10 deg of ahead ...
    head_on_course_tol_rad: float = 0.2617993877991494     # ... on a course within +-15 deg of reciprocal
    abaft_beam_rad: float = 1.9634954084936207             # Rule 13: 112.5 deg = 22.5 deg abaft the beam
    # "hybrid" (default): coarse sweep + ICS at 4 nests x 1 iteration seeded from it + exact lattice scan
    # + refinement; "ics": the paper's ICS at population x iterations alone is the decision (solve.py)
    solver: str = "hybrid"
    sweep_course_step_rad: float = 0.08726646259971647     # coarse sweep: 5 deg ...
    sweep_speed_step_mps: float = 0.25                     # ... x 0.25 m/s (seeds the optimizer via x0)
    # --- encounter memory and seamanship (service.decision.memory; docs/decision.md "Seamanship") ---
    clear_margin_frac: float = 0.1      # past and clear: outside the risk gate widened by this fraction
    # Rule 8(b) "alteration of course alone may be the most effective action": a new manoeuvre is a
    # course alteration alone when one of at most this size clears every threat (0 = off: Eq 23 alone)
    course_alone_max_rad: float = 1.0471975511965976       # 60 deg
