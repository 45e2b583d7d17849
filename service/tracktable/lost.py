"""Threats, lost tracks, pruning and notices of the track table (:mod:`service.tracks`): decide()'s
threats are never evicted and, when their reports stop, held as *lost* (dead-reckoned, region
growing) until past and clear (COLREGS Rule 8(d)) or ``lost_hold_max_s``; the events are
queued for :meth:`pop_notices` (``service.trackpolicy`` turns them into STATUSTEXTs)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


class ThreatsMixin:
    """Threats, lost tracks, pruning and notices of :class:`service.tracks.TrackTable`."""

    def pop_notices(self) -> list[tuple[str, str]]:
        """``(event, target_id)`` since the last call; event in lost / released / expired."""
        out, self._notices = self._notices, []
        return out
    def note_assessments(self, assessments: Iterable[Any], clear_range_m: float, now_s: float) -> None:
        """Remember decide()'s threats (``risk``): a threat is never evicted and, if its reports
        stop, is held as lost.  It stops being one once past its CPA (TCPA < 0), out of the risk
        gate and farther than ``clear_range_m`` plus its uncertainty - COLREGS Rule 8(d)
        "until the other vessel is finally past and clear"."""
        for a in assessments:
            tid = self.base_id(a.target_id)
            if a.risk:
                if tid in self._entries:
                    self._threats.add(tid)
            elif tid in self._threats and a.tcpa_s < 0.0 and a.range_m > clear_range_m + \
                    self._uncertainty_of(tid, now_s):
                self._threats.discard(tid)
                e = self._entries.get(tid)
                if e is not None and e.lost_since_s is not None:
                    self._notices.append(("released", tid))
                    self._count("lost_released")
                    e.kin.clear()            # its reports are all stale: gone now, not at the next prune
                    e.lost_since_s = None

    def base_id(self, target_id: str) -> str:
        """The vessel's id of a view id (``<id>:<source>`` of a disagreeing source -> ``<id>``)."""
        if target_id not in self._entries:
            base, sep, src = target_id.rpartition(":")
            if sep and src in self.priority and base in self._entries:
                return base
        return target_id

    @property
    def threat_ids(self) -> frozenset[str]:
        return frozenset(self._threats)

    def _uncertainty_of(self, tid: str, now_s: float) -> float:
        e = self._entries.get(tid)
        if e is None or not e.kin:
            return 0.0
        return max(self._grow(k, now_s, max(0.0, now_s - k.report_s)) for k in e.kin.values())
    def maybe_prune(self, now_s: float, every_s: float = 1.0) -> int:
        """:meth:`prune` at most every ``every_s`` of table time (the per-cycle call is cheap;
        :meth:`tracks` skips stale reports by itself)."""
        last = self._last_prune_s
        if last is not None and 0.0 <= now_s - last < every_s:
            return 0
        self._last_prune_s = now_s
        return self.prune(now_s)

    def prune(self, now_s: float) -> int:
        """Drop stale kinematic reports (a threat's are held: it is *lost*, see the module doc),
        and entries with neither current kinematics nor recent static data.  Returns the number
        of entries removed."""
        dead = []
        for key, e in self._entries.items():
            stale = [s for s, k in e.kin.items() if not self._live(k, now_s)]
            if stale and key in self._threats:
                if len(stale) == len(e.kin):
                    last = max(k.report_s for k in e.kin.values())
                    if now_s - last > self.lost_hold_max_s or now_s < last - self.future_tolerance_s:
                        self._threats.discard(key)
                        self._count("lost_expired")
                        self._notices.append(("expired", key))
                    else:
                        if e.lost_since_s is None:
                            e.lost_since_s = now_s
                            self._count("lost")
                            self._notices.append(("lost", key))
                        continue    # held: its reports stay, dead-reckoned
                else:
                    stale = stale  # another source is live: the stale ones go
            for src in stale:
                del e.kin[src]
            if not e.kin:
                e.lost_since_s = None
                if now_s - e.static_s > self.static_keep_s:
                    dead.append(key)
        for key in dead:
            self._drop(key)
            self._count("pruned")
        return len(dead)
