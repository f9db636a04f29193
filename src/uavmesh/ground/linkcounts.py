"""One aircraft's link counters, from the rows the store commits (its live feed).

Packets, drops (gaps in each topic's ``seq``, counted by the link layer's
:class:`~uavmesh.link.tracker.SeqTracker`), the time of the newest row and the delays of the
latest rows. The mission's pacer and the live dashboard's fleet table both count with it, so
they show the same numbers. Not locked: the owner holds its own lock.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from uavmesh.ground.schema import Row
from uavmesh.link.tracker import SeqTracker

__all__ = ["RECENT_DELAYS", "LinkCounts"]

RECENT_DELAYS = 400
"""How many of an aircraft's latest row delays are kept for the quantiles."""


@dataclass
class LinkCounts:
    packets: int = 0
    last_rx: float = -math.inf
    delays: deque[float] = field(default_factory=lambda: deque(maxlen=RECENT_DELAYS))
    trackers: dict[str, SeqTracker] = field(default_factory=dict)
    _sorted: np.ndarray | None = field(default=None, repr=False, compare=False)
    """The recent delays sorted, while no row came since (quantiles are read several times a
    second, per aircraft, by the pacer and the fleet table: one sort serves them all)."""

    def add(self, row: Row) -> None:
        tracker = self.trackers.get(row.topic)
        if tracker is None:
            tracker = self.trackers[row.topic] = SeqTracker(replay_window=math.inf)
        tracker.check(row.seq, row.t)
        self.packets += 1
        self.last_rx = max(self.last_rx, row.t_rx)
        self.delays.append(row.delay)
        self._sorted = None

    @property
    def drops(self) -> int:
        return sum(t.drops for t in self.trackers.values())

    @property
    def last_heard(self) -> float | None:
        """Reception time of the newest row; None before any."""
        return self.last_rx if math.isfinite(self.last_rx) else None

    def recent_delays(self) -> np.ndarray:
        return np.fromiter(self.delays, dtype=np.float64, count=len(self.delays))

    def delay_quantile(self, percent: float) -> float | None:
        """The ``percent``-th percentile of the recent delays (numpy's default, linear
        interpolation); None before any row."""
        if not self.delays:
            return None
        if self._sorted is None:
            self._sorted = np.sort(self.recent_delays())
        ordered = self._sorted
        at = percent / 100.0 * (ordered.size - 1)
        below = min(int(at), ordered.size - 1)
        above = min(below + 1, ordered.size - 1)
        low, high = float(ordered[below]), float(ordered[above])
        return low + (high - low) * (at - below)

    def delay_quantiles(self) -> tuple[float | None, float | None]:
        """Median and 95th percentile of the recent delays; (None, None) before any row."""
        return self.delay_quantile(50.0), self.delay_quantile(95.0)
