"""The INPUT message on Zenoh, ``usv/<v>/colav/tracks_in`` (:class:`ExternalTrackMsg`), and its
never-raising parser :func:`parse_external_tracks` (``protocols.schemas`` re-exports both; the
conventions are in its docstring)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Annotated, Literal, Union

from pydantic import ConfigDict, Field, RootModel, TypeAdapter, ValidationError, model_validator

from .schema_types import SCHEMA_VERSION, CourseDeg, LatDeg, LonDeg, Mmsi, TrackId, _In

# --------------------------------------------------------------------------------------
# ExternalTrackMsg (input)
# --------------------------------------------------------------------------------------


class ExternalTrack(_In):
    """One external (fused radar / camera) track.

    Position: exactly one of (``lat_deg``, ``lon_deg``) or (``north_m``, ``east_m``) — the
    latter in the service's local NED frame (its origin is published in TrackTableMsg).
    Velocity: exactly one of (``course_deg``, ``speed_mps``) or (``vn_mps``, ``ve_mps``).
    ``stamp_unix_s``: UTC time of the measurement, seconds since 1970 (the service turns it
    into an age and dead-reckons from it).
    """

    schema_version: Literal[1] = SCHEMA_VERSION
    id: TrackId
    stamp_unix_s: float = Field(gt=0.0, description="measurement time, UNIX seconds (UTC)")
    lat_deg: LatDeg | None = None
    lon_deg: LonDeg | None = None
    north_m: Annotated[float, Field(ge=-1e6, le=1e6)] | None = None
    east_m: Annotated[float, Field(ge=-1e6, le=1e6)] | None = None
    course_deg: CourseDeg | None = None
    speed_mps: Annotated[float, Field(ge=0.0, le=100.0)] | None = None
    vn_mps: Annotated[float, Field(ge=-100.0, le=100.0)] | None = None
    ve_mps: Annotated[float, Field(ge=-100.0, le=100.0)] | None = None
    length_m: Annotated[float, Field(ge=0.0, le=600.0)] | None = None
    beam_m: Annotated[float, Field(ge=0.0, le=100.0)] | None = None
    mmsi: Mmsi | None = Field(default=None, description="if known: merged with the AIS track of that MMSI")
    source: str | None = Field(default=None, max_length=32, description="free label, e.g. radar, camera")

    model_config = ConfigDict(json_schema_extra={
        "dependentRequired": {
            "lat_deg": ["lon_deg"], "lon_deg": ["lat_deg"], "north_m": ["east_m"], "east_m": ["north_m"],
            "course_deg": ["speed_mps"], "speed_mps": ["course_deg"], "vn_mps": ["ve_mps"], "ve_mps": ["vn_mps"],
        },
        "allOf": [
            {"oneOf": [{"required": ["lat_deg"]}, {"required": ["north_m"]}]},
            {"oneOf": [{"required": ["course_deg"]}, {"required": ["vn_mps"]}]},
        ],
    })

    @model_validator(mode="after")
    def _one_position_one_velocity(self) -> "ExternalTrack":
        geo = (self.lat_deg is not None, self.lon_deg is not None)
        ned = (self.north_m is not None, self.east_m is not None)
        if geo[0] != geo[1]:
            raise ValueError("lat_deg and lon_deg must be given together")
        if ned[0] != ned[1]:
            raise ValueError("north_m and east_m must be given together")
        if all(geo) == all(ned):
            raise ValueError("give exactly one position: (lat_deg, lon_deg) or (north_m, east_m)")
        cs = (self.course_deg is not None, self.speed_mps is not None)
        vv = (self.vn_mps is not None, self.ve_mps is not None)
        if cs[0] != cs[1]:
            raise ValueError("course_deg and speed_mps must be given together")
        if vv[0] != vv[1]:
            raise ValueError("vn_mps and ve_mps must be given together")
        if all(cs) == all(vv):
            raise ValueError("give exactly one velocity: (course_deg, speed_mps) or (vn_mps, ve_mps)")
        return self

    def velocity_ne_mps(self) -> tuple[float, float]:
        """(v_north, v_east) in m/s, whichever form was sent."""
        if self.vn_mps is not None and self.ve_mps is not None:
            return float(self.vn_mps), float(self.ve_mps)
        c = math.radians(float(self.course_deg))  # type: ignore[arg-type]
        s = float(self.speed_mps)  # type: ignore[arg-type]
        return s * math.cos(c), s * math.sin(c)

    def course_speed(self) -> tuple[float, float]:
        """(course_rad compass in [0, 2pi), speed_mps), whichever form was sent."""
        if self.course_deg is not None and self.speed_mps is not None:
            return math.radians(float(self.course_deg)) % (2 * math.pi), float(self.speed_mps)
        vn, ve = self.velocity_ne_mps()
        return math.atan2(ve, vn) % (2 * math.pi), math.hypot(vn, ve)


class ExternalTrackBatch(_In):
    """Several external tracks in one message."""

    schema_version: Literal[1] = SCHEMA_VERSION
    tracks: list[ExternalTrack] = Field(min_length=1, max_length=256)   # MAX_EXTERNAL_TRACKS


class ExternalTrackMsg(RootModel[Union[ExternalTrackBatch, ExternalTrack, list[ExternalTrack]]]):
    """INPUT on ``usv/<vessel>/colav/tracks_in``: one track object, a JSON array of track
    objects, or ``{"schema_version": 1, "tracks": [...]}``."""

    model_config = ConfigDict(frozen=True)

    def tracks(self) -> list[ExternalTrack]:
        r = self.root
        if isinstance(r, ExternalTrackBatch):
            return list(r.tracks)
        if isinstance(r, ExternalTrack):
            return [r]
        return list(r)


MAX_EXTERNAL_PAYLOAD_BYTES = 256 * 1024
"""Hard limit of one ``tracks_in`` payload (``zenoh.tracks_in_max_bytes`` may set a lower one)."""

MAX_EXTERNAL_TRACKS = 256
"""Hard limit of tracks in one ``tracks_in`` message (the schema's; ``zenoh.tracks_in_max_tracks``)."""

PARSE_REASONS = ("too_large", "not_utf8", "invalid_json", "empty", "too_many_tracks", "invalid_schema",
                 "internal_error")
"""The rejection reasons of :func:`parse_external_tracks`."""


@dataclass(frozen=True, slots=True)
class ParseResult:
    """Outcome of :func:`parse_external_tracks`: ``tracks`` or a rejection ``reason``."""

    tracks: tuple[ExternalTrack, ...]
    reason: str | None = None   # short code for counters: one of PARSE_REASONS
    detail: str = ""            # human-readable (first validation error), for logs

    @property
    def ok(self) -> bool:
        return self.reason is None


def parse_external_tracks(payload: bytes | bytearray | memoryview | str, *,
                          max_bytes: int = MAX_EXTERNAL_PAYLOAD_BYTES,
                          max_tracks: int = MAX_EXTERNAL_TRACKS) -> ParseResult:
    """Validate an ExternalTrackMsg payload.  Never raises (bad input is the outside world).

    ``max_bytes`` (at most :data:`MAX_EXTERNAL_PAYLOAD_BYTES`) bounds the payload before it is
    decoded (``too_large``); ``max_tracks`` (at most :data:`MAX_EXTERNAL_TRACKS`, the schema's
    limit) bounds the tracks of one message, checked before the tracks are validated
    (``too_many_tracks``)."""
    try:
        max_bytes = min(int(max_bytes), MAX_EXTERNAL_PAYLOAD_BYTES)
        max_tracks = min(int(max_tracks), MAX_EXTERNAL_TRACKS)
        if isinstance(payload, str):
            text = payload
            if len(text) > max_bytes:
                return ParseResult((), "too_large", f"{len(text)} chars")
        else:
            raw = bytes(payload)
            if len(raw) > max_bytes:
                return ParseResult((), "too_large", f"{len(raw)} bytes")
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                return ParseResult((), "not_utf8", str(exc))
        try:
            obj = json.loads(text)
        except (ValueError, RecursionError) as exc:
            return ParseResult((), "invalid_json", str(exc)[:200])
        if isinstance(obj, list) and not obj:
            return ParseResult((), "empty", "empty list")
        items = obj if isinstance(obj, list) else (obj.get("tracks") if isinstance(obj, dict) else None)
        if isinstance(items, list) and len(items) > max_tracks:
            return ParseResult((), "too_many_tracks", f"{len(items)} tracks, at most {max_tracks}")
        try:
            if isinstance(obj, dict) and "tracks" in obj:
                tracks = tuple(ExternalTrackBatch.model_validate(obj).tracks)
            elif isinstance(obj, dict):
                tracks = (ExternalTrack.model_validate(obj),)
            elif isinstance(obj, list):
                tracks = tuple(_TRACK_LIST.validate_python(obj))
            else:
                return ParseResult((), "invalid_schema", f"expected an object or an array, got {type(obj).__name__}")
        except ValidationError as exc:
            return ParseResult((), "invalid_schema", _first_error(exc))
        return ParseResult(tracks)
    except Exception as exc:  # noqa: BLE001 - never crash on outside input
        return ParseResult((), "internal_error", repr(exc)[:200])


_TRACK_LIST: TypeAdapter[list[ExternalTrack]] = TypeAdapter(list[ExternalTrack])


def _first_error(exc: ValidationError) -> str:
    e = exc.errors(include_url=False)[0]
    loc = ".".join(str(p) for p in e["loc"]) or "<root>"
    return f"{loc}: {e['msg']}"[:300]
