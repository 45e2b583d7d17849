"""The guidance state machine's vocabulary (service.guidance): its states, the events it is fed
(frozen dataclasses, as h11's), the commands it returns, its settings and counters."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Union

from protocols.ardupilot import ROVER_MODE_NAMES
from service.decision._fastinit import fast_frozen_init
from service.decision.types import Decision

ROVER_GUIDED = 15
SEVERITY_CRITICAL = 2
SEVERITY_WARNING = 4
SEVERITY_NOTICE = 5
SEVERITY_INFO = 6


class State(str, enum.Enum):
    STANDBY = "standby"      # not eligible: no heartbeat yet, disarmed, or not in an engage mode
    TRANSIT = "transit"      # autopilot flies its mission; watching
    ENGAGING = "engaging"    # GUIDED requested, awaiting confirmation
    AVOID = "avoid"          # GUIDED confirmed; streaming velocity setpoints
    RESUMING = "resuming"    # prior mode requested, awaiting confirmation
    OVERRIDE = "override"    # operator took control; latched until an engage mode returns


ACTIVE_STATES = frozenset({State.ENGAGING, State.AVOID, State.RESUMING})


# -- events -------------------------------------------------------------------------------------
# (the four made every message or cycle get service.decision._fastinit's __init__: the same objects)
@fast_frozen_init
@dataclass(frozen=True, slots=True)
class Heartbeat:
    t_s: float
    wall_s: float
    custom_mode: int
    armed: bool


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class DecisionMade:
    t_s: float
    wall_s: float
    decision: Decision
    on_track: bool = True     # the own ship is back on its mission leg (service.returnleg)


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class CommandAck:
    t_s: float
    wall_s: float
    command: int
    result: int


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class Tick:
    t_s: float
    wall_s: float


@dataclass(frozen=True, slots=True)
class ShutdownRequested:
    t_s: float
    wall_s: float


@dataclass(frozen=True, slots=True)
class AutopilotReboot:
    """The autopilot's clock went back to a fresh boot (service.clock): not an operator action."""
    t_s: float
    wall_s: float


Event = Union[Heartbeat, DecisionMade, CommandAck, Tick, ShutdownRequested, AutopilotReboot]


# -- commands -----------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class SetMode:
    custom_mode: int
    name: str
    attempt: int            # 1 = first try


@dataclass(frozen=True, slots=True)
class VelocitySetpoint:
    course_rad: float       # compass
    speed_mps: float


@dataclass(frozen=True, slots=True)
class StatusText:
    text: str
    severity: int = SEVERITY_INFO


Command = Union[SetMode, VelocitySetpoint, StatusText]


@dataclass(frozen=True, slots=True)
class GuidanceSettings:
    engage_modes: frozenset[int] = frozenset({10})   # AUTO
    guided_mode: int = ROVER_GUIDED
    require_armed: bool = True
    engage_cycles: int = 1
    reengage_cycles: int = 2
    clear_cycles: int = 10
    clear_time_s: float = 5.0
    mode_timeout_s: float = 1.5
    mode_retries: int = 3
    engage_backoff_s: float = 5.0
    setpoint_period_s: float = 0.25
    mode_names: dict = field(default_factory=lambda: dict(ROVER_MODE_NAMES))

    def __post_init__(self) -> None:
        if self.setpoint_period_s > 0.5:
            raise ValueError("setpoint_period_s must be <= 0.5 (>= 2 Hz while avoiding)")
        if self.guided_mode in self.engage_modes:
            raise ValueError("the guided mode cannot be an engage mode")

    def name(self, mode: int | None) -> str:
        if mode is None:
            return "?"
        return self.mode_names.get(mode, f"MODE{mode}")


@dataclass
class GuidanceStats:
    transitions: int = 0
    engagements: int = 0
    resumes: int = 0
    overrides: int = 0
    mode_requests: int = 0
    mode_retries: int = 0
    mode_failures: int = 0
    acks_missing: int = 0       # confirmed by heartbeat after the ACK never came
    setpoints: int = 0
    decisions: int = 0
    stand_on_cycles: int = 0
    emergency_cycles: int = 0


@dataclass
class _Pending:
    mode: int
    attempt: int
    sent_wall_s: float
    acked: bool = False
