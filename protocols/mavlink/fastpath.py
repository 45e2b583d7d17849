"""A precompiled fast path around pymavlink's codec, for unsigned MAVLink 2 frames of fixed-layout
messages (no arrays, no strings: GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD, HEARTBEAT, ...).

pymavlink parses a buffer one frame per ``parse_char`` call through its byte-buffer state machine
and a generic ``decode``: ~20 us per frame, most of a companion link's parsing cost.  For a buffer
that starts on a frame boundary (nothing pending in the parser), :func:`parse_buffer` splits off the
leading frames it can decode itself - complete, unsigned, a known fixed-layout message id, a good
CRC - and builds for each exactly the message object pymavlink's ``decode`` builds (same class,
fields, ``_header``, ``_msgbuf``, ``_payload``, ``_crc``, ``_signed``; its CRC routine).  The first
frame it cannot take (signed, partial, garbage, a bad CRC, an unknown id, an array or string
message) and everything after it go to pymavlink's ``parse_buffer`` unchanged, so rejections,
``BAD_DATA`` reasons and signing are pymavlink's own.

:func:`pack` is ``msg.pack(mav)`` for those messages, unsigned: the same frame bytes and the same
``_payload`` / ``_header`` / ``_msgbuf`` / ``_crc`` left on the message, without pymavlink's per-call
generic packing; :func:`pack_fields` the same frame from the message's class and constructor
arguments, with no message object at all (the plant's telemetry).  All are tested against pymavlink
on random messages of every such type.
"""

from __future__ import annotations

import operator
import struct

from . import mav

__all__ = ["parse_buffer", "pack", "pack_fields", "FAST_IDS"]

_MAGIC_V2 = 0xFD
_HDR = struct.Struct("<BBBBBBBHB")            # magic, len, incompat, compat, seq, sys, comp, id lo16, id hi8
_HEADER_LEN = 10


def _specs() -> dict[int, tuple]:
    out = {}
    for msgid, cls in mav.mavlink_map.items():
        if sum(cls.lengths) != len(cls.lengths) or any(t == "char" for t in cls.fieldtypes):
            continue          # arrays or strings: pymavlink's generic path
        order = tuple(cls.orders)
        out[msgid] = (cls, cls.unpacker, cls.unpacker.size, None if order == tuple(range(len(order))) else order,
                      bytes([cls.crc_extra]))
    return out


_SPECS = _specs()
FAST_IDS = frozenset(_SPECS)
#: the other known messages' CRC extra bytes (their frames are parsed by pymavlink, one at a time)
_OTHER_CRC_EXTRA = {msgid: bytes([cls.crc_extra]) for msgid, cls in mav.mavlink_map.items() if msgid not in _SPECS}
_CRC = struct.Struct("<H")


def _x25(data: bytes) -> int:
    """pymavlink's frame CRC (CRC-16/MCRF4XX from 0xFFFF), by its own routine."""
    return mav.x25crc(data).crc


_mcrf4xx = getattr(mav, "mcrf4xx", None)      # the compiled routine pymavlink's x25crc calls, when present
if _mcrf4xx is not None:
    def _x25(data: bytes) -> int:  # noqa: F811
        return _mcrf4xx(data, 0xFFFF)
#: pack and parse_buffer call the compiled routine directly when there is one (no wrapper frame per frame)
_CRC_DIRECT = _mcrf4xx is not None


def _pack_specs() -> dict[type, tuple]:
    out = {}
    for msgid, (cls, unpacker, _size, _order, crc_extra) in _SPECS.items():
        names = cls.ordered_fieldnames
        out[cls] = (operator.attrgetter(*names), len(names) == 1, unpacker, crc_extra, msgid)
    return out


_PACK = _pack_specs()


def pack(msg, m: "mav.MAVLink") -> bytes:
    """``msg.pack(m)`` (MAVLink 2, ``m``'s sequence number and ids); unsigned fixed-layout messages here."""
    spec = _PACK.get(type(msg))
    wire = mav.WIRE_PROTOCOL_VERSION                 # (read per call, as pymavlink does; "2.0": no float())
    if spec is None or m.signing.sign_outgoing or (wire != "2.0" and float(wire) != 2.0):
        return msg.pack(m)
    getter, single, packer, crc_extra, msgid = spec
    payload = packer.pack(getter(msg)) if single else packer.pack(*getter(msg))
    p = payload.rstrip(b"\x00") or payload[:1]       # MAVLink 2 drops trailing zeros (at least one byte stays)
    seq, sys_id, comp_id = m.seq, m.srcSystem, m.srcComponent
    msg._payload = p
    mlen = len(p)
    msg._header = mav.MAVLink_header(msgid, 0, 0, mlen, seq, sys_id, comp_id)
    head = _HDR.pack(_MAGIC_V2, mlen, 0, 0, seq, sys_id, comp_id, msgid & 0xFFFF, msgid >> 16)
    body = head[1:] + p
    crc = _mcrf4xx(body + crc_extra, 0xFFFF) if _CRC_DIRECT else _x25(body + crc_extra)
    msg._crc = crc
    frame = head[:1] + body + _CRC.pack(crc)
    msg._msgbuf = bytearray(frame)
    return frame


