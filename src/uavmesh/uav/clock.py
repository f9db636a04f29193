"""Clocks: the node's notion of system time, injectable so a simulation can run faster.

Every part of the on-board runtime that reads or waits for time takes a :class:`Clock`:
:class:`SystemClock` on an aircraft, :class:`ScaledClock` for a simulation running N times
faster than real time, :class:`ManualClock` for a simulation (or test) that steps time itself.
Times are seconds since the Unix epoch (float), like ``time.time()``.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol, runtime_checkable


@runtime_checkable
class Clock(Protocol):
    """A source of system time that timers can wait on."""

    def now(self) -> float:
        """Current time, seconds since the Unix epoch."""
        ...

    def sleep_until(self, deadline: float, wake: threading.Event) -> None:
        """Return once ``now() >= deadline`` or ``wake`` is set (whichever comes first)."""
        ...


class SystemClock:
    """The host's wall clock (``time.time``)."""

    def now(self) -> float:
        return time.time()

    def sleep_until(self, deadline: float, wake: threading.Event) -> None:
        delay = deadline - self.now()
        if delay > 0:
            wake.wait(delay)

    def __repr__(self) -> str:
        return "SystemClock()"


class ScaledClock:
    """Simulated time running ``rate`` times faster than real time, starting at ``start``.

    One instance can be shared by many nodes: they then agree on the simulated time. The
    rate may change while it runs (:meth:`set_rate`: a mission slows down when the machine
    cannot keep up); simulated time stays continuous, and sleepers follow the new rate.
    """

    _MAX_WAIT_S = 0.05
    """Wall seconds a sleeper waits before it looks at the rate again."""

    def __init__(self, rate: float = 1.0, start: float | None = None) -> None:
        self._check(rate)
        self._lock = threading.Lock()
        self.rate = rate
        self._start = time.time() if start is None else start
        self._origin = time.monotonic()

    @staticmethod
    def _check(rate: float) -> None:
        if not rate > 0 or rate == float("inf"):
            raise ValueError(f"clock rate must be > 0 and finite, got {rate}")

    def now(self) -> float:
        with self._lock:
            return self._start + (time.monotonic() - self._origin) * self.rate

    def set_rate(self, rate: float) -> None:
        """Run ``rate`` times faster than real time from now on."""
        self._check(rate)
        with self._lock:
            wall = time.monotonic()
            self._start += (wall - self._origin) * self.rate
            self._origin = wall
            self.rate = rate

    def monotonic_at(self, t: float) -> float:
        """The ``time.monotonic()`` reading at which this clock reads ``t`` (at the rate now)."""
        with self._lock:
            return self._origin + (t - self._start) / self.rate

    def sleep_until(self, deadline: float, wake: threading.Event) -> None:
        while not wake.is_set():
            delay = deadline - self.now()
            if delay <= 0:
                return
            wake.wait(min(delay / self.rate, self._MAX_WAIT_S))

    def __repr__(self) -> str:
        return f"ScaledClock(rate={self.rate})"


class ManualClock:
    """Time that moves only when told to (:meth:`advance`, :meth:`set`).

    Threads waiting in :meth:`sleep_until` wake when the time reaches their deadline, so a
    threaded executor keeps working; :func:`uavmesh.uav.node.step_nodes` runs nodes in
    lock-step without threads for deterministic simulation.
    """

    def __init__(self, start: float = 1_700_000_000.0) -> None:
        self._now = start
        self._lock = threading.Lock()
        self._waiters: set[threading.Event] = set()

    def now(self) -> float:
        with self._lock:
            return self._now

    def set(self, when: float) -> None:
        """Move the time to ``when`` (never backwards)."""
        with self._lock:
            if when < self._now:
                raise ValueError(f"ManualClock cannot go back from {self._now} to {when}")
            self._now = when
            waiters = list(self._waiters)
        for event in waiters:
            event.set()

    def advance(self, seconds: float) -> None:
        """Move the time forward by ``seconds``."""
        if seconds < 0:
            raise ValueError("ManualClock.advance needs seconds >= 0")
        self.set(self.now() + seconds)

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
