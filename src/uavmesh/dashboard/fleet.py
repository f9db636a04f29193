"""The fleet table from the stored rows: packets, drops, last heard, recent delays, per UAV.

Fed by the store's live feed, so ``uavmesh ground`` and ``uavmesh mission`` show the same
numbers; the mission adds what only it knows (plan round, status) with :meth:`annotate`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavmesh.ground.schema import Row
from uavmesh.link.tracker import SeqTracker

RECENT_DELAYS = 400
SILENT_S = 5.0
"""An aircraft not heard from for this long shows as silent."""


@dataclass
class _Counts:
    packets: int = 0
    last_rx: float = -math.inf
    delays: deque[float] = field(default_factory=lambda: deque(maxlen=RECENT_DELAYS))
    trackers: dict[str, SeqTracker] = field(default_factory=dict)
    plan_round: int | None = None
    status: str | None = None

    @property
    def drops(self) -> int:
        return sum(t.drops for t in self.trackers.values())


class FleetTable:
    """Counters per aircraft (not locked: :class:`~uavmesh.dashboard.state.LiveState` is)."""

    def __init__(self) -> None:
        self._uavs: dict[str, _Counts] = {}

    def _counts(self, uav: str) -> _Counts:
        counts = self._uavs.get(uav)
        if counts is None:
            counts = self._uavs[uav] = _Counts()
        return counts

    def add(self, row: Row) -> None:
        counts = self._counts(row.uav)
        tracker = counts.trackers.get(row.topic)
        if tracker is None:
            tracker = counts.trackers[row.topic] = SeqTracker(replay_window=math.inf)
        tracker.check(row.seq, row.t)
        counts.packets += 1
        counts.last_rx = max(counts.last_rx, row.t_rx)
        counts.delays.append(row.delay)

    def annotate(self, uav: str, *, plan_round: int | None = None,
                 status: str | None = None) -> None:
        counts = self._counts(uav)
        if plan_round is not None:
            counts.plan_round = plan_round
        if status is not None:
            counts.status = status

    def lines(self, now: float) -> list[dict[str, Any]]:
        """One JSON-ready line per aircraft (delays and ``last_seen_s`` in seconds)."""
        out = []
        for uav, c in sorted(self._uavs.items()):
            p50 = p95 = None
            if c.delays:
                q50, q95 = np.percentile(np.fromiter(c.delays, dtype=np.float64), [50, 95])
                p50, p95 = float(q50), float(q95)
            seen = None if c.last_rx == -math.inf else max(0.0, now - c.last_rx)
            status = c.status or ("silent" if seen is None or seen > SILENT_S else "ok")
            out.append({"uav": uav, "last_seen_s": seen, "packets": c.packets,
                        "drops": c.drops, "delay_p50": p50, "delay_p95": p95,
                        "plan_round": c.plan_round, "status": status})
        return out
