"""Which autopilot mode to believe: a mode change counts once the autopilot's heartbeat stream
confirms it (issue 10, build 4 / finding 4).

Without MAVLink signing anybody on the link can send a HEARTBEAT in the autopilot's name (sysid 1,
compid 1).  One such frame saying MANUAL used to stand the service down for good while the real
heartbeats went on saying GUIDED: the boat sat in GUIDED without setpoints.  Here a heartbeat whose
(mode, armed) differs from the believed one is a *candidate*; it is believed when no heartbeat
contradicts it (shows the believed state again) for ``confirm_s`` of autopilot time.  ArduPilot
sends HEARTBEAT at 1 Hz (and one at once on a mode change), so with ``confirm_s`` = 1.5 s at least one
real heartbeat always falls inside the window: a forged one is contradicted and dropped (counted
in ``stats.contradicted``), a real change (the operator's switch, a disarm) is believed 1.5 s after
its first heartbeat.  Meanwhile the service sends no mode commands (``suspect``: it never fights an
operator it has not yet believed) and keeps its setpoints (Rover ignores them outside GUIDED).

Changes the service itself asked for (the mode of its pending DO_SET_MODE) are believed at once, so
taking the helm and handing it back are not delayed; after an autopilot reboot (``reboot()``, from
the clock) the next state is believed at once too: a rebooted autopilot starts afresh.

Pure: heartbeats and time in, believed states out.
"""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_CONFIRM_S = 1.5


@dataclass
class ModeWatchStats:
    heartbeats: int = 0
    changes: int = 0              # believed changes (confirmed, expected or after a reboot)
    expected: int = 0             # ... to the mode the service asked for
    confirmed: int = 0            # ... by the stream (no contradiction for confirm_s)
    contradicted: int = 0         # candidates dropped: a later heartbeat showed the believed state
    commands_withheld: int = 0    # mode commands not sent while a candidate was pending (app)


class ModeWatch:
    """Believed ``(custom_mode, armed)`` of the autopilot from its heartbeat stream.

    >>> w = ModeWatch(1.5)
    >>> w.heartbeat(0.0, 15, True)            # the first heartbeat is believed at once
    (15, True)
    >>> w.heartbeat(0.3, 0, True) is None     # MANUAL: a candidate, not yet believed
    True
    >>> w.heartbeat(1.0, 15, True) is None    # GUIDED again: the candidate was forged
    True
    >>> w.stats.contradicted, w.believed
    (1, (15, True))
    """

    def __init__(self, confirm_s: float = DEFAULT_CONFIRM_S) -> None:
        self.confirm_s = float(confirm_s)
        self.believed: tuple[int, bool] | None = None
        self._cand: tuple[int, bool] | None = None
        self._cand_since_s: float | None = None
        self._fresh = False           # after a reboot: believe the next state at once
        self.stats = ModeWatchStats()

    @property
    def suspect(self) -> bool:
        """A change is pending confirmation: the service sends no mode commands meanwhile."""
        return self._cand is not None

    def heartbeat(self, t_s: float, custom_mode: int, armed: bool,
                  expected_mode: int | None = None) -> tuple[int, bool] | None:
        """One heartbeat of the pinned autopilot; returns the newly believed state, else None."""
        self.stats.heartbeats += 1
        state = (int(custom_mode), bool(armed))
        if self.believed is None or self._fresh:
            return self._believe(state)
        if state == self.believed:
            if self._cand is not None:
                self.stats.contradicted += 1
                self._cand = self._cand_since_s = None
            return None
        if expected_mode is not None and state[0] == expected_mode and state[1] == self.believed[1]:
            self.stats.expected += 1
            return self._believe(state)
        if self._cand != state:
            self._cand, self._cand_since_s = state, float(t_s)
        return self.tick(t_s)

    def tick(self, t_s: float) -> tuple[int, bool] | None:
        """Time passes (autopilot time): a candidate uncontradicted for ``confirm_s`` is believed."""
        if self._cand is None or self._cand_since_s is None:
            return None
        if t_s - self._cand_since_s >= self.confirm_s - 1e-9:
            self.stats.confirmed += 1
            return self._believe(self._cand)
        return None

    def reboot(self) -> tuple[int, bool] | None:
        """The autopilot rebooted: a pending candidate is its new state (returned), and the next
        heartbeat is believed at once."""
        if self._cand is not None:
            return self._believe(self._cand)
        self._fresh = True
        return None

    def _believe(self, state: tuple[int, bool]) -> tuple[int, bool]:
        if self.believed is not None and state != self.believed:
            self.stats.changes += 1
        self.believed = state
        self._cand = self._cand_since_s = None
        self._fresh = False
        return state


__all__ = ["ModeWatch", "ModeWatchStats", "DEFAULT_CONFIRM_S"]
