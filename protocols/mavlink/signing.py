"""MAVLink 2 message signing on the dialect's codec (``MAVLink.signing``), as the spec and ArduPilot do it.

The signing block of a frame (https://mavlink.io/en/guide/message_signing.html) is 13 bytes: ``link_id``
(1), ``timestamp`` (6, little-endian, units of 10 us since 2015-01-01 00:00:00 UTC) and the first 48
bits of ``SHA-256(secret_key + header + payload + CRC + link_id + timestamp)``.  pymavlink's generated
``MAVLink`` class signs outgoing frames (``signing.secret_key``, ``link_id``, ``timestamp``,
``sign_outgoing``) and asks ``signing.allow_unsigned_callback(mav, msgId)`` about unsigned or badly
signed input.  :class:`Signer` sets that up and replaces the check of incoming signatures with the
C library's order (``mavlink_helpers.h``, ``mavlink_signature_check``): **the signature first**, and
only for a valid one the timestamp rules, and only then the stream table is updated.  pymavlink's own
``check_signature`` records a frame's timestamp *before* comparing the signature, so one forged frame
with a far-future timestamp would make every genuine frame of that stream a "replay" afterwards.

Timestamp rules (per stream = ``(link_id, sysid, compid)``): a known stream's timestamp must go up
(else ``replay``); a new stream's may be at most one minute behind our own timestamp (else ``stale``).
Our timestamp is ``max(clock, last sent + 1, newest valid received)``; the clock is the UTC wall clock
(the plant passes its simulated GPS time, as ArduPilot takes GPS time).  With a
:class:`TimestampFile` it also survives a restart (as ArduPilot's), so a slow or unset clock after a
restart does not make the autopilot drop our frames as replays.

Keys: 32 bytes.  :func:`load_key_file` reads a *passphrase* file and hashes it with SHA-256, exactly as
MAVProxy's ``signing setup PASSPHRASE`` / ``signing key PASSPHRASE`` (and Mission Planner's and
QGroundControl's passphrase fields) derive the key, so one passphrase provisions the autopilot (by
SETUP_SIGNING from the GCS) and this service.  docs/signing.md.

Rejected input is counted by reason in :class:`SigningStats` (``unsigned``, ``bad_signature``,
``replay``, ``stale``); RADIO / RADIO_STATUS are accepted unsigned as ArduPilot and MAVProxy do (a
SiK radio cannot sign its own status), and ``allow_unsigned`` accepts everything (counted), for a
migration.
"""

from __future__ import annotations

import functools
import hashlib
import hmac
import logging
import os
import stat
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from . import mav

log = logging.getLogger(__name__)

EPOCH_2015_UNIX_S = 1420070400          # 2015-01-01T00:00:00Z
UNITS_PER_S = 100_000                   # timestamp unit: 10 us
NEW_STREAM_WINDOW = 60 * UNITS_PER_S    # a new stream may be one minute behind us
MAX_STREAMS = 64                        # signed streams remembered (only valid signers create one)
ACCEPT_UNSIGNED_IDS = frozenset({mav.MAVLINK_MSG_ID_RADIO_STATUS, mav.MAVLINK_MSG_ID_RADIO})
REASONS = ("unsigned", "bad_signature", "replay", "stale")


def signing_timestamp(unix_s: float) -> int:
    """UTC seconds -> signing timestamp (10 us units since 2015-01-01; 0 before it)."""
    return max(0, int((float(unix_s) - EPOCH_2015_UNIX_S) * UNITS_PER_S))


def passphrase_to_key(passphrase: str) -> bytes:
    """MAVProxy's ``passphrase_to_key``: SHA-256 of the ASCII passphrase (32 bytes)."""
    if not passphrase:
        raise ValueError("empty signing passphrase")
    try:
        raw = passphrase.encode("ascii")
    except UnicodeEncodeError:
        raise ValueError("the signing passphrase must be ASCII (MAVProxy encodes it as ASCII)") from None
    return hashlib.sha256(raw).digest()


