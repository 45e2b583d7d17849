"""Sans-I/O MAVLink 2 codec: bytes in -> messages out, messages in -> bytes out.

A thin wrapper over the dialect's ``MAVLink`` class (``parse_buffer`` / ``pack``), never
``mavutil``; fixed-layout frames are packed and decoded by ``fastpath`` (the same bytes and message
objects, faster).  It never raises on input: garbage, CRC errors, bad lengths and unknown message ids are
counted in :class:`CodecStats` and dropped.  One codec per peer stream (the parser is stateful).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from . import fastpath as _fast
from . import mav

log = logging.getLogger(__name__)

# Cap on the parser's internal buffer: a peer streaming bytes that never form a frame cannot grow it.
_MAX_PENDING_BYTES = 64 * 1024


@dataclass
class CodecStats:
    """Counters of what came in; every rejection has a reason."""

    bytes_in: int = 0
    messages_in: int = 0
    messages_out: int = 0
    bad_data: int = 0          # bad prefix / garbage runs, CRC errors, bad lengths, bad signatures
    crc_errors: int = 0
    unknown_ids: int = 0       # well-formed frames with a message id this dialect does not know
    parser_resets: int = 0     # unexpected exceptions from the parser (parser state discarded)
    reasons: dict[str, int] = field(default_factory=dict)

    def reject(self, reason: str) -> None:
        self.reasons[reason] = self.reasons.get(reason, 0) + 1


def _reason_key(text: str) -> str:
    t = text.lower()
    if "crc" in t:
        return "crc"
    if "prefix" in t:
        return "bad_prefix"
    if "length" in t:
        return "bad_length"
    if "signature" in t:
        return "bad_signature"
    if "incompat" in t:
        return "bad_incompat_flags"
    return "malformed"


class MavCodec:
    """MAVLink 2 codec with our own system/component id on outgoing frames.

    >>> codec = MavCodec(255, 190)
    >>> hb = codec.mav.heartbeat_encode(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    >>> [m.get_type() for m in MavCodec(1, 1).feed(codec.encode(hb))]
    ['HEARTBEAT']
    """

    def __init__(self, system_id: int = 1, component_id: int = 1, signer=None) -> None:
        if not (1 <= int(system_id) <= 255):
            raise ValueError(f"system_id must be 1..255, got {system_id!r}")
        if not (0 <= int(component_id) <= 255):
            raise ValueError(f"component_id must be 0..255, got {component_id!r}")
        self.system_id = int(system_id)
        self.component_id = int(component_id)
        # a protocols.mavlink.signing.Signer: sign what we send, drop unsigned / badly signed input
        self.signer = signer
        self.stats = CodecStats()
        self.mav = self._new_parser()

    def _new_parser(self) -> "mav.MAVLink":
        m = mav.MAVLink(None, srcSystem=self.system_id, srcComponent=self.component_id)
        m.robust_parsing = True  # bad data comes back as BAD_DATA messages instead of exceptions
        if self.signer is not None:
            self.signer.attach(m)
        return m

    # -- receive ---------------------------------------------------------------------------------
    def feed(self, data: bytes) -> list:
        """Parse ``data``; return the complete, valid messages.  Never raises."""
        if not data:
            return []
        self.stats.bytes_in += len(data)
        try:
            parsed = _fast.parse_buffer(self.mav, data)      # pymavlink's parse_buffer, faster
        except Exception as exc:  # pymavlink can still raise on pathological input
            self.stats.parser_resets += 1
            self.stats.bad_data += 1
            self.stats.reject("parser_exception")
            log.debug("mavlink parser reset after %r", exc)
            self._reset_keep_seq()
            return []
        out = []
        for msg in parsed:
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                reason = _reason_key(str(getattr(msg, "reason", "")))
                if reason == "bad_signature" and self.signer is not None:
                    continue     # a valid frame refused by the signing rules: counted by the signer
                self.stats.bad_data += 1
                if reason == "crc":
                    self.stats.crc_errors += 1
                self.stats.reject(reason)
                continue
            if mtype.startswith("UNKNOWN_"):
                self.stats.unknown_ids += 1
                self.stats.reject("unknown_id")
                continue
            out.append(msg)
        self.stats.messages_in += len(out)
        if self.mav.buf_len() > _MAX_PENDING_BYTES:
            self.stats.parser_resets += 1
            self.stats.reject("buffer_overflow")
            self._reset_keep_seq()
        return out

    def _reset_keep_seq(self) -> None:
        seq = self.mav.seq
        self.mav = self._new_parser()
        self.mav.seq = seq

    # -- send --------------------------------------------------------------------------------------
    def encode(self, msg) -> bytes:
        """Pack ``msg`` as a MAVLink 2 frame with our ids and the next sequence number (signed when
        the codec has a signer)."""
        if self.signer is not None:
            self.signer.before_send()
        buf = _fast.pack(msg, self.mav)                     # msg.pack(self.mav), faster
        self._count_sent(len(buf))
        return bytes(buf)

    def encode_fields(self, cls: type, args: tuple) -> bytes:
        """``encode(cls(*args))``: the same frame, sequence number and counters, without building the
        message object when ``fastpath.pack_fields`` can pack it (unsigned, fixed-layout)."""
        if self.signer is None:
            buf = _fast.pack_fields(cls, args, self.mav)
            if buf is not None:
                self._count_sent(len(buf))
                return buf
        return self.encode(cls(*args))

    def _count_sent(self, frame_bytes: int) -> None:
        """One frame of ``frame_bytes`` sent: the next sequence number, the parser's and our counters."""
        m = self.mav
        m.seq = (m.seq + 1) % 256
        m.total_packets_sent += 1
        m.total_bytes_sent += frame_bytes
        self.stats.messages_out += 1
