"""Scenario files (TOML) for the plant, validated with pydantic (pure apart from reading the file).

Contract keys (more are accepted where listed below; unknown keys are rejected so typos surface)::

    [scenario]  name, duration_s, safety_radius_m, origin_lat_deg, origin_lon_deg
                (+ description, step_s, record_rate_hz)
    [own_ship]  north_m, east_m, course_deg, speed_mps, cruise_speed_mps, length_m, beam_m, armed,
                mode ("AUTO" | "GUIDED" | "HOLD" | "MANUAL" | "LOITER" | "RTL"),
                waypoints = [{north_m, east_m}, ...]   (+ name, mmsi, wp_radius_m)
    [[targets]] name, mmsi, north_m, east_m, course_deg, speed_mps, length_m, beam_m,
                ais_class ("A" | "B"), optional waypoints
                (+ behaviour ("constant" | "route" | "colregs"), loop, callsign, ship_type,
                 nav_status, turn_rate_max_dps, accel_mps2,
                 manoeuvres = [{at_s, course_change_deg?, speed_mps?}, ...]: timed alterations of a
                 "constant" or "colregs" target - give way, turn the wrong way, stop)
    [environment] optional: current_mps, current_to_deg (constant current on the own ship)

Courses are compass degrees (clockwise from north); positions are metres north/east of the origin.
``load_scenario(path) -> Scenario``; a bad file raises :class:`ScenarioError` whose message names the
file and each offending field.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from protocols.geo import LocalFrame

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "config" / "scenarios"


class ScenarioError(ValueError):
    """A scenario file could not be read or is invalid (message names the file and the fields)."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Waypoint(_Strict):
    north_m: float = Field(allow_inf_nan=False)
    east_m: float = Field(allow_inf_nan=False)


def _course(v: float) -> float:
    if not math.isfinite(v) or not (-360.0 <= v <= 720.0):
        raise ValueError("course_deg must be a compass angle in degrees (0..360)")
    return v % 360.0


class ScenarioInfo(_Strict):
    name: str = Field(min_length=1)
    description: str = ""
    duration_s: float = Field(gt=0.0, le=86400.0)
    safety_radius_m: float = Field(gt=0.0, le=10000.0)
    origin_lat_deg: float = Field(gt=-90.0, lt=90.0)
    origin_lon_deg: float = Field(ge=-180.0, le=180.0)
    step_s: float = Field(default=0.05, gt=0.0, le=0.5)
    record_rate_hz: float = Field(default=2.0, gt=0.0, le=100.0)


class OwnShipConfig(_Strict):
    name: str = "OWNSHIP"
    mmsi: int = Field(default=257000000, ge=100000000, le=999999999)
    north_m: float = Field(allow_inf_nan=False)
    east_m: float = Field(allow_inf_nan=False)
    course_deg: float = 0.0
    speed_mps: float = Field(default=0.0, ge=0.0, le=10.0)
    cruise_speed_mps: float = Field(default=5.0, gt=0.0, le=10.0)
    length_m: float = Field(default=8.45, gt=0.0, le=50.0)
    beam_m: float = Field(default=2.71, gt=0.0, le=20.0)
    armed: bool = True
    mode: Literal["AUTO", "GUIDED", "HOLD", "MANUAL", "LOITER", "RTL"] = "AUTO"
    wp_radius_m: float = Field(default=5.0, gt=0.0, le=500.0)
    waypoints: list[Waypoint] = Field(default_factory=list)

    _c = field_validator("course_deg")(_course)

    @model_validator(mode="after")
    def _auto_needs_waypoints(self) -> "OwnShipConfig":
        if self.mode == "AUTO" and not self.waypoints:
            raise ValueError("mode AUTO needs at least one waypoint in own_ship.waypoints")
        return self


class Manoeuvre(_Strict):
    """A timed alteration of a target: at ``at_s`` its base course turns by ``course_change_deg``
    (+ = starboard) and/or its speed becomes ``speed_mps`` (0 = stop)."""

    at_s: float = Field(ge=0.0, allow_inf_nan=False)
    course_change_deg: float = Field(default=0.0, ge=-180.0, le=180.0)
    speed_mps: float | None = Field(default=None, ge=0.0, le=50.0)


