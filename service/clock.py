"""Autopilot time: the service's clock follows the vehicle's, so a sped-up SITL is handled correctly.

The autopilot stamps GLOBAL_POSITION_INT, ATTITUDE and SYSTEM_TIME with ``time_boot_ms``.  Dead
reckoning, the decision cadence, hysteresis timers and setpoint streaming all run on that time, so
when a SITL runs 10-50x faster than the wall clock, the service simply ticks 10-50x as often in wall
terms (or as often as it can; missed cycles are counted, not queued).  Wall time is used only for
watchdogs and command timeouts (an unanswered link is a wall-time fact).

:class:`AutopilotClock` turns ``time_boot_ms`` into a *continuous* time ``now_s``: a reboot
(``time_boot_ms`` going backwards by more than a tolerance, to a fresh boot time, and continued by
``confirm_stamps`` stamps) starts a new epoch whose time continues from the last one, so every
consumer (guidance, own-ship) sees a non-decreasing clock and gets a ``reboot`` flag to reset its
state.  One stamp alone is never a reboot (issue 10, build 4: a single forged frame in the autopilot's
name stood the service down as "autopilot rebooted"), nor a burst of them while the old stream goes
on: the old stream must also have been silent ``confirm_wall_s`` (0.25 s of wall time; a reboot
takes seconds, and the autopilot streams stamps at 10-20 Hz); the stamps meanwhile are held
(``stats.reboot_stamps_held``), and a "reboot" the old stream then contradicts is counted
(``stats.reboots_refused``).  Small backward steps (messages stamped out of order) are ignored.

Monotonic and plausible (issue 10, finding 6): a stamp that jumps *forward* by more than the wall time
since the last stamp allows (``max_rate`` autopilot seconds per wall second, at least
``max_jump_s``), or backward to a boot time that does not look like a fresh boot (over
``reboot_max_boot_s`` or over half the last one), is rejected (``stats.jumps_rejected``) - one spoofed SYSTEM_TIME with
``time_boot_ms = 4e9`` no longer moves the clock 46 days.  If ``confirm_stamps`` consecutive stamps
continue the new time consistently while the old stream is silent ``confirm_wall_s``, it is real: a
new epoch starts (reported like a reboot).

Pure: no I/O, no sleeping; wall time is passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class ClockStats:
    samples: int = 0
    reboots: int = 0
    out_of_order: int = 0      # small backward steps, ignored
    invalid: int = 0           # negative / non-integer stamps
    jumps_rejected: int = 0    # implausible jumps (forward, or backward to a non-boot time)
    jumps_accepted: int = 0    # ... confirmed by the stamps that followed: a new epoch
    reboot_stamps_held: int = 0   # stamps of a reboot not yet confirmed (not used meanwhile)
    reboots_refused: int = 0      # a "reboot" the old stream contradicted (a forged or stray stamp)
    last_rejected_boot_s: float | None = None   # the last rejected stamp (for the logs)


class AutopilotClock:
    """Continuous autopilot time from ``time_boot_ms`` stamps.

    >>> c = AutopilotClock()
    >>> c.observe_boot_ms(1000, wall_s=0.0), c.now_s
    (False, 0.0)
    >>> c.observe_boot_ms(3000, wall_s=0.1), c.now_s
    (False, 2.0)
    >>> [c.observe_boot_ms(200 + 100 * i, wall_s=0.2 + 0.1 * i) for i in range(5)]   # reboot, confirmed
    [False, False, False, False, True]
    >>> c.now_s                                           # new epoch, time continues
    2.0
    """

    def __init__(self, reboot_tolerance_s: float = 1.0, rate_window_s: float = 2.0, *,
                 max_rate: float = 200.0, max_jump_s: float = 30.0, reboot_max_boot_s: float = 300.0,
                 confirm_stamps: int = 5, confirm_wall_s: float = 0.25) -> None:
        self.reboot_tolerance_s = float(reboot_tolerance_s)
        self.max_rate = float(max_rate)
        self.max_jump_s = float(max_jump_s)
        self.reboot_max_boot_s = float(reboot_max_boot_s)
        self.confirm_stamps = int(confirm_stamps)
        self.confirm_wall_s = float(confirm_wall_s)
        self._cand: tuple[float, float, int, bool] | None = None   # (boot_s, wall_s, count, reboot?)
        self.rate_window_s = float(rate_window_s)
        self.stats = ClockStats()
        self.epoch = 0                    # increments on every reboot
        self._boot0_s: float | None = None   # boot time of the first stamp of this epoch
        self._offset_s = 0.0              # continuous time at the start of this epoch
        self._last_boot_s: float | None = None
        self._now_s: float | None = None
        self.last_wall_s: float | None = None
        self._wall_of_last: float | None = None   # wall time of the last accepted stamp
        # speed-up estimate (autopilot seconds per wall second)
        self._rate_ref: tuple[float, float] | None = None  # (wall_s, now_s)
        self.rate = float("nan")

    @property
    def valid(self) -> bool:
        return self._now_s is not None

    @property
    def now_s(self) -> float | None:
        """Continuous autopilot time in seconds (None before the first stamp)."""
        return self._now_s

    @property
    def boot_s(self) -> float | None:
        """The autopilot's own time since boot (``time_boot_ms / 1000``) of the last stamp."""
        return self._last_boot_s

    def boot_ms_at(self, t_s: float) -> int:
        """``time_boot_ms`` of continuous time ``t_s`` in the current epoch (for outgoing stamps)."""
        if self._boot0_s is None:
            return 0
        return max(0, int(round((t_s - self._offset_s + self._boot0_s) * 1000.0)))

    def observe_boot_ms(self, time_boot_ms: int, wall_s: float) -> bool:
        """Feed one stamp; returns True if it started a new epoch (autopilot reboot)."""
        try:
            boot_s = float(time_boot_ms) / 1000.0
        except (TypeError, ValueError):
            self.stats.invalid += 1
            return False
        if not math.isfinite(boot_s) or boot_s < 0:
            self.stats.invalid += 1
            return False
        self.stats.samples += 1
        self.last_wall_s = wall_s
        if self._boot0_s is None:
            self._boot0_s = boot_s
            self._last_boot_s = boot_s
            self._now_s = 0.0
            self._rate_ref = (wall_s, 0.0)
            self._wall_of_last = wall_s
            return False
        assert self._last_boot_s is not None and self._now_s is not None
        last_wall = self._wall_of_last
        allowed = max(self.max_jump_s, (wall_s - last_wall) * self.max_rate) if last_wall is not None \
            else self.max_jump_s
        # 1. the stream of the current epoch (its stamps come first: a forger cannot take them over)
        if boot_s < self._last_boot_s and self._last_boot_s - boot_s <= self.reboot_tolerance_s:
            self.stats.out_of_order += 1
            return False
        if self._last_boot_s <= boot_s <= self._last_boot_s + allowed:
            if self._cand is not None and self._cand[3]:
                self.stats.reboots_refused += 1   # the old stream carries on: that "reboot" was not one
            self._cand = None
            self._wall_of_last = wall_s
            self._last_boot_s = boot_s
            self._now_s = self._offset_s + (boot_s - self._boot0_s)
            self._update_rate(wall_s)
            return False
        # 2. the stream of a candidate epoch (a reboot whose boot time has since passed half the
        #    old one is still that reboot), 3. else a new candidate
        c = self._cand
        if c is not None and 0.0 <= boot_s - c[0] <= max(self.max_jump_s, (wall_s - c[1]) * self.max_rate):
            return self._jump(boot_s, wall_s, reboot=c[3])
        fresh = boot_s < self._last_boot_s and boot_s <= min(self.reboot_max_boot_s, 0.5 * self._last_boot_s)
        return self._jump(boot_s, wall_s, reboot=fresh)   # a fresh boot, or a jump: confirm it

    def _new_epoch(self, boot_s: float, wall_s: float, reboot: bool) -> bool:
        """A new epoch continuing from the current continuous time (a reboot or a confirmed jump)."""
        if reboot:
            self.stats.reboots += 1
        self.epoch += 1
        self._offset_s = self._now_s
        self._boot0_s = boot_s
        self._last_boot_s = boot_s
        self._rate_ref = (wall_s, self._now_s)
        self._cand = None
        self._wall_of_last = wall_s
        return True

    def _jump(self, boot_s: float, wall_s: float, reboot: bool = False) -> bool:
        """An implausible stamp (or the first stamp of what looks like a reboot): not used, unless the
        ``confirm_stamps`` stamps from it on continue it (rising, at a plausible rate) while the old
        stream stays silent for ``confirm_wall_s`` of wall time - then a new epoch (a reboot, or a
        confirmed jump; both stand the service down).  Forged stamps, one or a burst, amid the real
        autopilot's stream cannot."""
        c = self._cand
        if c is not None and c[3] == reboot and \
                0.0 <= boot_s - c[0] <= max(self.max_jump_s, (wall_s - c[1]) * self.max_rate):
            # enough stamps, and the old stream silent for confirm_wall_s of wall time (a burst of
            # forged stamps between the real autopilot's is never enough: each real one resets it)
            quiet = self._wall_of_last is None or wall_s - self._wall_of_last >= self.confirm_wall_s
            if c[2] + 1 >= self.confirm_stamps and quiet:
                if not reboot:
                    self.stats.jumps_accepted += 1
                return self._new_epoch(boot_s, wall_s, reboot=reboot)
            self._cand = (boot_s, wall_s, c[2] + 1, reboot)
        else:
            if c is not None and c[3]:
                self.stats.reboots_refused += 1
            self._cand = (boot_s, wall_s, 1, reboot)
        if reboot:
            self.stats.reboot_stamps_held += 1
            return False
        self.stats.jumps_rejected += 1
        self.stats.last_rejected_boot_s = boot_s
        return False

    def _update_rate(self, wall_s: float) -> None:
        if self._rate_ref is None or self._now_s is None:
            return
        w0, t0 = self._rate_ref
        dw = wall_s - w0
        if dw >= self.rate_window_s:
            self.rate = (self._now_s - t0) / dw
            self._rate_ref = (wall_s, self._now_s)

    def wall_since_last(self, wall_s: float) -> float:
        """Wall seconds since the last stamp (inf before the first): the watchdog's view."""
        return float("inf") if self.last_wall_s is None else wall_s - self.last_wall_s


