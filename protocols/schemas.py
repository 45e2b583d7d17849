"""Pydantic v2 models of every JSON message the service puts on (or takes from) Zenoh.

Key expressions (see ``protocols.zenoh_cfg.key_expr`` and docs/zenoh.md):

=========================  ===================  =======================================
key                        model                direction / rate
=========================  ===================  =======================================
``usv/<v>/colav/decision``  :class:`DecisionMsg`    out, every decision cycle
``usv/<v>/colav/tracks``    :class:`TrackTableMsg`  out, 1 Hz
``usv/<v>/colav/status``    :class:`StatusMsg`      out, on change and periodically
``usv/<v>/colav/tracks_in`` :class:`ExternalTrackMsg` in (fused radar / camera tracks)
=========================  ===================  =======================================

Conventions (DEVELOPERS.md): units in every field name, SI except angles, which are
**degrees on the wire** (``course_deg``, ``bearing_deg``), compass convention: clockwise from
north, NED.  Positions are WGS-84 degrees (``lat_deg``/``lon_deg``) and/or metres in the
service's local NED frame (``north_m``/``east_m`` about the origin published in
:class:`TrackTableMsg`).  Every message carries ``schema_version``; a consumer must check it.
Non-finite numbers (NaN, inf) are not valid JSON and are refused; "undefined" is ``null``.

``protocols`` must not import ``service``: the enum value lists below mirror
``service/decision/types.py`` (a test checks they stay equal).  The ``*_from_*`` helpers are
duck-typed over the service's dataclasses for the same reason.

Output models are frozen and forbid unknown fields (a typo in the publisher fails loudly in
tests).  The input model :class:`ExternalTrackMsg` is strict: unknown fields, wrong types,
out-of-range values, missing position/velocity or ambiguous position/velocity are rejected;
use :func:`parse_external_tracks`, which never raises and returns a short reason code for the
daemon's counters.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field

from .schema_types import (KNOWN_SERVICE_STATES, SCHEMA_VERSION, ActionName, CourseDeg, EncounterName,  # noqa: F401
                           LatDeg, LonDeg, Mmsi, NonNegFloat, RoleName, SideName, SignedDeg, TrackId,
                           TrackShape, TrackSource, VesselName, _Out, _STATE_PATTERN)
from .schemas_in import (MAX_EXTERNAL_PAYLOAD_BYTES, MAX_EXTERNAL_TRACKS, PARSE_REASONS,  # noqa: F401
                         ExternalTrack, ExternalTrackBatch, ExternalTrackMsg, ParseResult,
                         parse_external_tracks)

# --------------------------------------------------------------------------------------
# DecisionMsg
# --------------------------------------------------------------------------------------


class OwnShipMsg(_Out):
    """Own-ship state used by the decision (dead-reckoned to decision time)."""

    north_m: float = Field(description="local NED north of the frame origin, m")
    east_m: float = Field(description="local NED east of the frame origin, m")
    lat_deg: LatDeg | None = None
    lon_deg: LonDeg | None = None
    course_deg: CourseDeg = Field(description="course over ground, compass degrees")
    speed_mps: NonNegFloat = Field(description="speed over ground, m/s")
    heading_deg: CourseDeg | None = Field(default=None, description="hull heading, compass degrees (informational)")


class TargetAssessmentMsg(_Out):
    """Per-target assessment (COLREGS encounter, role, CPA) — mirrors ``TargetAssessment``."""

    target_id: TrackId
    encounter: EncounterName = Field(description="COLREGS encounter (Rules 13-15)")
    role: RoleName = Field(description="what the rules ask of the own ship (Rules 16-17)")
    required_side: SideName = Field(description="side on which the own ship must pass the target")
    range_m: NonNegFloat
    bearing_deg: CourseDeg = Field(description="compass bearing of the target from the own ship")
    relative_bearing_deg: CourseDeg | None = Field(default=None, description="bearing relative to own course, [0, 360)")
    dcpa_m: NonNegFloat | None = Field(default=None, description="distance at CPA at current velocities; null = undefined")
    tcpa_s: float | None = Field(default=None, description="time to CPA, s (negative = CPA passed); null = undefined (no relative motion)")
    risk: bool = Field(description="inside the DCPA/TCPA risk gate")
    in_cone: bool = Field(description="current relative velocity inside the exact collision cone")
    binding: bool = Field(default=False, description="this target's constraint is active at the chosen manoeuvre")
    dcpa_after_m: NonNegFloat | None = Field(default=None, description="DCPA with the chosen manoeuvre")
    tcpa_after_s: float | None = Field(default=None, description="TCPA with the chosen manoeuvre")


class OptimizerMsg(_Out):
    """Optimizer result summary (ICS or a reference method)."""

    method: str = Field(max_length=32)
    nit: int = Field(ge=0, description="iterations")
    nfev: int = Field(ge=0, description="fitness evaluations")
    fun: float | None = Field(description="best objective value (Eq 23 cost plus penalties); null = not finite")
    seeded: bool = True


class DecisionMsg(_Out):
    """One decision cycle (published every cycle on ``usv/<vessel>/colav/decision``)."""

    schema_version: Literal[1] = SCHEMA_VERSION
    vessel: VesselName
    seq: int = Field(ge=0, description="decision cycle counter since start")
    autopilot_time_s: float = Field(description="autopilot clock (time since boot) at decision time, s")
    utc_iso: str | None = Field(default=None, max_length=40, description="UTC wall time, ISO 8601")
    state: str = Field(pattern=_STATE_PATTERN,
                       description="guidance state, e.g. " + "/".join(KNOWN_SERVICE_STATES))
    action: ActionName
    course_deg: CourseDeg = Field(description="commanded compass course")
    speed_mps: NonNegFloat = Field(description="commanded speed")
    delta_course_deg: SignedDeg = Field(description="commanded minus current course, + = to starboard")
    delta_speed_mps: float
    cost: float | None = Field(description="Eq 23 value of (delta speed, delta course); null = not finite")
    feasible: bool
    own: OwnShipMsg
    targets: list[TargetAssessmentMsg] = Field(default_factory=list, max_length=1024)
    optimizer: OptimizerMsg | None = None
    compute_time_ms: NonNegFloat
    reason: str = Field(default="", max_length=512)


# --------------------------------------------------------------------------------------
# TrackTableMsg
# --------------------------------------------------------------------------------------


class TrackMsg(_Out):
    """One entry of the track table, dead-reckoned to the message time."""

    target_id: TrackId = Field(description="e.g. mmsi:244660000 or ext:<id>")
    source: TrackSource = Field(description="source of the kinematics in use")
    mmsi: Mmsi | None = None
    name: str | None = Field(default=None, max_length=64)
    lat_deg: LatDeg | None = None
    lon_deg: LonDeg | None = None
    north_m: float
    east_m: float
    course_deg: CourseDeg
    speed_mps: NonNegFloat
    length_m: NonNegFloat = Field(default=0.0, description="0 = unknown")
    beam_m: NonNegFloat = Field(default=0.0, description="0 = unknown")
    shape: TrackShape
    age_s: NonNegFloat = Field(description="time since the kinematic report in use, s")


class TrackTableMsg(_Out):
    """The track table (1 Hz on ``usv/<vessel>/colav/tracks``)."""

    schema_version: Literal[1] = SCHEMA_VERSION
    vessel: VesselName
    autopilot_time_s: float
    utc_iso: str | None = Field(default=None, max_length=40)
    origin_lat_deg: LatDeg | None = Field(default=None, description="local NED frame origin (north_m/east_m are about it)")
    origin_lon_deg: LonDeg | None = None
    tracks: list[TrackMsg] = Field(default_factory=list, max_length=4096)


# --------------------------------------------------------------------------------------
# StatusMsg
# --------------------------------------------------------------------------------------


class StatusMsg(_Out):
    """Service status (``usv/<vessel>/colav/status``)."""

    schema_version: Literal[1] = SCHEMA_VERSION
    vessel: VesselName
    autopilot_time_s: float | None = None
    utc_iso: str | None = Field(default=None, max_length=40)
    state: str = Field(pattern=_STATE_PATTERN, description="guidance / service state")
    state_since_s: float | None = Field(default=None, description="autopilot time (s) at which the guidance "
                                        "entered its present state; None before its first change and while the "
                                        "autopilot time is not known")
    link_up: bool = Field(description="MAVLink heartbeat from the autopilot is current")
    autopilot_mode: str | None = Field(default=None, max_length=32, description="e.g. AUTO, GUIDED, HOLD")
    armed: bool | None = None
    engaged: bool = Field(default=False, description="the service is commanding the autopilot")
    zenoh_up: bool | None = None
    n_tracks: int = Field(default=0, ge=0)
    counters: dict[str, Annotated[int, Field(ge=0)]] = Field(default_factory=dict, description="monotonic counters (rejections, messages, ...)")
    message: str = Field(default="", max_length=512)
    version: str | None = Field(default=None, max_length=32)


# --------------------------------------------------------------------------------------
# Duck-typed builders from the service's dataclasses (no import of service)
# --------------------------------------------------------------------------------------


def _val(x: Any) -> Any:
    return getattr(x, "value", x)


def _deg360(rad: float) -> float:
    d = math.degrees(rad) % 360.0
    return 0.0 if d >= 360.0 else d  # float rounding of -tiny % 360


def _deg180(rad: float) -> float:
    return (math.degrees(rad) + 180.0) % 360.0 - 180.0


def _finite_or_none(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def assessment_msg(a: Any) -> TargetAssessmentMsg:
    """``service.decision.types.TargetAssessment`` -> :class:`TargetAssessmentMsg`."""
    return TargetAssessmentMsg(
        target_id=a.target_id,
        encounter=_val(a.encounter),
        role=_val(a.role),
        required_side=_val(a.required_side),
        range_m=float(a.range_m),
        bearing_deg=_deg360(a.bearing_rad),
        relative_bearing_deg=_deg360(a.relative_bearing_rad) if getattr(a, "relative_bearing_rad", None) is not None else None,
        dcpa_m=_finite_or_none(a.dcpa_m),
        tcpa_s=_finite_or_none(a.tcpa_s),
        risk=bool(a.risk),
        in_cone=bool(a.in_cone),
        binding=bool(getattr(a, "binding", False)),
        dcpa_after_m=_finite_or_none(getattr(a, "dcpa_after_m", None)),
        tcpa_after_s=_finite_or_none(getattr(a, "tcpa_after_s", None)),
    )


def own_ship_msg(own: Any, lat_deg: float | None = None, lon_deg: float | None = None) -> OwnShipMsg:
    """``service.decision.types.OwnShip`` -> :class:`OwnShipMsg`."""
    hdg = getattr(own, "heading_rad", None)
    return OwnShipMsg(
        north_m=float(own.north_m), east_m=float(own.east_m), lat_deg=lat_deg, lon_deg=lon_deg,
        course_deg=_deg360(own.course_rad), speed_mps=max(0.0, float(own.speed_mps)),
        heading_deg=_deg360(hdg) if hdg is not None else None,
    )


def decision_msg_from(decision: Any, own: Any, *, vessel: str, seq: int, autopilot_time_s: float,
                      state: str, utc_iso: str | None = None, own_lat_deg: float | None = None,
                      own_lon_deg: float | None = None) -> DecisionMsg:
    """Build a :class:`DecisionMsg` from ``service.decision.types.Decision`` and ``OwnShip``.

    Raises ``pydantic.ValidationError`` if the decision holds values outside the schema
    (e.g. NaN course) — the publisher should catch, count and skip.
    """
    opt = getattr(decision, "optimizer", None)
    return DecisionMsg(
        vessel=vessel, seq=seq, autopilot_time_s=float(autopilot_time_s), utc_iso=utc_iso,
        state=state, action=_val(decision.action),
        course_deg=_deg360(decision.course_rad), speed_mps=max(0.0, float(decision.speed_mps)),
        delta_course_deg=_deg180(decision.delta_course_rad),
        delta_speed_mps=float(decision.delta_speed_mps),
        cost=_finite_or_none(decision.cost),
        feasible=bool(decision.feasible),
        own=own_ship_msg(own, own_lat_deg, own_lon_deg),
        targets=[assessment_msg(a) for a in decision.assessments],
        optimizer=None if opt is None else OptimizerMsg(
            method=str(opt.method), nit=int(opt.nit), nfev=int(opt.nfev),
            fun=_finite_or_none(opt.fun),
            seeded=bool(getattr(opt, "seeded", True))),
        compute_time_ms=max(0.0, float(decision.compute_time_s) * 1000.0),
        reason=str(getattr(decision, "reason", ""))[:512],
    )


# --------------------------------------------------------------------------------------
# JSON Schema
# --------------------------------------------------------------------------------------

SCHEMA_MODELS: Mapping[str, type[BaseModel]] = {
    "decision": DecisionMsg,
    "track_table": TrackTableMsg,
    "status": StatusMsg,
    "external_track": ExternalTrackMsg,
}
"""File stem -> model; ``python -m protocols.schema_gen`` writes ``docs/schemas/<stem>.schema.json``."""


def json_schema(name: str) -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of one message, as committed under docs/schemas/."""
    model = SCHEMA_MODELS[name]
    mode = "validation" if name == "external_track" else "serialization"
    schema = model.model_json_schema(mode=mode)
    out: dict[str, Any] = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"https://usv-colav.invalid/schemas/{name}.schema.json",
        "x-schema-version": SCHEMA_VERSION,
    }
    out.update(schema)
    return out


def all_schemas() -> dict[str, dict[str, Any]]:
    return {name: json_schema(name) for name in SCHEMA_MODELS}
