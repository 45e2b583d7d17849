"""Service configuration: one pydantic-settings root model, a TOML file and environment overrides.

Sources, highest priority first:

1. keyword arguments to :func:`load_config` / ``ColavConfig(...)`` (tests),
2. environment variables ``USV_COLAV__SECTION__KEY`` (nested delimiter ``__``; values may be JSON,
   e.g. ``USV_COLAV__GUIDANCE__ENGAGE_MODES='["AUTO","RTL"]'``),
3. the TOML file (``config/usv-colav.toml`` is the shipped, commented example),
4. the defaults embedded here, so the service runs with no file at all.

Degrees appear only at this edge (``*_deg`` fields); :meth:`DecisionConfig.to_settings` converts
them to the radians of :class:`service.decision.types.DecisionSettings`.

An invalid configuration raises :class:`ConfigError` whose message names every bad field
(``decision.safety_radius_m: Input should be greater than 0``).
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationError, field_validator, model_validator
from pydantic_settings import BaseSettings, PydanticBaseSettingsSource, SettingsConfigDict
from pydantic_settings import TomlConfigSettingsSource

from protocols.ardupilot import ROVER_MODE_NAMES, ROVER_MODES
from protocols.zenoh_cfg import key_prefix
from service.decision.types import DecisionSettings

ENV_PREFIX = "USV_COLAV__"
ENV_CONFIG_FILE = "USV_COLAV_CONFIG"   # path of the TOML file when --config is not given



from service.config_links import (  # noqa: E402,F401  (re-exported: service.config is the public module)
    DEFAULT_STREAM_RATES_HZ, AisConfig, ConfigError, MavlinkConfig, SigningConfig, VesselConfig, ZenohAuthConfig,
    ZenohConfig, ZenohTlsConfig, _Section,
)


class DecisionConfig(_Section):
    """Maps onto :class:`DecisionSettings` (paper §4.4, §6.1 defaults); degrees at this edge."""

    rate_hz: float = Field(5.0, gt=0, le=50, description="decision cycle, in autopilot time")
    run_in_thread: bool = Field(False, description="run decide() on a worker thread instead of inline in "
                                                   "the event loop (GIL hand-offs cost ~5 ms per cycle)")
    profile: Literal["colregs", "paper"] = "colregs"
    constraint_model: Literal["exact", "linearised"] = "exact"
    safety_radius_m: float = Field(50.0, gt=0)
    dcpa_threshold_m: float = Field(100.0, gt=0)
    tcpa_threshold_s: float = Field(300.0, gt=0)
    horizon_s: float = Field(300.0, gt=0)
    in_extremis_dcpa_m: float = Field(60.0, ge=0)
    in_extremis_tcpa_s: float = Field(60.0, ge=0)
    in_extremis_range_m: float = Field(150.0, ge=0)
    k1: float = Field(1.0, ge=0, description="Eq 23 weight on |delta speed|")
    k2: float = Field(2.0, ge=0, description="Eq 23 weight on |delta course|")
    max_course_change_deg: float = Field(90.0, gt=0, le=180)
    min_speed_mps: float = Field(0.0, ge=0)
    max_speed_mps: float = Field(10.0, gt=0)
    # COLREGS Rule 8(b): an alteration "large enough to be readily apparent", on by default in the
    # service (the pure core's DecisionSettings default is the paper's method, off); 0 = off
    rule8_min_course_change_deg: float = Field(30.0, ge=0, le=90, description="Rule 8(b): a course alteration "
                                               "is at least this large (0 = off)")
    rule8_min_speed_change_frac: float = Field(0.25, ge=0, le=1, description="Rule 8(b): a speed alteration "
                                               "is at least this fraction of the speed (0 = off)")
    rule8_course_margin_deg: float = Field(3.0, ge=0, le=15, description="Rule 8(b) as others see it: "
                                           "command this much more than the minimum, so the observed "
                                           "course over ground reaches it (autopilot steady-state error, "
                                           "COG noise at takeover)")
    course_alone_max_deg: float = Field(60.0, ge=0, le=180, description="Rule 8(b): a new manoeuvre is a "
                                        "course alteration alone when one of at most this clears (0 = Eq 23)")
    clear_margin_frac: float = Field(0.1, ge=0, le=2, description="past and clear: outside the risk gate "
                                     "widened by this fraction (hysteresis)")
    solver: Literal["hybrid", "ics"] = Field("hybrid", description="'hybrid': coarse sweep + the optimizer at "
                                             "4 x 1 seeded from it + exact lattice scan + refinement (fast, "
                                             "never worse than the grid); 'ics': the optimizer alone at "
                                             "population x iterations is the decision (the paper's method)")
    method: Literal["ics", "cs", "pso"] = Field("ics", description="the optimizer (service.decision.optimize.METHODS): "
                                                "the paper's improved cuckoo search, its standard CS or PSO")
    population: int = Field(30, ge=4, description="optimizer population (solver = 'ics' only)")
    iterations: int = Field(100, ge=1, description="optimizer iterations (solver = 'ics' only)")
    seed: int | None = 0

    @model_validator(mode="after")
    def _speeds(self) -> "DecisionConfig":
        if self.min_speed_mps >= self.max_speed_mps:
            raise ValueError("min_speed_mps must be below max_speed_mps")
        return self

    def to_settings(self) -> DecisionSettings:
        """The pure :class:`DecisionSettings` (degrees -> radians); ``rate_hz``/``run_in_thread`` stay here."""
        return DecisionSettings(
            profile=self.profile, constraint_model=self.constraint_model,
            safety_radius_m=self.safety_radius_m, dcpa_threshold_m=self.dcpa_threshold_m,
            tcpa_threshold_s=self.tcpa_threshold_s, horizon_s=self.horizon_s,
            in_extremis_dcpa_m=self.in_extremis_dcpa_m, in_extremis_tcpa_s=self.in_extremis_tcpa_s,
            in_extremis_range_m=self.in_extremis_range_m,
            k1=self.k1, k2=self.k2, max_course_change_rad=math.radians(self.max_course_change_deg),
            min_speed_mps=self.min_speed_mps, max_speed_mps=self.max_speed_mps,
            rule8_min_course_change_rad=math.radians(self.rule8_min_course_change_deg + self.rule8_course_margin_deg
                                                     if self.rule8_min_course_change_deg > 0 else 0.0),
            rule8_min_speed_change_frac=self.rule8_min_speed_change_frac,
            course_alone_max_rad=math.radians(self.course_alone_max_deg), clear_margin_frac=self.clear_margin_frac,
            method=self.method, population=self.population, iterations=self.iterations, seed=self.seed,
            solver=self.solver,
        )


class GuidanceConfig(_Section):
    engage_modes: list[str] = Field(default_factory=lambda: ["AUTO"],
                                    description="autopilot modes the service may take over from")
    require_armed: bool = True
    engage_cycles: int = Field(1, ge=1, description="consecutive threat cycles before the first takeover")
    reengage_cycles: int = Field(2, ge=1, description="... and after a resume (re-engagement needs a real threat)")
    clear_cycles: int = Field(10, ge=1, description="consecutive clear cycles before resuming")
    clear_time_s: float = Field(5.0, ge=0, description="... and at least this long clear (autopilot time)")
    mode_timeout_s: float = Field(1.5, gt=0, description="wait for ACK + heartbeat of a mode change (wall)")
    mode_retries: int = Field(3, ge=0)
    engage_backoff_s: float = Field(5.0, ge=0, description="after a refused takeover, wait this long")
    mode_confirm_s: float = Field(1.5, ge=0, description="a mode change the service did not ask for is "
                                  "believed when no heartbeat contradicts it for this long (autopilot "
                                  "time; > the autopilot's heartbeat period; 0 = believe every heartbeat)")
    shutdown_timeout_s: float = Field(5.0, gt=0, description="bounded hand-back on SIGINT/SIGTERM (wall)")
    replan_reference: Literal["mission", "current"] = Field(
        "mission", description="while avoiding, decide() alters the mission velocity (course/speed when "
                               "the service took over) - 'current' alters the present velocity instead")
    return_intercept_deg: float = Field(15.0, ge=0, le=90, description="when clear, steer back onto the leg at "
                                        "this angle before handing back (0 = hand back where the boat is)")
    return_capture_m: float = Field(5.0, gt=0, description="... and hand back within this cross-track error")

    @field_validator("engage_modes")
    @classmethod
    def _modes(cls, v: list[str]) -> list[str]:
        out = []
        for name in v:
            n = name.upper()
            if n not in ROVER_MODES:
                raise ValueError(f"unknown Rover mode {name!r} (one of {', '.join(ROVER_MODES)})")
            if n == "GUIDED":
                raise ValueError("GUIDED cannot be an engage mode (it is the mode the service flies in)")
            out.append(n)
        if not out:
            raise ValueError("at least one engage mode is needed")
        return out

    @property
    def engage_mode_numbers(self) -> frozenset[int]:
        return frozenset(ROVER_MODES[m] for m in self.engage_modes)


_TRACK_SOURCES = ("ais_vessel", "nmea", "zenoh")


class TracksConfig(_Section):
    """The track table's policy (``service.tracks``, docs/tracks.md)."""

    max_age_s: float = Field(60.0, gt=0, description="drop an AIS track not updated for this long "
                                                     "(external Zenoh tracks: 10 s, service.tracks)")
    max_range_m: float = Field(5000.0, gt=0, description="ignore targets further than this; a report "
                                                         "beyond it is not admitted to the table")
    admit_margin_m: float = Field(1000.0, ge=0, description="reports up to max_range_m + this are admitted "
                                                            "(in the table, not yet decided on): a vessel "
                                                            "closing in is there before its next report")
    max_tracks: int = Field(1024, ge=1, description="table capacity; eviction far and stale first, "
                                                    "never a threat or a nearer track for a farther one")
    source_priority: list[str] = Field(default_factory=lambda: list(_TRACK_SOURCES),
                                       description="track sources, highest priority first")
    fusion_gate_m: float = Field(150.0, gt=0, description="two sources of one vessel farther apart than "
                                                          "this are kept as separate threats")
    fusion_gate_mps: float = Field(3.0, gt=0, description="... or with velocities differing by more")
    own_ship_gate_m: float = Field(100.0, gt=0, description="own-ship AIS (VDO) must be this close to the "
                                                            "autopilot's position ...")
    own_ship_gate_mps: float = Field(2.0, gt=0, description="... and its velocity this close")
    future_tolerance_s: float = Field(2.0, ge=0, description="reject external stamps this far in the future")
    max_target_speed_mps: float = Field(25.72, gt=0, description="reject target reports faster than this "
                                                                 "(25.72 m/s = 50 kn)")
    new_tracks_per_s: dict[str, float] = Field(
        default_factory=lambda: {"ais_vessel": 50.0, "nmea": 200.0, "zenoh": 50.0},
        description="new identities admitted per second, per source (burst: rate_burst_s)")
    min_report_interval_s: dict[str, float] = Field(
        default_factory=lambda: {"ais_vessel": 0.5, "nmea": 0.5, "zenoh": 0.1},
        description="at most one report per identity and source in this interval")
    rate_burst_s: float = Field(5.0, gt=0)
    anchor_swing_m: float = Field(50.0, ge=0, description="swing circle added to a vessel at anchor")
    uncertainty_growth_mps: float = Field(1.0, ge=0, description="a track's safety region grows by this "
                                                                 "per second of age beyond the grace")
    uncertainty_grace_s: float = Field(12.0, ge=0)
    uncertainty_max_m: float = Field(500.0, ge=0)
    lost_hold_max_s: float = Field(600.0, gt=0, description="a lost threat is held at most this long")
    stale_by_class: bool = Field(True, description="an AIS vessel that reports every 30 s or 3 min (class B, "
                                                   "at anchor / moored) is kept to its IEC 62388 lost-target "
                                                   "time (3 / 18 min) instead of max_age_s")
    manoeuvre_turn_deg: float = Field(30.0, ge=0, le=180, description="an AIS vessel whose recent reports show "
                                      "her altering course or speed may alter this much more: her region grows "
                                      "from the report time (0 = off)")

    @field_validator("source_priority")
    @classmethod
    def _priority(cls, v: list[str]) -> list[str]:
        if sorted(v) != sorted(_TRACK_SOURCES):
            raise ValueError(f"must order exactly {list(_TRACK_SOURCES)}")
        return v

    @field_validator("new_tracks_per_s", "min_report_interval_s")
    @classmethod
    def _per_source(cls, v: dict[str, float]) -> dict[str, float]:
        unknown = set(v) - set(_TRACK_SOURCES)
        if unknown:
            raise ValueError(f"unknown track sources {sorted(unknown)}")
        if any(not (x >= 0 and math.isfinite(x)) for x in v.values()):
            raise ValueError("values must be >= 0")
        return {k: float(x) for k, x in v.items()}