@dataclass
class CycleStats:
    ticks: int = 0
    skipped: int = 0        # whole periods that passed without a tick (service slower than SITL)
    resets: int = 0


class CycleScheduler:
    """Fires when autopilot time has advanced by ``period_s`` since the previous tick.

    Ticks stay on the period grid while the service keeps up; when it falls behind (a sped-up SITL
    outrunning decide()), missed periods are counted in ``stats.skipped`` and the grid jumps to now
    (no burst of catch-up cycles).

    >>> s = CycleScheduler(0.2)
    >>> [s.due(t) for t in (0.0, 0.1, 0.2, 0.25, 0.41)]
    [True, False, True, False, True]
    """

    def __init__(self, period_s: float) -> None:
        if not (period_s > 0):
            raise ValueError("period_s must be > 0")
        self.period_s = float(period_s)
        self._next_s: float | None = None
        self.stats = CycleStats()

    def reset(self) -> None:
        self._next_s = None
        self.stats.resets += 1

    def due(self, t_s: float | None) -> bool:
        if t_s is None:
            return False
        if self._next_s is None:
            self._next_s = t_s + self.period_s
            self.stats.ticks += 1
            return True
        eps = 1e-9
        if t_s + eps < self._next_s:
            return False
        behind = int((t_s + eps - self._next_s) // self.period_s)
        if behind >= 1:
            self.stats.skipped += behind
            self._next_s = t_s + self.period_s
        else:
            self._next_s += self.period_s
        self.stats.ticks += 1
        return True


__all__ = ["AutopilotClock", "CycleScheduler", "ClockStats", "CycleStats"]
