"""Recorded NMEA 0183 logs with times (pure, sans-I/O): the reading side of ``usv-colav replay``.

A receiver's log dates its sentences in one of three ways; :func:`timed_lines` understands all of
them and gives every line the UNIX time of the last stamp seen before it (a line before the first
stamp gets the first stamp):

* NMEA 4.0 **tag blocks** ``\\s:rORBCOMM008,c:1418169601,T:...*37\\!AIVDM,...``: ``c:`` is the UNIX
  time in seconds (a 13-digit value is taken as milliseconds, as some feeds write it); the tag block
  checksum is checked (a bad one gives no time, counted ``bad_tag_block``); the line is kept as it is;
* **$PGHP** (Gatehouse) sentences ``$PGHP,1,<year>,<month>,<day>,<hour>,<min>,<sec>,<msec>,...*hh``:
  the UTC time of the sentences that follow; type 1 only, checksum checked;
* a leading **UNIX time** column ``1418169601.25 !AIVDM,...`` (space, tab, comma or semicolon
  separated), as many recorders write; the column is removed from the line.

Times that go backwards (a satellite feed relays late reports) are counted (``backwards``) and do
not move the replay clock back: such a line is sent at the current time (:func:`schedule`).
"""

from __future__ import annotations

import calendar
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

_TAG_RE = re.compile(r"^\\([^\\]*)\*([0-9A-Fa-f]{2})\\")
_LEAD_TIME_RE = re.compile(r"^(\d{9,10}(?:\.\d+)?)[ \t,;]+(.+)$")


@dataclass(frozen=True, slots=True)
class TimedLine:
    """One line of a log (``text`` without line end) and its UNIX time (``None``: none known yet)."""

    t_unix: float | None
    text: str


@dataclass
class LogStats:
    lines: int = 0
    blank: int = 0
    stamps: int = 0              # lines that carried a time
    tag_block_times: int = 0
    pghp_times: int = 0
    leading_times: int = 0
    bad_tag_block: int = 0       # a tag block whose checksum or c: field is wrong (no time taken)
    bad_pghp: int = 0
    backwards: int = 0           # a time earlier than the latest one
    by_kind: dict[str, int] = field(default_factory=dict)


def nmea_checksum_ok(body: str, hh: str) -> bool:
    """XOR of the characters between the start character and ``*`` equals ``hh``."""
    x = 0
    for ch in body:
        x ^= ord(ch)
    try:
        return x == int(hh, 16)
    except ValueError:
        return False


def _tag_time(line: str, stats: LogStats) -> float | None:
    """UNIX time of the tag blocks at the start of ``line`` (the first ``c:`` found), or None."""
    t = None
    rest = line
    while rest.startswith("\\"):
        m = _TAG_RE.match(rest)
        if m is None:
            stats.bad_tag_block += 1
            return None
        body, hh = m.group(1), m.group(2)
        if not nmea_checksum_ok(body, hh):
            stats.bad_tag_block += 1
            return None
        for item in body.split(","):
            k, _, v = item.partition(":")
            if k == "c" and t is None:
                try:
                    c = float(v)
                except ValueError:
                    stats.bad_tag_block += 1
                    return None
                t = c / 1000.0 if c > 1e11 else c
        rest = rest[m.end():]
    return t


def _pghp_time(line: str, stats: LogStats) -> float | None:
    body, star, hh = line[1:].partition("*")
    f = body.split(",")
    try:
        if not star or not nmea_checksum_ok(body, hh[:2]) or f[1] != "1":
            raise ValueError
        y, mo, d, h, mi, s, ms = (int(x) for x in f[2:9])
        if not (1970 <= y <= 2200 and 1 <= mo <= 12 and 1 <= d <= 31 and 0 <= h < 24 and 0 <= mi < 60
                and 0 <= s <= 60 and 0 <= ms < 1000):
            raise ValueError
        return calendar.timegm((y, mo, d, h, mi, s, 0, 0, 0)) + ms / 1000.0
    except (ValueError, IndexError):
        stats.bad_pghp += 1
        return None


def timed_lines(lines: Iterable[str], stats: LogStats | None = None) -> list[TimedLine]:
    """Every non-blank line of a log with its time (see the module doc)."""
    st = stats if stats is not None else LogStats()
    out: list[TimedLine] = []
    cur: float | None = None
    latest: float | None = None
    pending: list[int] = []            # indices of lines before the first time
    for raw in lines:
        st.lines += 1
        line = raw.rstrip("\r\n")
        if not line.strip():
            st.blank += 1
            continue
        t = None
        kind = "other"
        if line.startswith("\\"):
            t = _tag_time(line, st)
            kind = "tag_block"
            if t is not None:
                st.tag_block_times += 1
        elif line.startswith("$PGHP"):
            t = _pghp_time(line, st)
            kind = "pghp"
            if t is not None:
                st.pghp_times += 1
        else:
            m = _LEAD_TIME_RE.match(line)
            if m is not None:
                t, line, kind = float(m.group(1)), m.group(2), "leading_time"
                st.leading_times += 1
        if t is not None:
            st.stamps += 1
            if latest is not None and t < latest:
                st.backwards += 1
            latest = t if latest is None else max(latest, t)
            cur = t
            if pending:
                out[:] = [TimedLine(t, x.text) if x.t_unix is None else x for x in out]
                pending.clear()
        st.by_kind[kind] = st.by_kind.get(kind, 0) + 1
        out.append(TimedLine(cur, line))
        if cur is None:
            pending.append(len(out) - 1)
    return out


def schedule(lines: Iterable[TimedLine], *, lines_per_s: float | None = None,
             max_gap_s: float | None = None) -> Iterator[tuple[float, str]]:
    """``(offset_s, text)``: seconds from the first line at which to send each line, never
    decreasing (a time earlier than the latest is sent at once); a silence longer than
    ``max_gap_s`` (a receiver outage) is shortened to it.  A log without any time needs
    ``lines_per_s`` (ValueError otherwise)."""
    items = list(lines)
    if not items:
        return
    t0 = next((x.t_unix for x in items if x.t_unix is not None), None)
    if t0 is None:
        if not lines_per_s or lines_per_s <= 0:
            raise ValueError("the log has no times ($PGHP, tag block c:, or a leading UNIX time): "
                             "give a line rate")
        for i, x in enumerate(items):
            yield i / float(lines_per_s), x.text
        return
    off = 0.0          # offset of the replay clock
    last = t0          # the log time that offset stands for
    for x in items:
        if x.t_unix is not None and x.t_unix > last:
            step = x.t_unix - last
            off += min(step, max_gap_s) if max_gap_s is not None else step
            last = x.t_unix
        yield off, x.text


def datagrams(batch: Iterable[str], limit: int = 1024) -> list[bytes]:
    """Lines (sent at one time) as UDP datagrams of whole ``\\r\\n``-terminated lines, at most
    ``limit`` bytes each (a longer single line goes alone)."""
    out: list[bytes] = []
    cur = b""
    for text in batch:
        b = text.encode("ascii", "replace") + b"\r\n"
        if cur and len(cur) + len(b) > limit:
            out.append(cur)
            cur = b""
        cur += b
    if cur:
        out.append(cur)
    return out


__all__ = ["TimedLine", "LogStats", "timed_lines", "schedule", "datagrams", "nmea_checksum_ok"]