class RecordsConfig(_Section):
    dir: str | None = Field("runs/latest", description="run directory for logs; empty = no records")
    decisions_file: str = "decisions.jsonl"
    max_file_mb: float = Field(100.0, ge=0, description="rotate decisions_file before it passes this size "
                                                        "(MB; 0 = never): it becomes <name>.1.jsonl, ...")
    backups: int = Field(9, ge=0, le=999, description="rotated decision files kept (the oldest is deleted)")
    log_format: Literal["kv", "json"] = "kv"
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"

    @field_validator("dir")
    @classmethod
    def _empty_is_none(cls, v: str | None) -> str | None:
        return None if v is None or v.strip() == "" else v

    @field_validator("max_file_mb")
    @classmethod
    def _rotation_size(cls, v: float) -> float:
        if 0.0 < v < 0.001:
            raise ValueError("max_file_mb must be 0 (never rotate) or >= 0.001 (1 kB)")
        return v


class ColavConfig(BaseSettings):
    """Root of the configuration (see ``config/usv-colav.toml``)."""

    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX, env_nested_delimiter="__", extra="forbid", validate_default=True,
        case_sensitive=False,
    )

    vessel: VesselConfig = Field(default_factory=VesselConfig)
    mavlink: MavlinkConfig = Field(default_factory=MavlinkConfig)
    ais: AisConfig = Field(default_factory=AisConfig)
    zenoh: ZenohConfig = Field(default_factory=ZenohConfig)
    decision: DecisionConfig = Field(default_factory=DecisionConfig)
    guidance: GuidanceConfig = Field(default_factory=GuidanceConfig)
    tracks: TracksConfig = Field(default_factory=TracksConfig)
    records: RecordsConfig = Field(default_factory=RecordsConfig)

    @classmethod
    def settings_customise_sources(cls, settings_cls, init_settings, env_settings, dotenv_settings,
                                   file_secret_settings) -> tuple[PydanticBaseSettingsSource, ...]:
        sources: list[PydanticBaseSettingsSource] = [init_settings, env_settings]
        path = _CURRENT_TOML.get("path")
        if path is not None:
            sources.append(TomlConfigSettingsSource(settings_cls, toml_file=path))
        return tuple(sources)

    def decision_settings(self) -> DecisionSettings:
        """The decision's settings as the service uses them: ``decision.to_settings()`` with the own
        hull in the clearance.  The paper's USV is a point; ours keeps ``decision.safety_radius_m``
        from the circle around its hull (``vessel.hull_radius_m``), so the radius decide() plans with,
        from the own reference point, is ``safety_radius_m + hull_radius_m`` (an 8 x 3 m hull: +4.3 m).
        The targets' hulls are the ellipse model's (section 3.2)."""
        s = self.decision.to_settings()
        return dataclasses.replace(s, safety_radius_m=s.safety_radius_m + self.vessel.hull_radius_m)

    @model_validator(mode="after")
    def _zenoh_keys(self) -> "ColavConfig":
        key_prefix(self.vessel.name, self.zenoh.prefix)   # the publisher's check, at load time
        return self

    # -- views ----------------------------------------------------------------------------------
    def key(self, leaf: str) -> str:
        return self.zenoh.key(self.vessel.name, leaf)

    def to_toml_dict(self) -> dict:
        return self.model_dump(mode="json")


