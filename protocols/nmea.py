"""Sans-I/O NMEA 0183 / AIS ingest (``!xxVDM`` / ``!xxVDO``), decoding with pyais 3.3.1.

Bytes in, frozen event dataclasses out, no sockets, no clock of its own (``now_s`` is
injected, the autopilot's clock in the service), like h11::

    ingest = AisIngest()
    for event in ingest.feed(datagram, now_s):
        ...  # AisPosition | AisStatic
    ingest.stats  # {"bad_checksum": 3, "empty_payload": 100, ...}

What this layer does (ITU-R M.1371-5 message layouts; IEC 61162-1 / NMEA 0183 framing):

* lines split on ``\\n`` (``\\r`` stripped), several per datagram; a partial line is kept
  for the next ``feed`` (bounded: ``max_line_chars``).  A trailing piece without newline
  that is already a complete sentence (ends in ``*hh``) is processed at once, so one
  datagram = one sentence without a newline also works (``feed_datagram`` flushes always);
* NMEA 4.0 tag blocks ``\\s:..,c:..*hh\\`` are parsed, their checksum verified, then dropped
  (this layer does not use their times: the injected clock is the time base);
* the sentence checksum ``*hh`` (XOR of the characters between ``!`` and ``*``) is required and
  verified (hex digits of either case); receiver metadata after it (``,d-109,S2105,...`` as in
  USCG NAIS feeds) is ignored;
* any talker (AI, AB, BS, SA, --, ...); ``VDO`` = own ship (``own_ship=True``; the service
  must not treat it as a target);
* multi-part reassembly keyed by (talker+formatter, channel, sequential id, total), in any
  fragment order, with a timeout on the injected clock and a bounded table;
* types 1/2/3 (class A position), 5 (class A static), 18 (class B position), 19 (class B
  extended: position + static), 24 part A (name) / part B (type, callsign, dimensions),
  27 (long-range position).  Other valid types are counted (``unsupported_type``) and dropped;
* "not available" values become ``None``: heading 511, SOG 102.3 kn (raw 1023; type 27: 63),
  COG 360 (type 27: 511), latitude 91 / longitude 181, dimension 0, ship type 0, empty names;
* units are SI at this edge: SOG knots -> m/s, COG/heading degrees -> compass radians;
* an optional ``position_gate(mmsi, lat_deg, lon_deg, now_s) -> bool`` (the track table's range
  admission, ``TrackTable.admits``) is asked, for a type 1/2/3/18 target report with a valid
  position, before the full decode: ``False`` drops it there (counted ``positions``; the
  gate counts its refusal; its not-available fields are not read, so not counted), so a national feed's far traffic costs a few bit shifts, not a pyais decode.

Every rejection is counted by reason in :attr:`AisIngest.stats` (keys in :data:`STAT_KEYS`);
``feed`` never raises on input.

This module is the framing (lines, tag blocks, checksums, fragments, payload checks, the gate);
the message content - the events and their conversion from pyais - is :mod:`protocols.ais_messages`
(re-exported here).
"""

from __future__ import annotations

import re
from collections import OrderedDict
from dataclasses import dataclass
from functools import reduce
from operator import xor
from typing import Callable

import pyais

from protocols.ais_bits import POSITION_TYPES, mmsi_lat_lon
from protocols.ais_messages import KNOT_MPS, AisConvertMixin, AisEvent, AisPosition, AisStatic

# ------------------------------------------------------------------------------------------
# Stats
# ------------------------------------------------------------------------------------------

STAT_KEYS = (
    # accepted
    "lines", "sentences", "messages", "positions", "statics",
    # framing rejections
    "blank_line", "comment", "not_ais",            # $GPGGA, $PGHP, !xxALR ... (ignored, not an error)
    "malformed",                        # wrong field count/values, bad start char, garbage after checksum
    "missing_checksum", "bad_checksum",
    "tag_block_malformed", "tag_block_bad_checksum",
    "line_too_long",
    # fragments
    "fragments", "fragments_out_of_order", "fragment_duplicate", "fragment_mismatch",
    "fragment_timeout", "fragment_evicted",
    # payload
    "empty_payload", "invalid_armor", "short_payload", "unsupported_type", "unknown_type",
    "invalid_part", "decode_error",
    # values
    "position_not_available", "sog_not_available", "cog_not_available", "heading_not_available",
    "invalid_value",
)