def load_key_file(path: str | os.PathLike) -> bytes:
    """The 32-byte key from a passphrase file: its first line, surrounding whitespace stripped (one
    passphrase without spaces, as ``signing setup PASSPHRASE`` takes it).  ValueError with the reason."""
    p = Path(path)
    try:
        text = p.read_text(encoding="ascii")
    except FileNotFoundError:
        raise ValueError(f"signing key file {str(p)!r} does not exist") from None
    except UnicodeDecodeError:
        raise ValueError(f"signing key file {str(p)!r} is not ASCII text (a passphrase file)") from None
    except OSError as exc:
        raise ValueError(f"signing key file {str(p)!r} cannot be read: {exc.strerror or exc}") from None
    lines = text.strip().splitlines()
    phrase = lines[0].strip() if lines else ""
    if not phrase:
        raise ValueError(f"signing key file {str(p)!r} is empty (it holds the passphrase)")
    if any(c.isspace() for c in phrase):
        raise ValueError(f"signing key file {str(p)!r}: the passphrase has spaces (MAVProxy takes one word)")
    try:
        mode = p.stat().st_mode
        if mode & (stat.S_IRWXG | stat.S_IRWXO):
            log.warning("event=signing_key_file_readable path=%s mode=%o hint='chmod 600'", p, mode & 0o777)
    except OSError:
        pass
    return passphrase_to_key(phrase)


@dataclass
class SigningStats:
    good: int = 0                  # frames with a valid signature
    accepted_unsigned: int = 0     # unsigned / badly signed but accepted (RADIO_STATUS, allow_unsigned)
    rejected: dict[str, int] = field(default_factory=dict)   # reason -> count (REASONS)
    sent: int = 0

    def reject(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())


SAVE_AHEAD = 30 * UNITS_PER_S
"""The timestamp file holds a bound this far ahead of the timestamp when it was written (ArduPilot
saves its timestamp every 30 s): no frame is sent at or beyond it without writing a new one first."""


class TimestampFile:
    """Our outgoing signing timestamp across restarts, as ArduPilot keeps its own.

    The file holds one integer, a *bound*: every timestamp sent so far is below it.  On start
    (:meth:`load`) the signer begins at ``max(clock, bound)``, so a service restarted with a clock
    that is behind (no real-time clock, no GPS/NTP yet) still signs above every frame it sent before
    - the autopilot remembers our stream and would otherwise drop our frames as replays, or as stale
    once it has forgotten it.  :meth:`reserve` writes ``timestamp + SAVE_AHEAD`` (atomically: a
    temporary file, then rename) when the timestamp reaches the bound, so about once per
    ``SAVE_AHEAD`` of signing time.  A file that cannot be read or written is logged once and
    counted; signing goes on."""

    def __init__(self, path: str | os.PathLike, ahead: int = SAVE_AHEAD) -> None:
        self.path = Path(path)
        self.ahead = int(ahead)
        self.bound = 0
        self.writes = 0
        self.errors = 0

    def load(self) -> int:
        """The bound stored by the last run (0 if none or unreadable)."""
        try:
            text = self.path.read_text(encoding="ascii").strip()
            value = int(text)
            if not 0 <= value < 2 ** 48:
                raise ValueError(f"{value} is not a 48-bit timestamp")
        except FileNotFoundError:
            return 0
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            self._error("read", exc)
            return 0
        self.bound = value
        return value

    def reserve(self, timestamp: int) -> None:
        """Called before a frame with ``timestamp`` goes out: move the bound on if it is reached."""
        if timestamp + 1 < self.bound:
            return
        bound = int(timestamp) + self.ahead
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            tmp.write_text(f"{bound}\n", encoding="ascii")
            os.replace(tmp, self.path)
        except OSError as exc:
            self._error("write", exc)
            self.bound = bound        # do not retry on every frame; the next bound retries
            return
        self.bound = bound
        self.writes += 1

    def _error(self, what: str, exc: BaseException) -> None:
        self.errors += 1
        if self.errors == 1:
            log.warning("event=signing_timestamp_file_%s_failed path=%s error=%r", what, self.path, exc)