_CURRENT_TOML: dict[str, Path | None] = {"path": None}


def _format_error(exc: ValidationError, source: str) -> str:
    lines = [f"invalid configuration ({source}):"]
    for err in exc.errors():
        loc = ".".join(str(p) for p in err.get("loc", ())) or "(root)"
        msg = err.get("msg", "invalid")
        if "input" in err and err.get("type") not in ("missing",):
            inp = err["input"]
            if not isinstance(inp, dict):
                msg = f"{msg} (got {inp!r})"
        lines.append(f"  {loc}: {msg}")
    return "\n".join(lines)


def load_config(path: str | os.PathLike | None = None, **overrides: Any) -> ColavConfig:
    """Load the config from ``path`` (TOML; default ``$USV_COLAV_CONFIG``, else defaults only),
    apply ``USV_COLAV__*`` environment overrides, validate.  Raises :class:`ConfigError`."""
    if path is None:
        env_path = os.environ.get(ENV_CONFIG_FILE)
        path = env_path if env_path else None
    p: Path | None = None
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise ConfigError(f"config file not found: {p}")
        try:
            import tomllib

            with p.open("rb") as fh:
                tomllib.load(fh)
        except Exception as exc:  # syntax errors get a clear message with the position
            raise ConfigError(f"config file {p} is not valid TOML: {exc}") from None
    source = f"file {p}" if p else "defaults"
    _CURRENT_TOML["path"] = p
    try:
        return ColavConfig(**overrides)
    except ValidationError as exc:
        raise ConfigError(_format_error(exc, source + " + environment")) from None
    except ValueError as exc:  # e.g. an env value that is not valid JSON
        raise ConfigError(f"invalid configuration ({source} + environment): {exc}") from None
    finally:
        _CURRENT_TOML["path"] = None


