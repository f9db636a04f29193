"""A node's status file (``uavmesh uav --status FILE``): what a supervisor on the same host
reads of a running node without a radio or a bus.

While the node runs the file is rewritten (atomically) every ``period_s`` wall seconds:
``{"hostname", "phase": "running", "time", "backlog_age", "sim": {x, y, psi, cell},
"plans_received", "last_round"}``;
``backlog_age`` is the transmitter's oldest waiting sample (node-clock seconds), what a
mission paces itself by. Before the node exists the CLI writes ``"phase": "ready"`` (radio
open, waiting for the shared clock); on exit the last record has ``"phase": "done"``, the
node's counters (``stats``), every plan that arrived (first arrival, system time) and the
simulation's ``record`` (trajectory, left the map, plan guard).
"""

from __future__ import annotations

import json
import logging
import os
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uavmesh.msgs import ROLL_PLAN_TYPE
from uavmesh.uav.bus import BusMessage
from uavmesh.uav.messages import time_seconds

if TYPE_CHECKING:
    from uavmesh.uav.node import UavNode

__all__ = ["PlanRecorder", "StatusWriter", "write_status"]

log = logging.getLogger(__name__)

STATUS_PERIOD_S = 0.1


def write_status(path: Path, doc: dict[str, Any]) -> None:
    """Replace ``path`` by ``doc`` as JSON, atomically."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc))
    os.replace(tmp, path)


class PlanRecorder:
    """The roll plans a node received, each at its first arrival (plans are sent repeatedly)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._seen: set[tuple[float, int, tuple[float, ...]]] = set()
        self.plans: list[dict[str, Any]] = []

    def on_message(self, message: BusMessage) -> None:
        msg = message.msg
        start, round_id = time_seconds(msg.header.stamp), int(msg.round_id)
        rolls = tuple(float(r) for r in msg.roll)
        with self._lock:
            if (start, round_id, rolls) in self._seen:
                return
            self._seen.add((start, round_id, rolls))
            self.plans.append({"arrived": message.stamp, "start": start, "dt": float(msg.dt),
                               "rolls": list(rolls), "round_id": round_id})

    def received(self) -> list[dict[str, Any]]:
        with self._lock:
            return list(self.plans)


class StatusWriter:
    """Writes ``node``'s status to ``path`` every ``period_s`` (a daemon thread)."""

    def __init__(self, node: UavNode, path: Path, period_s: float = STATUS_PERIOD_S) -> None:
        self.node = node
        self.path = path
        self.plans = PlanRecorder()
        node.bus.subscribe(None, self.plans.on_message, ROLL_PLAN_TYPE)
        self._period_s = period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="status", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _running(self) -> dict[str, Any]:
        node = self.node
        now = node.clock.now()
        tx = node.transmitter
        plans = self.plans.received()
        return {
            "hostname": node.hostname,
            "phase": "running",
            "time": now,
            "backlog_age": 0.0 if tx is None else tx.backlog_age(now),
            "sim": None if node.sim is None else node.sim.stats(),
            "plans_received": len(plans),
            "last_round": plans[-1]["round_id"] if plans else None,
        }

    def _run(self) -> None:
        while not self._stop.wait(self._period_s):
            try:
                write_status(self.path, self._running())
            except OSError as exc:
                log.warning("%s: cannot write the status %s: %s", self.node.hostname,
                            self.path, exc)

    def finish(self) -> None:
        """Stop the updates and write the final record (call after the node stopped)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        node = self.node
        doc = {**self._running(), "phase": "done", "stats": node.stats(),
               "plans": self.plans.received(),
               "record": None if node.sim is None else node.sim.record()}
        write_status(self.path, doc)