_MIN_BITS = {1: 168, 2: 168, 3: 168, 5: 420, 18: 168, 19: 312, 27: 96}
_MIN_BITS_24 = {0: 160, 1: 168}
_SUPPORTED = frozenset({1, 2, 3, 5, 18, 19, 24, 27})
_DEFINED_MAX_TYPE = 27

_HEX = "0123456789abcdefABCDEF"
_CHANNELS = frozenset({"", "A", "B", "1", "2"})
_ARMOR_RE = re.compile(r"^[0-9:;<=>?@A-W`a-w]*$")
_TAG_RE = re.compile(r"^\\([^\\]*)\\")
_COMPLETE_RE = re.compile(r"\*[0-9A-Fa-f]{2}\s*$")


def nmea_checksum(body: str) -> int:
    """XOR of the characters of ``body`` (between the start delimiter and ``*``; NMEA 0183)."""
    return reduce(xor, body.encode("ascii", "replace"), 0)


def _armor_value(ch: str) -> int:
    """6-bit value of one payload character (ITU-R M.1371 / IEC 61162 armouring)."""
    v = ord(ch) - 48
    return v - 8 if v > 40 else v


@dataclass(slots=True)
class _Partial:
    first_s: float
    total: int
    parts: dict[int, tuple[str, int]]  # fragment number -> (payload, fill bits)
    talker: str
    own_ship: bool
    channel: str
    last_num: int


