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

import math
import os
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic_settings import BaseSettings, PydanticBaseSettingsSource, SettingsConfigDict
from pydantic_settings import TomlConfigSettingsSource

from protocols.ardupilot import ROVER_MODE_NAMES, ROVER_MODES
from protocols.schemas import MAX_EXTERNAL_PAYLOAD_BYTES, MAX_EXTERNAL_TRACKS
from protocols.zenoh_cfg import key_expr, key_prefix, validate_endpoint, validate_vessel
from service.decision.types import DecisionSettings

ENV_PREFIX = "USV_COLAV__"
ENV_CONFIG_FILE = "USV_COLAV_CONFIG"   # path of the TOML file when --config is not given



DEFAULT_STREAM_RATES_HZ: dict[str, float] = {
    "GLOBAL_POSITION_INT": 10.0, "ATTITUDE": 10.0, "VFR_HUD": 4.0, "SYSTEM_TIME": 2.0,
    "HEARTBEAT": 1.0, "AIS_VESSEL": 1.0, "HOME_POSITION": 0.2, "NAV_CONTROLLER_OUTPUT": 1.0,
    "MISSION_CURRENT": 1.0,
}


class ConfigError(ValueError):
    """The configuration is invalid; the message names the field(s)."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_default=True)


class VesselConfig(_Section):
    name: str = Field("usv1", description="vessel name, used in Zenoh keys")
    mmsi: int | None = Field(None, ge=0, le=999_999_999, description="own MMSI: AIS reports of it are ignored")
    length_m: float = Field(8.0, gt=0)
    beam_m: float = Field(3.0, gt=0)
    origin_lat_deg: float | None = Field(None, gt=-90, lt=90, description="local NED origin; default: home / first fix")
    origin_lon_deg: float | None = Field(None, ge=-180, le=180)
    # own-ship plausibility gate (service.ownship): a fix the hull cannot have made is rejected
    max_speed_mps: float = Field(20.0, gt=0, description="own-ship fixes faster than this are rejected")
    max_accel_mps2: float = Field(2.0, gt=0, description="hull acceleration limit of the innovation gate")
    fix_noise_m: float = Field(15.0, gt=0, description="GNSS noise and latency allowance of the innovation gate")

    @field_validator("name")
    @classmethod
    def _name_is_key_safe(cls, v: str) -> str:
        return validate_vessel(v)       # it is a Zenoh key chunk (protocols.zenoh_cfg)

    @model_validator(mode="after")
    def _origin_pair(self) -> "VesselConfig":
        if (self.origin_lat_deg is None) != (self.origin_lon_deg is None):
            raise ValueError("origin_lat_deg and origin_lon_deg must be given together")
        return self


class SigningConfig(_Section):
    key_file: str = Field("", description="MAVLink 2 signing: a file holding the passphrase (key = SHA-256, "
                          "as MAVProxy 'signing setup'); empty = no signing (docs/signing.md)")
    link_id: int = Field(0, ge=0, le=255, description="link id in the signatures we send")
    allow_unsigned: bool = Field(False, description="with a key: still accept unsigned / badly signed input "
                                 "(counted; for a migration only)")

    @field_validator("key_file")
    @classmethod
    def _key_loads(cls, v: str) -> str:
        if v:
            from protocols.mavlink.signing import load_key_file

            load_key_file(v)  # ValueError names the problem
        return v


class MavlinkConfig(_Section):
    url: str = Field("tcp:127.0.0.1:5760", description="pymavlink-style connection string")
    system_id: int = Field(1, ge=1, le=255, description="our sysid (same as the autopilot's on a companion)")
    component_id: int = Field(191, ge=0, le=255, description="191 = MAV_COMP_ID_ONBOARD_COMPUTER")
    target_system: int = Field(0, ge=0, le=255, description="0 = learn from the autopilot's heartbeat")
    target_component: int = Field(0, ge=0, le=255, description="0 = learn from the autopilot's heartbeat")
    heartbeat_period_s: float = Field(1.0, gt=0)
    heartbeat_timeout_s: float = Field(3.0, gt=0, description="autopilot lost after this (wall time)")
    reopen_after_s: float = Field(15.0, gt=0, description="reopen the link after this long without a heartbeat")
    command_timeout_s: float = Field(1.0, gt=0, description="wait for COMMAND_ACK (wall time)")
    command_retries: int = Field(3, ge=0)
    setpoint_rate_hz: float = Field(4.0, ge=2.0, le=50.0, description="velocity setpoints while avoiding")
    stream_rates_hz: dict[str, float] = Field(
        default_factory=lambda: dict(DEFAULT_STREAM_RATES_HZ),
        description="MAV_CMD_SET_MESSAGE_INTERVAL requests sent on every (re)connect; merged over "
                    "the defaults; 0 = do not request")
    request_wp_speed: bool = Field(True, description="read WP_SPEED (guided speed clamp)")
    signing: SigningConfig = Field(default_factory=SigningConfig)

    @field_validator("url")
    @classmethod
    def _url_parses(cls, v: str) -> str:
        from protocols.mavlink.endpoints import parse_url

        parse_url(v)  # ValueError names the problem
        return v

    @field_validator("stream_rates_hz", mode="before")
    @classmethod
    def _merge_defaults(cls, v: Any) -> Any:
        if isinstance(v, dict):
            merged = dict(DEFAULT_STREAM_RATES_HZ)
            merged.update({str(k).upper(): r for k, r in v.items()})
            return merged
        return v

    @field_validator("stream_rates_hz")
    @classmethod
    def _known_messages(cls, v: dict[str, float]) -> dict[str, float]:
        from protocols.mavlink import mav

        for name, rate in v.items():
            if not hasattr(mav, f"MAVLINK_MSG_ID_{name.upper()}"):
                raise ValueError(f"unknown MAVLink message {name!r}")
            if not (rate >= 0 and math.isfinite(rate)):
                raise ValueError(f"rate of {name} must be >= 0 Hz (0 = leave as is)")
        return {k.upper(): float(r) for k, r in v.items()}


class AisConfig(_Section):
    nmea_udp: str | None = Field("127.0.0.1:10110", description="HOST:PORT to listen for !AIVDM; empty = off")
    mavlink_ais: bool = Field(True, description="use the autopilot's AIS_VESSEL messages")

    @field_validator("nmea_udp")
    @classmethod
    def _host_port(cls, v: str | None) -> str | None:
        if v is None or v.strip() == "":
            return None
        host, sep, port = v.rpartition(":")
        if not sep or not host or not port.isdigit() or not (0 <= int(port) <= 65535):
            raise ValueError("must be HOST:PORT, e.g. 127.0.0.1:10110")
        return v

    @property
    def nmea_host_port(self) -> tuple[str, int] | None:
        if not self.nmea_udp:
            return None
        host, _, port = self.nmea_udp.rpartition(":")
        return host.strip("[]"), int(port)


class ZenohTlsConfig(_Section):
    """Zenoh's TLS transport (``transport/link/tls``; docs/zenoh.md): PEM file paths."""

    root_ca_certificate: str | None = Field(None, description="CA that signed the other side's certificate "
                                            "(needed to connect to a tls/ endpoint; with enable_mtls, to "
                                            "verify peers that connect here)")
    listen_certificate: str | None = Field(None, description="this service's certificate for tls/ listen endpoints")
    listen_private_key: str | None = Field(None, description="its private key")
    connect_certificate: str | None = Field(None, description="mTLS: the certificate this service presents "
                                            "when it connects")
    connect_private_key: str | None = Field(None, description="mTLS: its private key")
    enable_mtls: bool = Field(False, description="mutual TLS: peers must present a certificate signed by "
                              "root_ca_certificate")
    verify_name_on_connect: bool = Field(True, description="check the listener's certificate name against "
                                         "the endpoint's host")


