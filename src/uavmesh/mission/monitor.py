"""Live link statistics per aircraft from the stored rows (the fleet table of the live view).

Fed by the store's live feed (the commit thread), counted per aircraft by
:class:`~uavmesh.ground.linkcounts.LinkCounts` (as the live dashboard's fleet table counts);
the pacer reads its latency and queueing signals.
"""

from __future__ import annotations

import itertools
import statistics
import threading
from collections.abc import Sequence
from dataclasses import dataclass

from uavmesh.ground.linkcounts import LinkCounts
from uavmesh.ground.schema import Row

__all__ = ["LinkMonitor", "UavLink"]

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


class LinkMonitor:
    """Thread-safe counters per aircraft; :meth:`on_row` is a feed callback."""

    def __init__(self, hostnames: Sequence[str]) -> None:
        self._lock = threading.Lock()
        self._uavs = {h: LinkCounts() for h in hostnames}

    def on_row(self, row: Row) -> None:
        with self._lock:
            self._uavs.setdefault(row.uav, LinkCounts()).add(row)

    def latency(self, quantile: float = 25.0) -> float:
        """A guess at the radio's one-way latency (simulated s): the median over aircraft of
        a low quantile of their recent row delays (the rest is queueing on board); 0 before
        any row."""
        with self._lock:
            lows = [c.delay_quantile(quantile) for c in self._uavs.values()]
        known = [low for low in lows if low is not None]
        return float(statistics.median(known)) if known else 0.0

    def queueing(self, recent: int = 20) -> float:
        """Simulated seconds the newest rows waited beyond the radio's latency, for the worst
        aircraft: the median of its last ``recent`` delays minus a low quantile of all it
        keeps (what piles up anywhere between sensor and store: the pacer's ground signal)."""
        with self._lock:
            excess = [statistics.median(itertools.islice(reversed(c.delays), recent))
                      - (c.delay_quantile(25.0) or 0.0)
                      for c in self._uavs.values() if len(c.delays) >= recent]
        return float(max(excess, default=0.0))

    def snapshot(self) -> list[UavLink]:
        with self._lock:
            return [self._line(h, c) for h, c in self._uavs.items()]

    @staticmethod
    def _line(uav: str, c: LinkCounts) -> UavLink:
        p50, p95 = c.delay_quantiles()
        return UavLink(uav, c.packets, c.drops, c.last_heard, p50, p95)