class AisIngest(AisConvertMixin):
    """Sans-I/O AIS ingest: ``feed(data, now_s) -> list[AisEvent]``.  Never raises on input.

    Parameters
    ----------
    fragment_timeout_s:
        A multi-part message whose fragments are not all in within this time (injected
        clock) is dropped (``fragment_timeout``).
    max_partials:
        Bound on the reassembly table; the oldest partial is evicted (``fragment_evicted``).
    max_line_chars:
        Bound on one line and on the carried-over partial line (``line_too_long``).
    eager:
        Process a trailing piece without newline at once if it ends with ``*hh``.
    position_gate:
        ``(mmsi, lat_deg, lon_deg, now_s) -> bool`` asked before decoding a type 1/2/3/18
        position report (not VDO) with a valid position; ``False`` drops it (the gate counts why).
    """

    def __init__(self, fragment_timeout_s: float = 5.0, max_partials: int = 64,
                 max_line_chars: int = 1024, eager: bool = True,
                 position_gate: Callable[[int, float, float, float], bool] | None = None) -> None:
        self.position_gate = position_gate
        self.fragment_timeout_s = float(fragment_timeout_s)
        self.max_partials = int(max_partials)
        self.max_line_chars = int(max_line_chars)
        self.eager = eager
        self.stats: dict[str, int] = dict.fromkeys(STAT_KEYS, 0)
        self._buf = ""
        self._partials: OrderedDict[tuple[str, str, str, int], _Partial] = OrderedDict()

    # -- public -------------------------------------------------------------------------

    def feed(self, data: bytes | bytearray | memoryview | str, now_s: float) -> list[AisEvent]:
        """Feed bytes/text (one or more lines, or a partial line) received at ``now_s``."""
        events: list[AisEvent] = []
        try:
            text = data if isinstance(data, str) else bytes(data).decode("ascii", "replace")
            self._expire(now_s)
            buf = self._buf + text
            lines = buf.split("\n")
            rest = lines.pop()
            for line in lines:
                self._line(line, now_s, events)
            if rest and self.eager and _COMPLETE_RE.search(rest):
                self._line(rest, now_s, events)
                rest = ""
            if len(rest) > self.max_line_chars:
                self._count("line_too_long")
                rest = ""
            self._buf = rest
        except Exception:  # noqa: BLE001 - defensive: never crash the daemon on input
            self._count("malformed")
            self._buf = ""
        return events

    def feed_datagram(self, data: bytes | bytearray | memoryview | str, now_s: float) -> list[AisEvent]:
        """Feed one UDP datagram: complete lines only, nothing carried over to the next one."""
        self._buf = ""
        events = self.feed(data, now_s)
        events.extend(self.flush(now_s))
        return events

    def flush(self, now_s: float) -> list[AisEvent]:
        """Process a carried-over partial line as if a newline had arrived."""
        events: list[AisEvent] = []
        rest, self._buf = self._buf, ""
        if rest:
            try:
                self._line(rest, now_s, events)
            except Exception:  # noqa: BLE001
                self._count("malformed")
        return events

    def expire(self, now_s: float) -> None:
        """Drop partial multi-part messages older than the fragment timeout."""
        self._expire(now_s)

    @property
    def pending_fragments(self) -> int:
        return len(self._partials)

    # -- framing ------------------------------------------------------------------------

    def _count(self, key: str, n: int = 1) -> None:
        self.stats[key] = self.stats.get(key, 0) + n

    def _expire(self, now_s: float) -> None:
        if not self._partials:
            return
        dead = [k for k, p in self._partials.items() if now_s - p.first_s > self.fragment_timeout_s]
        for k in dead:
            del self._partials[k]
            self._count("fragment_timeout")

    def _line(self, line: str, now_s: float, events: list[AisEvent]) -> None:
        line = line.strip()
        if not line:
            self._count("blank_line")
            return
        if line[0] == "#":
            self._count("comment")
            return
        self._count("lines")
        if len(line) > self.max_line_chars:
            self._count("line_too_long")
            return
        # NMEA 4.0 tag block(s): \key:val,key:val*hh\ before the sentence
        while line.startswith("\\"):
            m = _TAG_RE.match(line)
            if m is None:
                self._count("tag_block_malformed")
                return
            tag = m.group(1)
            star = tag.rfind("*")
            if star < 0 or len(tag) - star - 1 != 2 or any(c not in _HEX for c in tag[star + 1:]):
                self._count("tag_block_malformed")
                return
            if nmea_checksum(tag[:star]) != int(tag[star + 1:], 16):
                self._count("tag_block_bad_checksum")
                return
            line = line[m.end():]
        if not line:
            self._count("blank_line")
            return
        if line[0] == "$":
            # parametric sentences ($GPGGA, $PGHP Gatehouse wrapper, ...): not AIS
            head = line[1:].split(",", 1)[0]
            self._count("malformed" if head[2:] in ("VDM", "VDO") else "not_ais")
            return
        if line[0] != "!":
            self._count("malformed")
            return
        star = line.find("*")
        if star < 0:
            n_fields = line.count(",") + 1
            self._count("missing_checksum" if n_fields >= 7 else "malformed")
            return
        hh = line[star + 1:star + 3]
        if len(hh) != 2 or any(c not in _HEX for c in hh):
            self._count("missing_checksum")
            return
        suffix = line[star + 3:]
        if suffix and suffix[0] != ",":
            self._count("malformed")  # e.g. a literal "\r\n" joining two sentences
            return
        body = line[1:star]
        if nmea_checksum(body) != int(hh, 16):
            self._count("bad_checksum")
            return
        fields = body.split(",")
        head = fields[0]
        if len(head) != 5:
            self._count("malformed")
            return
        talker, fmt = head[:2], head[2:]
        if fmt not in ("VDM", "VDO"):
            self._count("not_ais")
            return
        if len(fields) != 7:
            self._count("malformed")
            return
        _, s_total, s_num, seq, chan, payload, s_fill = fields
        if not (s_total.isdigit() and s_num.isdigit() and s_fill.isdigit()) or len(s_fill) != 1:
            self._count("malformed")
            return
        total, num, fill = int(s_total), int(s_num), int(s_fill)
        if not (1 <= total <= 9 and 1 <= num <= total and 0 <= fill <= 5) or chan not in _CHANNELS \
                or (seq and not (seq.isdigit() and len(seq) == 1)):
            self._count("malformed")
            return
        self._count("sentences")
        own = fmt == "VDO"
        if not payload:
            self._count("empty_payload")
            return
        if not _ARMOR_RE.match(payload):
            self._count("invalid_armor")
            return
        if total == 1:
            self._message(payload, fill, talker, own, chan, now_s, events)
            return
        self._fragment(talker + fmt, chan, seq, total, num, payload, fill, talker, own, now_s, events)

    def _fragment(self, sentence: str, chan: str, seq: str, total: int, num: int, payload: str,
                  fill: int, talker: str, own: bool, now_s: float, events: list[AisEvent]) -> None:
        self._count("fragments")
        key = (sentence, chan, seq, total)
        p = self._partials.get(key)
        if p is not None and num in p.parts:
            if p.parts[num] == (payload, fill):
                self._count("fragment_duplicate")
                return
            # the sequential id was reused by a new message: the old one is incomplete
            del self._partials[key]
            self._count("fragment_mismatch")
            p = None
        if p is None:
            if len(self._partials) >= self.max_partials:
                self._partials.popitem(last=False)
                self._count("fragment_evicted")
            p = _Partial(first_s=now_s, total=total, parts={}, talker=talker, own_ship=own,
                         channel=chan, last_num=0)
            self._partials[key] = p
        if num < p.last_num or (not p.parts and num != 1):
            self._count("fragments_out_of_order")
        p.last_num = max(p.last_num, num)
        if num != total and fill != 0:
            # only the last fragment may carry fill bits
            del self._partials[key]
            self._count("malformed")
            return
        p.parts[num] = (payload, fill)
        if len(p.parts) == total:
            del self._partials[key]
            full = "".join(p.parts[i][0] for i in range(1, total + 1))
            self._message(full, p.parts[total][1], talker, own, chan, now_s, events)

    # -- payload ------------------------------------------------------------------------

    def _message(self, payload: str, fill: int, talker: str, own: bool, chan: str, now_s: float,
                 events: list[AisEvent]) -> None:
        msg_type = _armor_value(payload[0])
        if msg_type == 0 or msg_type > _DEFINED_MAX_TYPE:
            self._count("unknown_type")
            return
        if msg_type not in _SUPPORTED:
            self._count("unsupported_type")
            return
        nbits = 6 * len(payload) - fill
        if msg_type == 24:
            if nbits < 40:
                self._count("short_payload")
                return
            partno = (_armor_value(payload[6]) >> 2) & 0x3  # bits 38-39
            if partno not in _MIN_BITS_24:
                self._count("invalid_part")
                return
            need = _MIN_BITS_24[partno]
        else:
            need = _MIN_BITS[msg_type]
        if nbits < need:
            self._count("short_payload")
            return
        if self.position_gate is not None and not own and msg_type in POSITION_TYPES and self._gated(payload, msg_type, now_s):
            return
        sentence = f"AIVDM,1,1,,A,{payload},{fill}"
        try:
            msg = pyais.decode(f"!{sentence}*{nmea_checksum(sentence):02X}")
        except Exception:  # noqa: BLE001 - pyais raises many types
            self._count("decode_error")
            return
        self._count("messages")
        try:
            before = len(events)
            self._convert(msg, msg_type, talker, own, chan, now_s, events)
            for ev in events[before:]:
                self._count("positions" if isinstance(ev, AisPosition) else "statics")
        except Exception:  # noqa: BLE001
            self._count("decode_error")

    def _gated(self, payload: str, msg_type: int, now_s: float) -> bool:
        """True: the position gate refused this report (MMSI and position read from the bits)."""
        pos = mmsi_lat_lon(payload, msg_type)
        if pos is None or self.position_gate(*pos, now_s):
            return False                     # decoded and counted as usual
        self._count("messages")
        self._count("positions")     # a position, refused by the gate (it counts why)
        return True


__all__ = ["AisIngest", "AisPosition", "AisStatic", "AisEvent", "KNOT_MPS", "STAT_KEYS", "nmea_checksum"]
