"""Clocks: every part of uavmesh that reads or waits for time takes a :class:`Clock`.

:class:`SystemClock` (the host's wall clock, seconds since the Unix epoch) on an aircraft and
on the ground; :class:`MonotonicClock` where only intervals matter and a wall-clock step must
not disturb them (link timers, radio timeouts); :class:`ScaledClock` for a simulation running
``rate`` times faster than real time; :class:`ManualClock` for a simulation or test that steps
time itself. All are safe to share between threads.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Protocol, runtime_checkable

__all__ = ["Clock", "ManualClock", "MonotonicClock", "ScaledClock", "SystemClock"]


@runtime_checkable
class Clock(Protocol):
    """A source of time (seconds, float) that a thread can wait on."""

    def now(self) -> float:
        """The current time."""
        ...

    def sleep_until(self, deadline: float, wake: threading.Event) -> None:
        """Return once ``now() >= deadline`` or ``wake`` is set (whichever comes first)."""
        ...


class _RealClock:
    """A clock read from a host time source, running at ``rate`` times real time."""

    def __init__(self, source: Callable[[], float], rate: float = 1.0) -> None:
        if not rate > 0:
            raise ValueError(f"clock rate must be > 0, got {rate}")
        self._source = source
        self.rate = rate

    def now(self) -> float:
        return self._source()

    def sleep_until(self, deadline: float, wake: threading.Event) -> None:
        delay = (deadline - self.now()) / self.rate
        if delay > 0:
            wake.wait(delay)


class SystemClock(_RealClock):
    """The host's wall clock (``time.time``): seconds since the Unix epoch."""

    def __init__(self) -> None:
        super().__init__(time.time)

    def __repr__(self) -> str:
        return "SystemClock()"


class MonotonicClock(_RealClock):
    """The host's monotonic clock (``time.monotonic``): for intervals, immune to clock steps."""

    def __init__(self) -> None:
        super().__init__(time.monotonic)

    def __repr__(self) -> str:
        return "MonotonicClock()"


class ScaledClock(_RealClock):
    """Simulated Unix time running ``rate`` times faster than real time, from ``start``.

    ``start`` defaults to the system time at construction (or at :meth:`restart`). One
    instance can be shared by many nodes: they then agree on the simulated time. The rate
    may change while it runs (:meth:`set_rate`: a mission slows down when the machine cannot
    keep up); simulated time stays continuous and sleepers follow the new rate.
    """

    _MAX_WAIT_S = 0.05
    """Wall seconds a sleeper waits before it looks at the rate again."""

    def __init__(self, rate: float = 1.0, start: float | None = None) -> None:
        super().__init__(self._scaled, rate)
        self._check(rate)
        self._lock = threading.Lock()
        self._anchor = (0.0, 0.0, rate)
        self.restart(start)

    @staticmethod
    def _check(rate: float) -> None:
        if not 0 < rate < float("inf"):
            raise ValueError(f"clock rate must be > 0 and finite, got {rate}")

    def restart(self, start: float | None = None) -> None:
        """Run from ``start`` (default: the system time) from now on: for a clock handed out
        before the run it times begins."""
        # One tuple, swapped whole, so a concurrent reader never mixes old and new anchors.
        with self._lock:
            self._anchor = (time.time() if start is None else start, time.monotonic(), self.rate)

    def set_rate(self, rate: float) -> None:
        """Run ``rate`` times faster than real time from now on (no jump in the time)."""
        self._check(rate)
        with self._lock:
            start, origin, old = self._anchor
            wall = time.monotonic()
            self._anchor = (start + (wall - origin) * old, wall, rate)
            self.rate = rate

    @property
    def anchor(self) -> tuple[float, float, float]:
        """``(start, origin, rate)``: the clock reads ``start`` at ``time.monotonic() ==
        origin`` and runs ``rate`` times real time from there (to share it with another
        process on this host, whose monotonic clock is the same)."""
        return self._anchor

    def set_anchor(self, start: float, origin: float, rate: float) -> None:
        """Run as the clock whose :attr:`anchor` is ``(start, origin, rate)``."""
        self._check(rate)
        with self._lock:
            self._anchor = (start, origin, rate)
            self.rate = rate

    def monotonic_at(self, t: float) -> float:
        """The ``time.monotonic()`` reading at which this clock reads ``t`` (at today's rate)."""
        start, origin, rate = self._anchor
        return origin + (t - start) / rate

    def _scaled(self) -> float:
        start, origin, rate = self._anchor
        return start + (time.monotonic() - origin) * rate

    def sleep_until(self, deadline: float, wake: threading.Event) -> None:
        while not wake.is_set():
            delay = deadline - self.now()
            if delay <= 0:
                return
            wake.wait(min(delay / self.rate, self._MAX_WAIT_S))

    def __repr__(self) -> str:
        return f"ScaledClock(rate={self.rate})"


class ManualClock:
    """Time that moves only when told to (:meth:`advance`, :meth:`set`); never backwards.

    A thread waiting in :meth:`sleep_until` is woken by having its ``wake`` event set each
    time the clock moves; it returns then, whether or not its deadline was reached, and is
    expected to look at the time and wait again (as the executor's loop does). So pass an
    event the caller clears, not one that means "stop".
    """

    def __init__(self, start: float = 0.0) -> None:
        self._now = float(start)
        self._lock = threading.Lock()
        self._waiters: set[threading.Event] = set()

    def now(self) -> float:
        with self._lock:
            return self._now

    def set(self, when: float) -> None:
        """Move the time to ``when`` (never backwards) and wake the waiting threads."""
        with self._lock:
            if when < self._now:
                raise ValueError(f"ManualClock cannot go back from {self._now} to {when}")
            self._now = float(when)
            waiters = list(self._waiters)
        self._wake_all(waiters)

    def advance(self, seconds: float) -> float:
        """Move the time forward by ``seconds`` (>= 0), waking the waiting threads; the new time."""
        if seconds < 0:
            raise ValueError(f"ManualClock.advance needs seconds >= 0, got {seconds}")
        with self._lock:
            self._now += seconds
            when = self._now
            waiters = list(self._waiters)
        self._wake_all(waiters)
        return when

    @staticmethod
    def _wake_all(waiters: list[threading.Event]) -> None:
        for event in waiters:
            event.set()

    def sleep_until(self, deadline: float, wake: threading.Event) -> None:
        with self._lock:
            if self._now >= deadline:
                return
            self._waiters.add(wake)
        try:
            wake.wait()
        finally:
            with self._lock:
                self._waiters.discard(wake)

    def __repr__(self) -> str:
        return f"ManualClock(now={self._now})"
