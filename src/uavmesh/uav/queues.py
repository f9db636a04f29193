"""Bounded per-topic transmit queues (drop-oldest) with counters and an optional rate limit.

A dead radio never blocks a sensor or grows memory: each topic holds at most ``maxlen``
samples and a new sample pushes out the oldest one (counted in ``dropped``).
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

T = TypeVar("T")

_RATE_TOLERANCE = 0.02
"""A sample this fraction of a period early still passes the rate limit (timer jitter)."""


@dataclass
class QueueStats:
    """Counters of one topic queue."""

    offered: int = 0
    enqueued: int = 0
    dropped: int = 0
    rate_limited: int = 0
    taken: int = 0
    depth: int = 0
    high_water: int = 0


class TopicQueue(Generic[T]):
    """A bounded FIFO of samples of one topic. Thread-safe."""

    def __init__(self, maxlen: int, rate_hz: float | None = None) -> None:
        if maxlen < 1:
            raise ValueError("a topic queue holds at least one sample")
        self.maxlen = maxlen
        self.rate_hz = rate_hz
        self._items: deque[T] = deque()
        self._lock = threading.Lock()
        self._last_accepted: float | None = None
        self.stats = QueueStats()

    def offer(self, item: T, sample_time: float) -> bool:
        """Queue ``item``; False when the rate limit refused it. Never blocks."""
        with self._lock:
            self.stats.offered += 1
            if not self._rate_ok(sample_time):
                self.stats.rate_limited += 1
                return False
            self._last_accepted = sample_time
            if len(self._items) >= self.maxlen:
                self._items.popleft()
                self.stats.dropped += 1
            self._items.append(item)
            self.stats.enqueued += 1
            self.stats.depth = len(self._items)
            self.stats.high_water = max(self.stats.high_water, self.stats.depth)
            return True

    def _rate_ok(self, sample_time: float) -> bool:
        if self.rate_hz is None or self._last_accepted is None:
            return True
        period = 1.0 / self.rate_hz
        elapsed = sample_time - self._last_accepted
        return elapsed < 0 or elapsed >= period * (1.0 - _RATE_TOLERANCE)

    def take(self) -> T | None:
        """The oldest sample, or None when empty."""
        with self._lock:
            if not self._items:
                return None
            self.stats.taken += 1
            item = self._items.popleft()
            self.stats.depth = len(self._items)
            return item

    def peek(self) -> T | None:
        """The oldest sample, left in the queue; None when empty."""
        with self._lock:
            return self._items[0] if self._items else None

    def __len__(self) -> int:
        with self._lock:
            return len(self._items)

    def clear(self) -> int:
        """Drop everything queued; returns how many were dropped."""
        with self._lock:
            count = len(self._items)
            self._items.clear()
            self.stats.dropped += count
            self.stats.depth = 0
            return count