class ZenohAuthConfig(_Section):
    """Zenoh's user/password authentication (``transport/auth/usrpwd``; docs/zenoh.md)."""

    user: str | None = Field(None, description="the user this service presents when it connects")
    password_file: str | None = Field(None, description="file holding that user's password (one line)")
    password: str | None = Field(None, description="the password itself (prefer password_file or the "
                                 "USV_COLAV__ZENOH__AUTH__PASSWORD environment variable)")
    dictionary_file: str | None = Field(None, description="user:password lines accepted from peers that "
                                        "connect to this service's listen endpoints")

    @model_validator(mode="after")
    def _pairs(self) -> "ZenohAuthConfig":
        if self.password is not None and self.password_file is not None:
            raise ValueError("give password or password_file, not both")
        if (self.user is None) != (self.password is None and self.password_file is None):
            raise ValueError("user and password (or password_file) go together")
        return self


class ZenohConfig(_Section):
    enabled: bool = True
    mode: Literal["peer", "client"] = "peer"
    connect: list[str] = Field(default_factory=list, description="endpoints, e.g. tcp/127.0.0.1:7447")
    listen: list[str] = Field(default_factory=lambda: ["tcp/127.0.0.1:7447"],
                              description="a subscriber on this computer connects here; [] and no connect warns")
    multicast_scouting: bool = Field(False, description="off by default: explicit endpoints only")
    gossip_scouting: bool = False
    prefix: str = Field("usv/{vessel}/colav", description="key prefix; {vessel} = vessel.name")
    tracks_in: str = Field("{prefix}/tracks_in", description="external tracks subscription key")
    tracks_rate_hz: float = Field(1.0, gt=0)
    status_rate_hz: float = Field(1.0, gt=0)
    queue_size: int = Field(256, ge=1, description="publisher queue; oldest dropped when full")
    # tracks_in limits (issue 10): checked on Zenoh's thread before a payload is parsed
    tracks_in_rate_hz: float = Field(20.0, gt=0, description="tracks_in payloads accepted per second "
                                     "(token bucket); beyond, rejected as rate_limited")
    tracks_in_burst: int = Field(20, ge=1, description="token bucket size: payloads accepted back to back")
    tracks_in_max_bytes: int = Field(64 * 1024, ge=256, le=MAX_EXTERNAL_PAYLOAD_BYTES,
                                     description="larger tracks_in payloads are rejected as too_large "
                                                 "(unparsed)")
    tracks_in_max_tracks: int = Field(256, ge=1, le=MAX_EXTERNAL_TRACKS,
                                      description="more tracks in one payload are rejected as too_many_tracks")
    reject_log_interval_s: float = Field(10.0, gt=0, description="rejected tracks_in payloads are logged as "
                                         "one summary line per interval (event=tracks_in_rejected)")
    tls: ZenohTlsConfig = Field(default_factory=ZenohTlsConfig)
    auth: ZenohAuthConfig = Field(default_factory=ZenohAuthConfig)

    @field_validator("connect", "listen")
    @classmethod
    def _endpoints(cls, v: list[str]) -> list[str]:
        return [validate_endpoint(e) for e in v]     # the checks the publisher applies

    @model_validator(mode="after")
    def _tls_endpoints(self) -> "ZenohConfig":
        t = self.tls
        if any(e.startswith("tls/") for e in self.listen) and not (t.listen_certificate and t.listen_private_key):
            raise ValueError("a tls/ listen endpoint needs tls.listen_certificate and tls.listen_private_key")
        if any(e.startswith("tls/") for e in self.connect) and not t.root_ca_certificate:
            raise ValueError("a tls/ connect endpoint needs tls.root_ca_certificate")
        if t.enable_mtls and not t.root_ca_certificate:
            raise ValueError("tls.enable_mtls needs tls.root_ca_certificate (to verify the peers)")
        if t.enable_mtls and self.connect and not (t.connect_certificate and t.connect_private_key):
            raise ValueError("tls.enable_mtls with connect endpoints needs tls.connect_certificate and "
                             "tls.connect_private_key")
        return self

    def session_config(self):
        """The ``zenoh.Config`` of this section (:func:`protocols.zenoh_cfg.make_config`, with the
        TLS and authentication settings).  Reads ``auth.password_file``; raises ValueError naming a
        certificate, key or password file that cannot be read."""
        from protocols.zenoh_cfg import make_config, security_extra

        t = self.tls.model_dump()
        for k, v in t.items():
            if isinstance(v, str) and not Path(v).is_file():
                raise ValueError(f"zenoh.tls.{k}: no such file {v!r}")
        a = self.auth
        password = a.password
        if a.password_file is not None:
            try:
                password = Path(a.password_file).read_text().strip()
            except OSError as exc:
                raise ValueError(f"zenoh.auth.password_file: cannot read {a.password_file!r}: {exc}") from None
        if a.dictionary_file is not None and not Path(a.dictionary_file).is_file():
            raise ValueError(f"zenoh.auth.dictionary_file: no such file {a.dictionary_file!r}")
        if not self.tls.enable_mtls:
            t.pop("enable_mtls")          # Zenoh's default (off); only written when asked
        extra = security_extra(t, a.user, password, a.dictionary_file)
        return make_config(mode=self.mode, listen=self.listen, connect=self.connect,
                           multicast_scouting=self.multicast_scouting, gossip=self.gossip_scouting,
                           extra=extra)

    def key(self, vessel: str, leaf: str) -> str:
        return key_expr(vessel, leaf, self.prefix)

    def tracks_in_key(self, vessel: str) -> str:
        return self.tracks_in.format(prefix=self.prefix.format(vessel=vessel), vessel=vessel)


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
    method: str = "ics"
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
    return_intercept_deg: float = Field(30.0, ge=0, le=90, description="when clear, steer back onto the leg at "
                                        "this angle before handing back (0 = hand back where the boat is)")
    return_capture_m: float = Field(15.0, gt=0, description="... and hand back within this cross-track error")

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
    min_speed_mps: float = Field(0.0, ge=0)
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
