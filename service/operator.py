"""Telling the operator (issue 10, build 7): rate-limited STATUSTEXTs for what happens on the wire.

* **Rate limits** (:meth:`Notices.allow`): a text whose lead is in ``RATE_LIMITS_S`` is sent at most
  once per that interval of autopilot time; the ones held back are counted and summarised in the log
  when the next one goes out (``event=statustext_suppressed``).  A refused takeover, retried every
  ``guidance.engage_backoff_s`` while the threat lasts, is thus one CRITICAL a minute, not one every
  5 s.  Every other text (takeover, new threat, resume, operator, track lost) is sent each time.
* **Link** (:meth:`Notices.link_event`, :meth:`Notices.link_tick`): ``COLAV: autopilot link lost``
  (WARNING; it reaches a GCS that listens on the same network, or nobody) and ``COLAV: autopilot
  link back after 12 s`` (NOTICE), always as a pair: a flapping link (lost again within
  ``LINK_FLAP_S`` of "back") is told only if it then stays lost ``LINK_FLAP_S``, and its "back" only
  if its "lost" was told.  A reboot is reported by guidance (``COLAV: autopilot rebooted ...``),
  rate-limited as above.
* **GUIDED with nobody steering** (:meth:`Notices.unsteered`): after a stand-down the autopilot
  shows GUIDED again (the operator chose it, or a stand-down was wrong): the service does not take
  the helm back (the operator wins), but says once, CRITICAL, ``COLAV: GUIDED but not steering, take
  control`` - Rover in GUIDED without setpoints stops and holds, which is no place to be in an
  encounter (finding 4's end state).
* **Bursts of rejected input** (:meth:`Notices.rejections`): at most once a minute, when at least
  ``burst_min`` inputs were refused at any edge (``service.plausibility.rejections``) since the last
  notice: ``COLAV: 57 rejected: mavlink.unsigned`` (WARNING; the commonest reason) and one INFO log line
  with every reason (``event=rejected_inputs``).

Pure apart from logging: times come in (autopilot seconds for the limits, wall seconds for the link).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from service.guidance import SEVERITY_CRITICAL, SEVERITY_NOTICE, SEVERITY_WARNING, StatusText, _clip

log = logging.getLogger("usv_colav.operator")

RATE_LIMITS_S = {
    "COLAV: GUIDED refused": 60.0,
    "COLAV: autopilot rebooted": 30.0,
}
LINK_FLAP_S = 30.0       # a link lost again within this of "back" is told only if it stays lost that long
BURST_PERIOD_S = 60.0
BURST_MIN = 10
CHECK_PERIOD_S = 1.0


@dataclass
class NoticeStats:
    sent: int = 0
    suppressed: dict[str, int] = field(default_factory=dict)
    bursts: int = 0


class Notices:
    def __init__(self, limits: dict[str, float] | None = None, *, burst_min: int = BURST_MIN,
                 burst_period_s: float = BURST_PERIOD_S) -> None:
        self.limits = dict(RATE_LIMITS_S if limits is None else limits)
        self.burst_min = int(burst_min)
        self.burst_period_s = float(burst_period_s)
        self.stats = NoticeStats()
        self._last_sent: dict[str, float] = {}
        self._held: dict[str, int] = {}
        self._lost_wall: float | None = None
        self._lost_told = False
        self._back_wall: float | None = None
        self.link_flaps = 0
        self._rej_seen: dict[str, int] = {}
        self._rej_notice_s: float | None = None
        self._rej_check_s: float | None = None
        self._unsteered_told = False

    # -- rate limit -----------------------------------------------------------------------------------
    def _lead(self, text: str) -> str | None:
        for lead in self.limits:
            if text.startswith(lead):
                return lead
        return None

    def allow(self, text: str, now_s: float) -> bool:
        """May ``text`` go out now?  (False: held back and counted.)"""
        lead = self._lead(text)
        if lead is None:
            self.stats.sent += 1
            return True
        last = self._last_sent.get(lead)
        if last is not None and now_s - last < self.limits[lead]:
            self._held[lead] = self._held.get(lead, 0) + 1
            self.stats.suppressed[lead] = self.stats.suppressed.get(lead, 0) + 1
            return False
        held = self._held.pop(lead, 0)
        if held:
            log.info("event=statustext_suppressed text=%r count=%d over_s=%.0f", lead, held, now_s - last)
        self._last_sent[lead] = now_s
        self.stats.sent += 1
        return True

    # -- link -----------------------------------------------------------------------------------------
    def link_event(self, event: str, wall_s: float) -> list[StatusText]:
        if event == "lost":
            self._lost_wall = wall_s
            self._lost_told = False
            if self._back_wall is not None and wall_s - self._back_wall < LINK_FLAP_S:
                self.link_flaps += 1          # told later by link_tick if it stays lost
                return []
            self._lost_told = True
            return [StatusText("COLAV: autopilot link lost", SEVERITY_WARNING)]
        if event == "up" and self._lost_wall is not None:
            silent, told = wall_s - self._lost_wall, self._lost_told
            self._lost_wall, self._lost_told = None, False
            if not told:
                return []
            self._back_wall = wall_s
            return [StatusText(_clip(f"COLAV: autopilot link back after {silent:.0f} s"), SEVERITY_NOTICE)]
        return []

    def link_tick(self, wall_s: float) -> list[StatusText]:
        """A lost link not told yet (it flapped) is told once it has stayed lost ``LINK_FLAP_S``."""
        if self._lost_wall is not None and not self._lost_told and wall_s - self._lost_wall >= LINK_FLAP_S:
            self._lost_told = True
            return [StatusText("COLAV: autopilot link lost", SEVERITY_WARNING)]
        return []

    # -- GUIDED, but the service stood down -------------------------------------------------------------
    def unsteered(self, overridden: bool, in_guided: bool) -> list[StatusText]:
        """Once per episode of "stood down, and the autopilot is in GUIDED"."""
        if not (overridden and in_guided):
            self._unsteered_told = False
            return []
        if self._unsteered_told:
            return []
        self._unsteered_told = True
        return [StatusText("COLAV: GUIDED but not steering, take control", SEVERITY_CRITICAL)]

    # -- rejected input -------------------------------------------------------------------------------
    def rejections(self, totals: dict[str, int], now_s: float) -> list[StatusText]:
        """``totals``: every edge's refusals so far (``service.plausibility.rejections``)."""
        if self._rej_notice_s is not None and now_s - self._rej_notice_s < self.burst_period_s:
            return []
        new = {k: v - self._rej_seen.get(k, 0) for k, v in totals.items() if v > self._rej_seen.get(k, 0)}
        n = sum(new.values())
        if n < self.burst_min:
            return []
        self._rej_seen = dict(totals)
        self._rej_notice_s = now_s
        self.stats.bursts += 1
        top = max(new, key=new.get)
        log.info("event=rejected_inputs count=%d %s", n, " ".join(f"{k}={v}" for k, v in sorted(new.items())))
        return [StatusText(_clip(f"COLAV: {n} rejected: {top}"), SEVERITY_WARNING)]

    def check_due(self, now_s: float) -> bool:
        """True at most once per ``CHECK_PERIOD_S`` (the rejection totals are gathered that often)."""
        if self._rej_check_s is not None and now_s - self._rej_check_s < CHECK_PERIOD_S:
            return False
        self._rej_check_s = now_s
        return True


__all__ = ["Notices", "NoticeStats", "RATE_LIMITS_S"]
