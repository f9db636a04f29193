"""The fleet table from the stored rows: packets, drops, last heard, recent delays, per UAV.

Fed by the store's live feed, so ``uavmesh ground`` and ``uavmesh mission`` show the same
numbers; the mission adds what only it knows (plan round, status) with :meth:`annotate`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from uavmesh.ground.linkcounts import LinkCounts
from uavmesh.ground.schema import Row

SILENT_S = 5.0
"""An aircraft not heard from for this long shows as silent."""


@dataclass
class _Line:
    link: LinkCounts = field(default_factory=LinkCounts)
    plan_round: int | None = None
    status: str | None = None


class FleetTable:
    """Counters per aircraft (not locked: :class:`~uavmesh.dashboard.state.LiveState` is)."""

    def __init__(self) -> None:
        self._uavs: dict[str, _Line] = {}

    def _line(self, uav: str) -> _Line:
        line = self._uavs.get(uav)
        if line is None:
            line = self._uavs[uav] = _Line()
        return line

    def add(self, row: Row) -> None:
        self._line(row.uav).link.add(row)

    def annotate(self, uav: str, *, plan_round: int | None = None,
                 status: str | None = None) -> None:
        line = self._line(uav)
        if plan_round is not None:
            line.plan_round = plan_round
        if status is not None:
            line.status = status

    def lines(self, now: float) -> list[dict[str, Any]]:
        """One JSON-ready line per aircraft (delays and ``last_seen_s`` in seconds)."""
        out = []
        for uav, line in sorted(self._uavs.items()):
            link = line.link
            p50, p95 = link.delay_quantiles()
            heard = link.last_heard
            seen = None if heard is None else max(0.0, now - heard)
            status = line.status or ("silent" if seen is None or seen > SILENT_S else "ok")
            out.append({"uav": uav, "last_seen_s": seen, "packets": link.packets,
                        "drops": link.drops, "delay_p50": p50, "delay_p95": p95,
                        "plan_round": line.plan_round, "status": status})
        return out