def _fields_specs() -> dict[type, tuple]:
    out = {}
    for cls, (_getter, _single, packer, crc_extra, msgid) in _PACK.items():
        names = list(cls.fieldnames)
        wire = tuple(names.index(f) for f in cls.ordered_fieldnames)   # wire slot -> argument index
        if sorted(wire) != list(range(len(names))):
            continue                 # (not a permutation of the arguments: the message object's path)
        # the constructor's defaults (MAVLink 2 extension fields) for arguments left out, as a call fills them
        defaults = tuple(cls.__init__.__defaults__ or ())
        out[cls] = (None if wire == tuple(range(len(wire))) else wire, packer, crc_extra, msgid, len(names),
                    defaults)
    return out


_FIELDS = _fields_specs()


def pack_fields(cls: type, args: tuple, m: "mav.MAVLink") -> bytes | None:
    """``cls(*args).pack(m)``'s frame without the message object (MAVLink 2, ``m``'s sequence number
    and ids; ``args`` in the constructor's order), or None where :func:`pack` would call pymavlink's
    own ``pack`` (not a fixed-layout message, signing, another wire version).  The same bytes
    (``struct`` errors too: the same packer, the same values)."""
    spec = _FIELDS.get(cls)
    wire = mav.WIRE_PROTOCOL_VERSION
    if spec is None or m.signing.sign_outgoing or (wire != "2.0" and float(wire) != 2.0):
        return None
    order, packer, crc_extra, msgid, n_args, defaults = spec
    if len(args) != n_args:
        missing = n_args - len(args)
        if not 0 < missing <= len(defaults):
            return None                                 # (the constructor's own TypeError: its path)
        args = tuple(args) + defaults[len(defaults) - missing:]
    payload = packer.pack(*args) if order is None else packer.pack(*[args[k] for k in order])
    p = payload.rstrip(b"\x00") or payload[:1]       # MAVLink 2 drops trailing zeros (at least one byte stays)
    mlen = len(p)
    head = _HDR.pack(_MAGIC_V2, mlen, 0, 0, m.seq, m.srcSystem, m.srcComponent, msgid & 0xFFFF, msgid >> 16)
    body = head[1:] + p
    crc = _mcrf4xx(body + crc_extra, 0xFFFF) if _CRC_DIRECT else _x25(body + crc_extra)
    return head[:1] + body + _CRC.pack(crc)


def parse_buffer(m: "mav.MAVLink", data: bytes) -> list:
    """``m.parse_buffer(data) or []``, with the fixed-layout frames decoded here.  A complete, unsigned
    frame of another known message with a good CRC (an array or string message: AIS_VESSEL,
    STATUSTEXT, PARAM_VALUE) goes to pymavlink alone and the frames after it come back here: pymavlink
    parses a stream, so that frame by itself from an empty parser and then the rest is what it makes
    of the whole (a frame it leaves pending hands it everything that follows)."""
    if (m.buf_len() != 0 or m.callback is not None or mav.MAVLINK_IGNORE_CRC
            or m.signing.secret_key is not None):
        return m.parse_buffer(data) or []
    out = []
    i, n = 0, len(data)
    fast_bytes = fast_frames = 0
    header = mav.MAVLink_header
    while n - i >= _HEADER_LEN + 2 and data[i] == _MAGIC_V2:
        magic, mlen, incompat, compat, seq, sys_id, comp_id, id_lo, id_hi = _HDR.unpack_from(data, i)
        end = i + _HEADER_LEN + mlen + 2
        if incompat != 0 or end > n:
            break
        msgid = id_lo | (id_hi << 16)
        spec = _SPECS.get(msgid)
        crc = data[end - 2] | (data[end - 1] << 8)
        if spec is None:
            other = _OTHER_CRC_EXTRA.get(msgid)
            if other is None:
                break
            chk = bytes(data[i + 1:end - 2]) + other
            if (_mcrf4xx(chk, 0xFFFF) if _CRC_DIRECT else _x25(chk)) != crc:
                break
            out.extend(m.parse_buffer(data[i:end]) or [])      # that frame alone, by pymavlink
            i = end
            if m.buf_len() != 0:                                 # (not expected) it waits for more: all of it
                break
            continue
        cls, unpacker, size, order, crc_extra = spec
        chk = bytes(data[i + 1:end - 2]) + crc_extra
        if (_mcrf4xx(chk, 0xFFFF) if _CRC_DIRECT else _x25(chk)) != crc:
            break
        msgbuf = bytearray(data[i:end])
        payload = msgbuf[_HEADER_LEN:-2]
        if len(payload) < size:
            payload.extend(bytes(size - len(payload)))
        try:
            t = unpacker.unpack_from(payload)         # (its first ``size`` bytes)
            msg = cls(*t) if order is None else cls(*[t[k] for k in order])
        except Exception:  # pymavlink's decode turns this into BAD_DATA: let it
            break
        msg._signed = False
        msg._msgbuf = msgbuf
        msg._payload = msgbuf[6:-2]           # (pymavlink's own offset, for MAVLink 1 and 2 alike)
        msg._crc = crc
        msg._header = header(msgid, incompat, compat, mlen, seq, sys_id, comp_id)
        out.append(msg)
        fast_bytes += end - i
        fast_frames += 1
        i = end
    if fast_frames:
        m.total_bytes_received += fast_bytes
        m.total_packets_received += fast_frames
    if i < n:
        out.extend(m.parse_buffer(data[i:] if i else data) or [])
    return out