class Signer:
    """One signing identity: key, link id, outgoing timestamp, the signed-stream table and counters.

    Attach it to every ``MAVLink`` parser/packer that belongs to one link (:meth:`attach`); they share
    the timestamp and the table.  Several signers (one per link, as ArduPilot's channels) may share a
    stream table (``streams=``)."""

    def __init__(self, key: bytes, *, link_id: int = 0, allow_unsigned: bool = False,
                 accept_ids: frozenset[int] = ACCEPT_UNSIGNED_IDS, clock: Callable[[], float] = time.time,
                 streams: dict | None = None, stats: SigningStats | None = None,
                 timestamp_file: TimestampFile | None = None) -> None:
        if not isinstance(key, (bytes, bytearray)) or len(key) != 32:
            raise ValueError("a MAVLink signing key is 32 bytes")
        if not 0 <= int(link_id) <= 255:
            raise ValueError("link_id must be 0..255")
        self.state = mav.MAVLinkSigning()
        self.state.secret_key = bytes(key)
        self.state.link_id = int(link_id)
        self.state.sign_outgoing = True
        self.state.allow_unsigned_callback = self._allow
        self.state.stream_timestamps = streams if streams is not None else {}
        self.allow_unsigned = bool(allow_unsigned)
        self.accept_ids = frozenset(accept_ids)
        self.clock = clock
        self.stats = stats if stats is not None else SigningStats()
        self.timestamp_file = timestamp_file
        floor = timestamp_file.load() if timestamp_file is not None else 0
        self.state.timestamp = max(signing_timestamp(clock()), floor)
        self._why: str | None = None          # the reason the last signature check failed

    @property
    def key(self) -> bytes:
        return self.state.secret_key

    @property
    def streams(self) -> dict:
        return self.state.stream_timestamps

    @property
    def timestamp(self) -> int:
        return self.state.timestamp

    def attach(self, m) -> None:
        """Make ``m`` (a dialect ``MAVLink``) sign with this identity and check signatures our way."""
        m.signing = self.state
        m.check_signature = functools.partial(self._check, m)

    def before_send(self) -> None:
        """Keep the outgoing timestamp at least the clock (it also grows by one per frame)."""
        now = signing_timestamp(self.clock())
        if now > self.state.timestamp:
            self.state.timestamp = now
        if self.timestamp_file is not None:
            self.timestamp_file.reserve(self.state.timestamp)
        self.stats.sent += 1

    # -- receive ----------------------------------------------------------------------------------
    def _check(self, m, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        st = self.state
        body, sig = bytes(msgbuf[:-6]), bytes(msgbuf[-6:])
        if not hmac.compare_digest(hashlib.sha256(st.secret_key + body).digest()[:6], sig):
            self._why = "bad_signature"
            return False
        link_id = msgbuf[-13]
        ts = int.from_bytes(bytes(msgbuf[-12:-6]), "little")
        key = (link_id, src_system, src_component)
        last = st.stream_timestamps.get(key)
        if last is not None:
            if ts <= last:
                self._why = "replay"
                return False
        elif ts + NEW_STREAM_WINDOW < st.timestamp:
            self._why = "stale"
            return False
        elif len(st.stream_timestamps) >= MAX_STREAMS:      # forget the stream heard longest ago
            oldest = min(st.stream_timestamps, key=st.stream_timestamps.get)
            del st.stream_timestamps[oldest]
        st.stream_timestamps[key] = ts
        if ts > st.timestamp:
            st.timestamp = ts
        self._why = None
        self.stats.good += 1
        return True

    def _allow(self, m, msg_id: int) -> bool:
        why, self._why = self._why or "unsigned", None
        if msg_id in self.accept_ids or self.allow_unsigned:
            self.stats.accepted_unsigned += 1
            return True
        self.stats.reject(why)
        return False


def signer_from_config(cfg, *, clock: Callable[[], float] = time.time) -> Signer | None:
    """A :class:`Signer` for ``mavlink.signing`` (``service.config.SigningConfig``), None when off."""
    if cfg is None or not cfg.key_file:
        return None
    ts_file = getattr(cfg, "timestamp_file", "")
    return Signer(load_key_file(cfg.key_file), link_id=cfg.link_id, allow_unsigned=cfg.allow_unsigned,
                  clock=clock, timestamp_file=TimestampFile(ts_file) if ts_file else None)


__all__ = ["Signer", "SigningStats", "TimestampFile", "load_key_file", "passphrase_to_key", "signing_timestamp",
           "signer_from_config", "EPOCH_2015_UNIX_S", "NEW_STREAM_WINDOW", "REASONS"]