class TargetConfig(_Strict):
    name: str = Field(min_length=1, max_length=20)
    mmsi: int = Field(ge=100000000, le=999999999)
    north_m: float = Field(allow_inf_nan=False)
    east_m: float = Field(allow_inf_nan=False)
    course_deg: float = 0.0
    speed_mps: float = Field(ge=0.0, le=50.0)
    length_m: float = Field(default=20.0, gt=0.0, le=500.0)
    beam_m: float = Field(default=5.0, gt=0.0, le=80.0)
    ais_class: Literal["A", "B"] = "A"
    waypoints: list[Waypoint] = Field(default_factory=list)
    behaviour: Literal["constant", "route", "colregs"] | None = None
    loop: bool = False
    callsign: str = Field(default="", max_length=7)
    ship_type: int = Field(default=70, ge=0, le=99)
    nav_status: int = Field(default=0, ge=0, le=15)
    turn_rate_max_dps: float = Field(default=3.0, gt=0.0, le=30.0)
    accel_mps2: float = Field(default=0.2, gt=0.0, le=5.0)
    manoeuvres: list[Manoeuvre] = Field(default_factory=list)

    _c = field_validator("course_deg")(_course)

    @model_validator(mode="after")
    def _behaviour(self) -> "TargetConfig":
        if self.behaviour is None:
            object.__setattr__(self, "behaviour", "route" if self.waypoints else "constant")
        if self.behaviour == "route" and not self.waypoints:
            raise ValueError("behaviour 'route' needs waypoints")
        if self.manoeuvres and self.waypoints:
            raise ValueError("manoeuvres apply to a target without waypoints (its route sets its course)")
        return self


class EnvironmentConfig(_Strict):
    """Optional ``[environment]``: a constant ocean current acting on the own ship (targets are
    kinematic and give their course/speed over ground)."""

    current_mps: float = Field(default=0.0, ge=0.0, le=5.0)
    current_to_deg: float = 0.0  # compass direction the current sets TOWARDS

    _c = field_validator("current_to_deg")(_course)

    @property
    def current_ned_mps(self) -> tuple[float, float]:
        a = math.radians(self.current_to_deg)
        return (self.current_mps * math.cos(a), self.current_mps * math.sin(a))


class Scenario(_Strict):
    scenario: ScenarioInfo
    own_ship: OwnShipConfig
    targets: list[TargetConfig] = Field(default_factory=list)
    environment: EnvironmentConfig = Field(default_factory=EnvironmentConfig)

    @model_validator(mode="after")
    def _unique(self) -> "Scenario":
        mmsis = [t.mmsi for t in self.targets] + [self.own_ship.mmsi]
        if len(set(mmsis)) != len(mmsis):
            raise ValueError("MMSIs must be unique (targets and own_ship)")
        names = [t.name for t in self.targets]
        if len(set(names)) != len(names):
            raise ValueError("target names must be unique")
        return self

    @property
    def frame(self) -> LocalFrame:
        return LocalFrame(self.scenario.origin_lat_deg, self.scenario.origin_lon_deg)


def _format_errors(source: str, err: ValidationError) -> str:
    lines = [f"{source}: invalid scenario ({err.error_count()} error(s))"]
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "(top level)"
        lines.append(f"  - {loc}: {e['msg']}")
    return "\n".join(lines)


def parse_scenario(data: dict, source: str = "<scenario>") -> Scenario:
    """Validate a scenario mapping (as read from TOML)."""
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(_format_errors(source, err)) from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.  A bare name (``"head_on"``) is looked up in
    ``config/scenarios/``.  Raises :class:`ScenarioError` with a clear message."""
    p = Path(path)
    if not p.exists() and not p.suffix and (SCENARIO_DIR / f"{p.name}.toml").exists():
        p = SCENARIO_DIR / f"{p.name}.toml"
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"{p}: scenario file not found") from None
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{p}: not valid TOML: {err}") from None
    return parse_scenario(data, str(p))


def list_scenarios() -> list[Path]:
    """The shipped scenario files."""
    return sorted(SCENARIO_DIR.glob("*.toml"))
