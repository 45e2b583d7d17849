"""The link-side sections of the service configuration (``service.config`` re-exports them): the
vessel, the MAVLink link and its signing, AIS input, Zenoh and its TLS / authentication.  The
sections' shared base and :class:`ConfigError` live here too; the root model, loading and dumping
are in ``service.config``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from protocols.schemas import MAX_EXTERNAL_PAYLOAD_BYTES, MAX_EXTERNAL_TRACKS
from protocols.zenoh_cfg import key_expr, validate_endpoint, validate_vessel


#: rate (Hz) -> MAV_CMD_SET_MESSAGE_INTERVAL: > 0 request that rate, 0 = leave the autopilot's default,
#: STREAM_OFF (-1) = stop it (MAVLink's interval -1).  The streams an autopilot sends by default that
#: the service never reads (SYS_STATUS, GPS_RAW_INT, LOCAL_POSITION_NED, POSITION_TARGET_GLOBAL_INT:
#: ArduPilot's EXT_STAT / POSITION groups) are stopped on our link: a quarter of its frames, parsed
#: for nothing (docs/campaign.md "Speed").  Only our link's schedule changes (ArduPilot keeps one per
#: channel), so a GCS on another link still gets them.
STREAM_OFF = -1.0
DEFAULT_STREAM_RATES_HZ: dict[str, float] = {
    "GLOBAL_POSITION_INT": 10.0, "ATTITUDE": 10.0, "VFR_HUD": 4.0, "SYSTEM_TIME": 2.0,
    "HEARTBEAT": 1.0, "AIS_VESSEL": 1.0, "HOME_POSITION": 0.2, "NAV_CONTROLLER_OUTPUT": 1.0,
    "MISSION_CURRENT": 1.0,
    "SYS_STATUS": STREAM_OFF, "GPS_RAW_INT": STREAM_OFF, "LOCAL_POSITION_NED": STREAM_OFF,
    "POSITION_TARGET_GLOBAL_INT": STREAM_OFF,
}


class ConfigError(ValueError):
    """The configuration is invalid; the message names the field(s)."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_default=True)


class VesselConfig(_Section):
    name: str = Field("usv1", description="vessel name, used in Zenoh keys")
    mmsi: int | None = Field(None, ge=0, le=999_999_999, description="own MMSI: AIS reports of it are ignored")
    # the own hull: the decision keeps decision.safety_radius_m from the circle around its length x beam
    # plan (ColavConfig.decision_settings); the GNSS / AIS position is taken as the hull's centre
    length_m: float = Field(8.0, ge=0, description="own hull length overall (0 with beam 0: a point, the paper's USV)")
    beam_m: float = Field(3.0, ge=0, description="own hull beam")

    @property
    def hull_radius_m(self) -> float:
        """The radius of the circle around the own hull's length x beam plan (its half-diagonal)."""
        return 0.5 * math.hypot(self.length_m, self.beam_m)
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
    timestamp_file: str = Field("", description="with a key: a file (writable by the service) that keeps our "
                                "outgoing signing timestamp across restarts, as ArduPilot keeps its own; "
                                "empty = the clock alone (docs/signing.md)")

    @field_validator("key_file")
    @classmethod
    def _key_loads(cls, v: str) -> str:
        if v:
            from protocols.mavlink.signing import load_key_file

            load_key_file(v)  # ValueError names the problem
        return v

    @model_validator(mode="after")
    def _timestamp_needs_key(self) -> "SigningConfig":
        if self.timestamp_file and not self.key_file:
            raise ValueError("timestamp_file is for signing: set key_file too")
        return self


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
                    "the defaults; 0 = do not request, -1 = stop the stream")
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
            if not ((rate >= 0 or rate == STREAM_OFF) and math.isfinite(rate)):
                raise ValueError(f"rate of {name} must be >= 0 Hz (0 = leave as is) or -1 (stop it)")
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
