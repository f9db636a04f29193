"""Live link statistics per aircraft from the stored rows (the fleet table of the live view).

Fed by the store's live feed (the commit thread): packets, drops (gaps in each topic's
``seq``, counted by the link layer's :class:`~uavmesh.link.tracker.SeqTracker`), the time of
the newest row and the delays of the latest rows.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from uavmesh.ground.schema import Row
from uavmesh.link.tracker import SeqTracker

__all__ = ["LinkMonitor", "UavLink"]

RECENT_DELAYS = 400


@dataclass(frozen=True)
class UavLink:
    """One aircraft's line of the fleet table (delays in seconds; None before any row)."""

    uav: str
    packets: int
    drops: int
    last_rx: float | None
    delay_p50: float | None
    delay_p95: float | None

    @property
    def drop_rate(self) -> float:
        sent = self.packets + self.drops
        return 100.0 * self.drops / sent if sent else 0.0


@dataclass
class _Counts:
    packets: int = 0
    last_rx: float = -math.inf
    delays: deque[float] = field(default_factory=lambda: deque(maxlen=RECENT_DELAYS))
    trackers: dict[str, SeqTracker] = field(default_factory=dict)


class LinkMonitor:
    """Thread-safe counters per aircraft; :meth:`on_row` is a feed callback."""

    def __init__(self, hostnames: Sequence[str]) -> None:
        self._lock = threading.Lock()
        self._uavs = {h: _Counts() for h in hostnames}

    def on_row(self, row: Row) -> None:
        with self._lock:
            counts = self._uavs.get(row.uav)
            if counts is None:
                counts = self._uavs[row.uav] = _Counts()
            tracker = counts.trackers.get(row.topic)
            if tracker is None:
                tracker = counts.trackers[row.topic] = SeqTracker(replay_window=math.inf)
            tracker.check(row.seq, row.t)
            counts.packets += 1
            counts.last_rx = max(counts.last_rx, row.t_rx)
            counts.delays.append(row.delay)

    def latency(self, quantile: float = 25.0) -> float:
        """A guess at the radio's one-way latency (simulated s): the median over aircraft of
        a low quantile of their recent row delays (the rest is queueing on board); 0 before
        any row."""
        with self._lock:
            lows = [float(np.percentile(np.fromiter(c.delays, dtype=np.float64), quantile))
                    for c in self._uavs.values() if c.delays]
        return float(np.median(lows)) if lows else 0.0

    def queueing(self, recent: int = 20) -> float:
        """Simulated seconds the newest rows waited beyond the radio's latency, for the worst
        aircraft: the median of its last ``recent`` delays minus a low quantile of all it
        keeps (what piles up anywhere between sensor and store: the pacer's ground signal)."""
        with self._lock:
            delays = [np.fromiter(c.delays, dtype=np.float64) for c in self._uavs.values()
                      if len(c.delays) >= recent]
        return max((float(np.median(d[-recent:]) - np.percentile(d, 25.0)) for d in delays),
                   default=0.0)

    def snapshot(self) -> list[UavLink]:
        with self._lock:
            return [self._line(h, c) for h, c in self._uavs.items()]

    @staticmethod
    def _line(uav: str, c: _Counts) -> UavLink:
        drops = sum(t.drops for t in c.trackers.values())
        p50 = p95 = None
        if c.delays:
            q = np.percentile(np.fromiter(c.delays, dtype=np.float64), [50, 95])
            p50, p95 = float(q[0]), float(q[1])
        last = c.last_rx if math.isfinite(c.last_rx) else None
        return UavLink(uav, c.packets, drops, last, p50, p95)
