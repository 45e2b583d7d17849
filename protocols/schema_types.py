"""The shared part of the Zenoh message schemas (``protocols.schemas``): the schema version, the enum
value lists mirrored from ``service/decision/types.py``, the field types and the two base models
(output: frozen, no unknown fields; input: strict as well)."""

from __future__ import annotations

import enum
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, StringConstraints

SCHEMA_VERSION = 1
"""Bumped on any incompatible change of any message below."""

# --------------------------------------------------------------------------------------
# Enums mirrored from service/decision/types.py (values only; protocols never imports service)
# --------------------------------------------------------------------------------------


class EncounterName(str, enum.Enum):
    """Mirror of ``service.decision.types.Encounter`` (COLREGS Rules 13-15)."""

    NO_RISK = "no_risk"
    HEAD_ON = "head_on"
    CROSSING_GIVE_WAY = "crossing_give_way"
    CROSSING_STAND_ON = "crossing_stand_on"
    OVERTAKING = "overtaking"
    BEING_OVERTAKEN = "being_overtaken"
    NOT_UNDER_WAY = "not_under_way"


class RoleName(str, enum.Enum):
    """Mirror of ``service.decision.types.Role`` (COLREGS Rules 16-17)."""

    NONE = "none"
    GIVE_WAY = "give_way"
    STAND_ON = "stand_on"
    IN_EXTREMIS = "in_extremis"


class SideName(str, enum.Enum):
    """Mirror of ``service.decision.types.Side``."""

    ANY = "any"
    PORT = "port"
    STARBOARD = "starboard"


class ActionName(str, enum.Enum):
    """Mirror of ``service.decision.types.Action``."""

    KEEP = "keep"
    STAND_ON = "stand_on"
    AVOID = "avoid"
    EMERGENCY = "emergency"


class TrackSource(str, enum.Enum):
    """Where a track's latest kinematics came from."""

    AIS_VESSEL = "ais_vessel"  # MAVLink AIS_VESSEL (id 301) from the autopilot
    NMEA = "nmea"              # NMEA 0183 !AIVDM over UDP
    ZENOH = "zenoh"            # external fused track (ExternalTrackMsg)


class TrackShape(str, enum.Enum):
    CIRCLE = "circle"    # unknown or compact hull: circle of the safety radius
    ELLIPSE = "ellipse"  # long, narrow hull: ellipse from length_m/beam_m


KNOWN_SERVICE_STATES = ("standby", "transit", "engaging", "avoid", "resuming", "override")
"""States of ``service.guidance.State`` at the time of writing (documentation only: ``state``
fields accept any identifier so a new state never breaks publishing)."""

_STATE_PATTERN = r"^[A-Za-z][A-Za-z0-9_]{0,31}$"

# --------------------------------------------------------------------------------------
# Shared field types
# --------------------------------------------------------------------------------------

CourseDeg = Annotated[float, Field(ge=0.0, lt=360.0, description="compass degrees, clockwise from north, [0, 360)")]
SignedDeg = Annotated[float, Field(ge=-180.0, le=180.0, description="signed degrees, + = clockwise (to starboard)")]
LatDeg = Annotated[float, Field(ge=-90.0, le=90.0, description="WGS-84 latitude, degrees")]
LonDeg = Annotated[float, Field(ge=-180.0, le=180.0, description="WGS-84 longitude, degrees")]
NonNegFloat = Annotated[float, Field(ge=0.0)]
TrackId = Annotated[str, StringConstraints(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.:\-]+$")]
VesselName = Annotated[str, StringConstraints(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_\-]+$")]
Mmsi = Annotated[int, Field(ge=0, le=999_999_999, description="Maritime Mobile Service Identity")]


class _Out(BaseModel):
    """Base of the output messages: frozen, unknown fields forbidden, no NaN/inf."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False,
                              use_enum_values=True)

    def to_json_bytes(self) -> bytes:
        """Compact UTF-8 JSON, ready for ``session.put``."""
        return self.model_dump_json(exclude_none=False).encode("utf-8")


class _In(BaseModel):
    """Base of the input messages: strict (no type coercion), frozen, unknown fields forbidden."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False, strict=True)
