"""Timers that run on a :class:`~uavmesh.clock.Clock`, and the executor that fires them.

An :class:`Executor` fires every timer of one node in due-time order, either on its own
thread (:meth:`Executor.start`) or when asked (:meth:`Executor.run_due`) so that a simulation
can step many nodes in lock-step on one :class:`~uavmesh.clock.ManualClock`.
Callbacks should return quickly: a driver that blocks on a device reads it in its own thread.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from uavmesh.clock import Clock

log = logging.getLogger(__name__)

ErrorHandler = Callable[[BaseException], None]

MAX_CATCH_UP = 10
"""A timer this many periods behind or less fires each missed period; further behind it skips."""


@dataclass(eq=False)
class Timer:
    """A periodic (``period`` > 0) or one-shot (``period`` is None) callback on a clock."""

    period: float | None
    callback: Callable[[], None]
    due: float
    on_error: ErrorHandler | None = None
    cancelled: bool = False
    fired: int = 0
    _executor: Executor | None = field(default=None, repr=False)

    def cancel(self) -> None:
        """Stop the timer; a callback already running finishes."""
        self.cancelled = True
        if self._executor is not None:
            self._executor.wake()


class Executor:
    """Fires the timers of one node on ``clock``."""

    def __init__(self, clock: Clock, name: str = "uav") -> None:
        self.clock = clock
        self.name = name
        self._heap: list[tuple[float, int, Timer]] = []
        self._order = itertools.count()
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- creating timers -------------------------------------------------------------------

    def create_timer(
        self,
        period: float,
        callback: Callable[[], None],
        *,
        first: float | None = None,
        on_error: ErrorHandler | None = None,
    ) -> Timer:
        """Call ``callback`` every ``period`` seconds of clock time, first at ``first``.

        ``first`` defaults to one period from now (as ``rclpy`` timers do).
        """
        if not period > 0:
            raise ValueError(f"timer period must be > 0 s, got {period}")
        due = self.clock.now() + period if first is None else first
        return self._add(Timer(period, callback, due, on_error))

    def call_later(
        self, delay: float, callback: Callable[[], None], *, on_error: ErrorHandler | None = None
    ) -> Timer:
        """Call ``callback`` once, ``delay`` seconds of clock time from now."""
        return self._add(Timer(None, callback, self.clock.now() + max(0.0, delay), on_error))

    def _add(self, timer: Timer) -> Timer:
        timer._executor = self
        with self._lock:
            heapq.heappush(self._heap, (timer.due, next(self._order), timer))
        self.wake()
        return timer

    def wake(self) -> None:
        """Make the executor thread re-examine its timers."""
        self._wake.set()

    # -- firing ----------------------------------------------------------------------------

    def next_due(self) -> float | None:
        """Clock time of the next live timer, or None when there is none."""
        with self._lock:
            while self._heap and self._heap[0][2].cancelled:
                heapq.heappop(self._heap)
            return self._heap[0][0] if self._heap else None

    def _pop_due(self, now: float) -> Timer | None:
        with self._lock:
            while self._heap:
                due, _order, timer = self._heap[0]
                if timer.cancelled:
                    heapq.heappop(self._heap)
                    continue
                if due > now:
                    return None
                heapq.heappop(self._heap)
                return timer
            return None

    def _reschedule(self, timer: Timer, now: float) -> None:
        if timer.period is None or timer.cancelled:
            return
        timer.due += timer.period
        behind = int((now - timer.due) // timer.period) + 1 if timer.due <= now else 0
        if behind > MAX_CATCH_UP:  # far behind (a stalled host, a clock jump): skip, no burst
            timer.due += behind * timer.period
        with self._lock:
            heapq.heappush(self._heap, (timer.due, next(self._order), timer))

    def _fire(self, timer: Timer) -> None:
        timer.fired += 1
        try:
            timer.callback()
        except Exception as exc:  # a callback never takes the executor down
            if timer.on_error is not None:
                timer.on_error(exc)
            else:
                log.exception("%s: timer callback %r failed", self.name, timer.callback)

    def run_due(self, now: float | None = None) -> int:
        """Fire every timer due at or before ``now`` (default: the clock's now); the count."""
        limit = self.clock.now() if now is None else now
        count = 0
        while (timer := self._pop_due(limit)) is not None:
            self._fire(timer)
            self._reschedule(timer, limit)
            count += 1
        return count

    # -- own thread ------------------------------------------------------------------------

    def start(self) -> None:
        """Fire timers on a daemon thread until :meth:`stop`."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(
            target=self._loop, name=f"{self.name}-executor", daemon=True
        )
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.is_set():
            self._wake.clear()
            self.run_due()
            deadline = self.next_due()
            if self._stop.is_set():
                break
            if deadline is None:
                self._wake.wait()
            else:
                self.clock.sleep_until(deadline, self._wake)

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the thread (timers stay scheduled)."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                log.warning("%s: executor thread did not stop within %.1f s", self.name, timeout)
            self._thread = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()