def dump_toml(cfg: ColavConfig) -> str:
    """The effective configuration as TOML text (for ``usv-colav check-config``)."""
    data = cfg.model_dump(mode="json")
    out: list[str] = []
    for section, values in data.items():
        scalars = {k: v for k, v in values.items() if not isinstance(v, dict)}
        tables = {k: v for k, v in values.items() if isinstance(v, dict)}
        out.append(f"[{section}]")
        for k, v in scalars.items():
            if v is None:
                out.append(f"# {k} = (unset)")
            else:
                out.append(f"{k} = {_toml_value(v)}")
        for k, v in tables.items():
            out.append(f"\n[{section}.{k}]")
            for kk, vv in v.items():
                out.append(f"# {kk} = (unset)" if vv is None else f"{kk} = {_toml_value(vv)}")
        out.append("")
    return "\n".join(out)


def _toml_value(v: Any) -> str:
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return json.dumps(v)


__all__ = [
    "ColavConfig", "ConfigError", "load_config", "dump_toml", "ROVER_MODES", "ROVER_MODE_NAMES",
    "VesselConfig", "MavlinkConfig", "AisConfig", "ZenohConfig", "ZenohTlsConfig", "ZenohAuthConfig", "DecisionConfig", "GuidanceConfig",
    "TracksConfig", "RecordsConfig",
]
