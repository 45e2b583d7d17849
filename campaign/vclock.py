"""An asyncio event loop on a virtual clock: ``sleep()`` and timeouts cost no wall time.

The lockstep runner runs the *unchanged* asyncio service (its link's heartbeat and watchdog loops,
command timeouts, the decision task, the guidance ticker) against the plant with no sockets and no
real sleeps.  The loop's :meth:`time` is a virtual clock that stands still while callbacks run and
jumps to the next timer when nothing is ready, so every ``asyncio.sleep(x)`` / ``wait_for(.., x)``
takes ``x`` seconds of virtual time and no wall time; the order of events is exactly that of a real
loop whose callbacks take no time.

Only the selector is replaced: before advancing the clock it polls the real selector with a zero
timeout.  Work handed to a thread with ``run_in_executor`` (the service's ``decision.run_in_thread``)
holds the clock: while any is pending the loop blocks on the real selector (bounded by
``MAX_REAL_BLOCK_S`` per pass) instead of jumping ahead, so a decision on a worker thread takes no
virtual time, as an inline one.  A bare thread that calls ``call_soon_threadsafe`` still wakes the
loop, but the clock does not wait for it.

    loop = VirtualTimeLoop()
    try:
        loop.run_until_complete(main())
    finally:
        loop.close()
"""

from __future__ import annotations

import asyncio
import selectors

MAX_REAL_BLOCK_S = 1.0


class _VirtualSelector(selectors.BaseSelector):
    """Delegates registration to a real selector; ``select(timeout)`` advances the virtual clock."""

    def __init__(self, loop_clock: "VirtualTimeLoop | None" = None) -> None:
        self._real = selectors.DefaultSelector()
        self.clock: VirtualTimeLoop | None = loop_clock

    def register(self, fileobj, events, data=None):
        return self._real.register(fileobj, events, data)

    def unregister(self, fileobj):
        return self._real.unregister(fileobj)

    def modify(self, fileobj, events, data=None):
        return self._real.modify(fileobj, events, data)

    def get_map(self):
        return self._real.get_map()

    def get_key(self, fileobj):
        return self._real.get_key(fileobj)

    def close(self) -> None:
        self._real.close()

    def select(self, timeout=None):
        if timeout is not None and len(self._real.get_map()) <= 1:
            # nothing but the loop's own wake-up pipe is registered: no I/O can be pending (a thread's
            # call_soon_threadsafe queues its callback at once; the pipe only wakes a loop that
            # waits), so skip the zero-timeout poll: with callbacks ready (~4 % of a lockstep run),
            # and before advancing the clock to the next timer unless work on a thread holds it
            if timeout == 0:
                return []
            if self.clock is not None and not self.clock.threads_busy:
                self.clock.advance(timeout)
                return []
        events = self._real.select(0)
        if events or timeout == 0:
            return events
        if timeout is None:                       # nothing scheduled: only a thread can wake us
            return self._real.select(MAX_REAL_BLOCK_S)
        if self.clock is not None and self.clock.threads_busy:
            return self._real.select(min(timeout, MAX_REAL_BLOCK_S))
        if self.clock is not None:
            self.clock.advance(timeout)
        return []


class VirtualTimeLoop(asyncio.SelectorEventLoop):
    """A selector event loop whose ``time()`` is virtual (starts at ``start_s``)."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._vtime = float(start_s)
        sel = _VirtualSelector()
        super().__init__(selector=sel)
        sel.clock = self
        # timers due within this much of now run now: the clock jumps exactly to the next timer,
        # so floating-point rounding of "now + delay - now" must not leave it a hair short
        self._clock_resolution = 1e-9

    threads_busy = 0

    def time(self) -> float:
        return self._vtime

    def run_in_executor(self, executor, func, *args):
        fut = super().run_in_executor(executor, func, *args)
        self.threads_busy += 1
        fut.add_done_callback(self._thread_done)
        return fut

    def _thread_done(self, _fut) -> None:
        self.threads_busy -= 1

    def advance(self, dt_s: float) -> None:
        if dt_s > 0:
            self._vtime += dt_s


__all__ = ["VirtualTimeLoop"]
