"""What a mission pushes into the live views (``--dashboard``, ``--foxglove``).

The rows come from the store's feed, as in ``uavmesh ground``; on top, from the mission loop's
thread and at most every :data:`PUBLISH_INTERVAL_S` of wall time: the belief map and each
aircraft's current plan (the path its rolls fly from the pose the round was planned from)
after every round, the fleet's status, and the progress (information gain, wind RMSE).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from uavmesh.dashboard import LiveSink, MapGrid
from uavmesh.mission.loop import PlannerLoop
from uavmesh.mission.picture import GroundPicture
from uavmesh.plan.aircraft import Aircraft
from uavmesh.timescale import unix_to_gps

__all__ = ["LivePublisher"]

PUBLISH_INTERVAL_S = 0.5


class LivePublisher:
    """Pushes one mission's picture into ``sink`` (see the module docstring)."""

    def __init__(self, sink: LiveSink, picture: GroundPicture, loop: PlannerLoop,
                 clock: Any, gps0: float) -> None:
        self.sink = sink
        self.picture = picture
        self.loop = loop
        self.clock = clock
        self.gps0 = gps0
        self._rounds = -1
        self._last = -float("inf")

    def start(self, store: Any) -> Any:
        """Announce the map; return the feed subscription (close it at the end)."""
        self.announce()
        return store.feed.subscribe(self.sink.on_row)

    def announce(self) -> None:
        """The clock, the map and the prior belief (where the rows already reach the sink:
        ``uavmesh ground``'s views follow the store themselves)."""
        shape = self.picture.preset.shape
        self.sink.set_clock(lambda: unix_to_gps(self.clock.now()))
        self.sink.set_map(MapGrid(shape[0], shape[1], cell_m=self.picture.frame.cell_m,
                                  to_cells=self.picture.frame.to_cells))
        self.sink.set_belief(np.array(self.picture.belief.confidence))

    def tick(self, statuses: Mapping[str, str], progress: Mapping[str, float | None],
             *, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last < PUBLISH_INTERVAL_S:
            return
        self._last = now
        for uav, status in statuses.items():
            self.sink.annotate(uav, status=status)
        self.sink.set_progress(progress)
        rounds = list(self.loop.rounds)
        if len(rounds) != self._rounds:
            self._rounds = len(rounds)
            self.sink.set_belief(np.array(self.picture.belief.confidence))
            if rounds:
                self._plans(rounds[-1])

    def _plans(self, record: Any) -> None:
        preset = self.picture.preset
        for hostname, pose in zip(self.loop.hostnames, record.poses, strict=False):
            plans = [p for p in self.loop.logs[hostname].plans if p.round_id == record.round_id]
            if pose is None or not plans:
                continue
            craft = Aircraft(pose.x, pose.y, pose.psi, preset.speed, preset.gravity)
            self.sink.set_plan(hostname, record.round_id, _fly(craft, plans[-1].rolls,
                                                               plans[-1].dt))


def _fly(craft: Aircraft, rolls: Sequence[float], dt: float) -> list[tuple[float, float]]:
    path = [(craft.x, craft.y)]
    for roll in rolls:
        craft.step(roll, dt)
        path.append((craft.x, craft.y))
    return path
