"""Data of the track table (:mod:`service.tracks`): constants and defaults, the counters, the
per-source kinematic report (``_Kin``), the per-vessel entry (``_Entry``), the published
:class:`TrackView`, the rate limiter and small helpers.  Pure, no clock."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from service.decision.types import Target
from service.ratelimit import TokenBucket

TWO_PI = 2.0 * math.pi

SOURCES = ("ais_vessel", "nmea", "zenoh")

DEFAULT_STALE_AFTER_S: Mapping[str, float] = {"ais_vessel": 60.0, "nmea": 60.0, "zenoh": 10.0}
"""Class A reports every 2-10 s underway (3 min at anchor), class B every 30 s (ITU-R M.1371):
60 s tolerates several lost AIS reports; fused tracks are expected at >= 1 Hz."""

DEFAULT_NEW_TRACKS_PER_S: Mapping[str, float] = {"ais_vessel": 50.0, "nmea": 200.0, "zenoh": 50.0}
"""New identities admitted per second and source (a national feed brings ~70 new MMSIs/s at start,
most of them out of range; a flood of invented identities is cut here)."""

DEFAULT_MIN_REPORT_INTERVAL_S: Mapping[str, float] = {"ais_vessel": 0.5, "nmea": 0.5, "zenoh": 0.1}
"""AIS reports at most every 2 s (ITU-R M.1371 Table 1); two receivers may relay one twice."""

KNOTS_50_MPS = 50.0 * 1852.0 / 3600.0
KNOT_MPS = 1852.0 / 3600.0

LOST_CLASS_B_S = 180.0
"""IEC 62388 "lost target" time of a class B vessel above 2 kn (it reports every 30 s)."""
LOST_STATIONARY_S = 1080.0
"""IEC 62388 "lost target" time of a class A vessel at anchor / moored at <= 3 kn and of a class B
vessel at <= 2 kn (both report every 3 min, ITU-R M.1371 Table 1)."""
SLOW_INTERVAL_S = 180.0
CLASS_B_INTERVAL_S = 30.0


def ais_timing(ais_class: str | None, stationary: bool, sog_mps: float | None) -> tuple[float, float]:
    """(lost-target time, nominal reporting interval) of an AIS report (ITU-R M.1371 Table 1, IEC
    62388); (0, 0) for a class A vessel under way or when the class is not known (the configured
    ages apply)."""
    if stationary:
        return LOST_STATIONARY_S, SLOW_INTERVAL_S
    if ais_class == "B" and sog_mps is not None:
        if sog_mps <= 2.0 * KNOT_MPS:
            return LOST_STATIONARY_S, SLOW_INTERVAL_S
        return LOST_CLASS_B_S, CLASS_B_INTERVAL_S
    return 0.0, 0.0

# AIS navigational status (ITU-R M.1371 Table 45)
NAV_AT_ANCHOR, NAV_MOORED, NAV_AGROUND = 1, 5, 6
_STATIONARY_STATUS = frozenset({NAV_AT_ANCHOR, NAV_MOORED, NAV_AGROUND})
STATUS_DRIFT_M = 50.0
"""A vessel reporting a stationary status that moves more than this beyond its swing circle from
where it first said so is taken as moving (the status was not updated)."""

# MAVLink AIS_FLAGS (common.xml)
_F_VALID_COG = 2
_F_VALID_VELOCITY = 4
_F_HIGH_VELOCITY = 8
_F_VALID_DIMENSIONS = 64
_F_VALID_CALLSIGN = 2048
_F_VALID_NAME = 4096

STAT_KEYS = (
    "positions", "statics", "external", "ais_vessel",
    "own_ship_ignored", "position_not_available", "invalid", "stale_report", "evicted", "pruned",
    "no_frame",
    # provenance, capacity and plausibility (issue 10)
    "own_ship_learned", "own_ship_mismatch", "own_ship_unverified", "own_mmsi_elsewhere",
    "disagreements", "future_stamp", "implausible_speed", "out_of_range", "table_full",
    "rate_limited", "new_rate_limited", "status_stationary", "status_contradicted",
    "uncertain_motion", "lost", "lost_released", "lost_expired", "duplicate",
    "evicted_dead", "evicted_far", "motion_from_positions", "motion_implausible", "manoeuvring",
)

REJECT_KEYS = ("position_not_available", "invalid", "stale_report", "own_ship_mismatch",
               "own_ship_unverified", "future_stamp", "implausible_speed", "out_of_range",
               "table_full", "rate_limited", "new_rate_limited")
"""The counters of reports the table refused (each one a reason)."""

_STATIC_FIELDS = ("name", "callsign", "ship_type", "ais_class", "to_bow_m", "to_stern_m", "to_port_m",
                  "to_starboard_m", "ext_length_m", "ext_beam_m")


@dataclass(slots=True)
class _Kin:
    source: str
    report_s: float
    lat_deg: float | None
    lon_deg: float | None
    north_m: float | None           # set for NED-given external tracks
    east_m: float | None
    course_rad: float
    speed_mps: float
    heading_rad: float | None
    antenna_ref: bool               # position is the AIS antenna (offset to centre applies)
    course_known: bool = True       # False: no usable course (uncertain motion)
    cache: tuple | None = None      # (frame, dims, north0_m, east0_m): hull centre in NED
    extra_m: float = 0.0            # fixed growth of the safety region (anchor swing circle)
    uncertain: bool = False         # motion unknown: uncertainty grows from the report time
    raw: tuple | None = None        # the AIS fields as received (duplicate detection)
    stale_s: float | None = None    # not used beyond this age (None: the source's stale_after_s)
    grace_s: float | None = None    # uncertainty grows beyond this age (None: uncertainty_grace_s)
    growth_mps: float = 0.0         # the region grows at least this fast (motion unknown: how far it may go)
    history: tuple = ()             # earlier (report_s, course_rad, speed_mps) of this source (manoeuvre evidence)
    manoeuvre_mps: float = 0.0      # manoeuvring: the region grows this fast from the report time (no grace)


@dataclass(slots=True)
class _Entry:
    target_id: str
    mmsi: int | None
    kin: dict[str, _Kin] = field(default_factory=dict)
    name: str | None = None
    callsign: str | None = None
    ship_type: int | None = None
    ais_class: str | None = None
    to_bow_m: float | None = None
    to_stern_m: float | None = None
    to_port_m: float | None = None
    to_starboard_m: float | None = None
    ext_length_m: float | None = None
    ext_beam_m: float | None = None
    static_s: float = -math.inf
    touched_s: float = -math.inf
    range_m: float = 0.0            # from the own ship at the last accepted report (eviction order)
    anchor: tuple[float, float] | None = None    # NED where it reported itself stationary
    lost_since_s: float | None = None            # a threat whose reports went stale
    disagree: set = field(default_factory=set)   # sources kept apart (counted once per episode)


@dataclass(slots=True, eq=True)
class TrackView:
    """One track as seen at ``now_s`` (dead-reckoned), for publishing and logs.  Read-only by
    convention (not ``frozen``: a frozen dataclass's ``__init__`` costs ~2x, and one view per
    track per cycle is on the per-cycle path)."""

    target_id: str
    source: str
    mmsi: int | None
    name: str | None
    callsign: str | None
    ship_type: int | None
    lat_deg: float | None
    lon_deg: float | None
    north_m: float
    east_m: float
    course_rad: float
    speed_mps: float
    length_m: float          # as known (0 = unknown), whatever the shape
    beam_m: float
    shape: str               # "circle" | "ellipse"
    age_s: float
    uncertainty_m: float = 0.0   # the safety region grows by this on every side (age, swing circle)
    lost: bool = False           # a threat whose reports stopped: held, dead-reckoned
    sources: tuple[str, ...] = ()  # every live source of this vessel (provenance)
    report_s: float | None = None  # autopilot time of the report the view is dead-reckoned from

    def to_target(self) -> Target:
        u2 = 2.0 * self.uncertainty_m
        if self.shape == "ellipse":
            return Target(self.target_id, self.north_m, self.east_m, self.course_rad,
                          self.speed_mps, self.length_m + u2, self.beam_m + u2, None, self.report_s)
        if u2 > 0.0:   # a circle grown by the uncertainty: equal length and beam (geometry.ellipse_semi_axes)
            return Target(self.target_id, self.north_m, self.east_m, self.course_rad, self.speed_mps, u2, u2, None,
                          self.report_s)
        return Target(self.target_id, self.north_m, self.east_m, self.course_rad, self.speed_mps, 0.0, 0.0, None,
                      self.report_s)


_Bucket = TokenBucket   # (service.ratelimit)


def _check_sources(m: Mapping[str, Any], what: str) -> None:
    unknown = set(m) - set(SOURCES)
    if unknown:
        raise ValueError(f"unknown track sources in {what}: {sorted(unknown)}")


def _fill_velocity(sog: float | None, cog: float | None, hdg: float | None) -> tuple[float, float, bool]:
    """(speed, course, course_known) with not-available values: no SOG -> 0; no COG -> the
    heading; neither -> course unknown (never an older report's value; see the module doc)."""
    speed = sog if sog is not None else 0.0
    known = True
    if cog is not None:
        course = cog
    elif hdg is not None:
        course = hdg
    else:
        course, speed, known = 0.0, 0.0, False
    return max(0.0, float(speed)), float(course) % TWO_PI, known


def _deg360(rad: float) -> float:
    d = math.degrees(rad) % 360.0
    return 0.0 if d >= 360.0 else d


def _text(value: Any) -> str | None:
    if value is None:
        return None
    if isinstance(value, (bytes, bytearray)):
        value = bytes(value).split(b"\0", 1)[0].decode("ascii", "replace")
    s = str(value).split("\0", 1)[0].replace("@", " ").strip()
    return s or None
