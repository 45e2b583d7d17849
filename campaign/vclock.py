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
import contextvars
import functools
import heapq
import selectors
from asyncio import base_events, events, futures

MAX_REAL_BLOCK_S = 1.0


class _Handle(events.Handle):
    """``asyncio.Handle`` with the non-debug ``__init__`` / ``cancel`` inline (no ``get_debug()``
    call per handle; a loop in debug mode makes the stock handles)."""

    __slots__ = ()

    def __init__(self, callback, args, loop, context=None):
        self._context = contextvars.copy_context() if context is None else context
        self._loop = loop
        self._callback = callback
        self._args = args
        self._cancelled = False
        self._repr = None
        self._source_traceback = None

    def cancel(self):
        if not self._cancelled:
            self._cancelled = True
            self._callback = None
            self._args = None


class _TimerHandle(events.TimerHandle):
    """``asyncio.TimerHandle``, likewise (the same ordering: ``__lt__`` on ``when``)."""

    __slots__ = ()

    def __lt__(self, other):         # (only timers are on the loop's heap)
        return self._when < other._when

    def __init__(self, when, callback, args, loop, context=None):
        self._context = contextvars.copy_context() if context is None else context
        self._loop = loop
        self._callback = callback
        self._args = args
        self._cancelled = False
        self._repr = None
        self._source_traceback = None
        self._when = when
        self._scheduled = False

    def cancel(self):
        if not self._cancelled:
            if self._scheduled:
                self._loop._timer_cancelled_count += 1
            self._cancelled = True
            self._callback = None
            self._args = None


class _VirtualSelector(selectors.BaseSelector):
    """Delegates registration to a real selector; ``select(timeout)`` advances the virtual clock."""

    def __init__(self, loop_clock: "VirtualTimeLoop | None" = None) -> None:
        self._real = selectors.DefaultSelector()
        self.clock: VirtualTimeLoop | None = loop_clock
        #: nothing but (at most) the loop's own wake-up pipe is registered (kept by (un)register)
        self.idle = True

    def register(self, fileobj, events, data=None):
        try:
            return self._real.register(fileobj, events, data)
        finally:
            self.idle = len(self._real.get_map()) <= 1

    def unregister(self, fileobj):
        try:
            return self._real.unregister(fileobj)
        finally:
            self.idle = len(self._real.get_map()) <= 1

    def modify(self, fileobj, events, data=None):
        return self._real.modify(fileobj, events, data)

    def get_map(self):
        return self._real.get_map()

    def get_key(self, fileobj):
        return self._real.get_key(fileobj)

    def close(self) -> None:
        self._real.close()

    def select(self, timeout=None):
        if timeout is not None and self.idle:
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
        # BaseEventLoop.create_future's ``futures.Future(loop=self)`` without its Python frame (every sleep)
        self.create_future = functools.partial(futures.Future, loop=self)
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

    # -- the stock loop's scheduling, without its per-call debug checks (a loop in debug mode, or a
    # closed one, takes the stock path: its checks and errors).  The same handles in the same order:
    # timers on the same heap, ``when`` = ``time() + delay`` as the stock ``call_later`` computes it.
    def call_soon(self, callback, *args, context=None):
        if self._debug or self._closed:
            return super().call_soon(callback, *args, context=context)
        handle = _Handle(callback, args, self, context)
        self._ready.append(handle)
        return handle

    def call_at(self, when, callback, *args, context=None):
        if when is None or self._debug or self._closed:
            return super().call_at(when, callback, *args, context=context)
        timer = _TimerHandle(when, callback, args, self, context)
        heapq.heappush(self._scheduled, timer)
        timer._scheduled = True
        return timer

    def call_later(self, delay, callback, *args, context=None):
        if delay is None or self._debug or self._closed:
            return super().call_later(delay, callback, *args, context=context)
        timer = _TimerHandle(self._vtime + delay, callback, args, self, context)
        heapq.heappush(self._scheduled, timer)
        timer._scheduled = True
        return timer

    def _run_once(self) -> None:
        """``BaseEventLoop._run_once`` (Python 3.11) step for step, with the debug branch and the
        empty event list's processing left out (debug mode: the stock one)."""
        if self._debug:
            return super()._run_once()
        sched = self._scheduled
        n_sched = len(sched)
        if (n_sched > base_events._MIN_SCHEDULED_TIMER_HANDLES and self._timer_cancelled_count / n_sched
                > base_events._MIN_CANCELLED_TIMER_HANDLES_FRACTION):
            keep = []
            for handle in sched:
                if handle._cancelled:
                    handle._scheduled = False
                else:
                    keep.append(handle)
            heapq.heapify(keep)
            self._scheduled = sched = keep
            self._timer_cancelled_count = 0
        else:
            while sched and sched[0]._cancelled:
                self._timer_cancelled_count -= 1
                handle = heapq.heappop(sched)
                handle._scheduled = False
        ready = self._ready
        timeout = None
        if ready or self._stopping:
            timeout = 0
        elif sched:
            timeout = min(max(0, sched[0]._when - self._vtime), base_events.MAXIMUM_SELECT_TIMEOUT)
        sel = self._selector
        if timeout is not None and sel.idle and (timeout == 0 or not self.threads_busy):
            # _VirtualSelector.select's first branch inline: no I/O can be pending; advance the clock
            # to the next timer (nothing to do with callbacks ready)
            if timeout > 0:
                self._vtime += timeout
        else:
            event_list = sel.select(timeout)
            if event_list:
                self._process_events(event_list)
            event_list = None
        end_time = self._vtime + self._clock_resolution
        while sched:
            handle = sched[0]
            if handle._when >= end_time:
                break
            handle = heapq.heappop(sched)
            handle._scheduled = False
            ready.append(handle)
        popleft = ready.popleft
        for _ in range(len(ready)):
            handle = popleft()
            if handle._cancelled:
                continue
            handle._run()
        handle = None


__all__ = ["VirtualTimeLoop"]
