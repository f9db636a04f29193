"""LinkMonitor's queueing signal: what the pacer reads from the ground side."""

from __future__ import annotations

import pytest

from uavmesh.ground.schema import Row
from uavmesh.mission.monitor import LinkMonitor


def feed(monitor: LinkMonitor, uav: str, delays: list[float]) -> None:
    for seq, delay in enumerate(delays):
        t = float(seq)
        monitor.on_row(Row(uav, "wind", "x", t, t + delay, delay, seq, {}))


def test_steady_delays_are_no_queueing() -> None:
    monitor = LinkMonitor(["uav1"])
    feed(monitor, "uav1", [0.3] * 100)
    assert monitor.queueing() == pytest.approx(0.0)


def test_rows_arriving_later_than_the_link_explains_are_queueing_of_the_worst_uav() -> None:
    monitor = LinkMonitor(["uav1", "uav2"])
    feed(monitor, "uav1", [0.3] * 100)
    feed(monitor, "uav2", [0.3] * 80 + [1.5] * 20)  # its newest rows waited 1.2 s more
    assert monitor.queueing() == pytest.approx(1.2)


def test_too_few_rows_say_nothing() -> None:
    monitor = LinkMonitor(["uav1"])
    feed(monitor, "uav1", [5.0] * 5)
    assert monitor.queueing() == 0.0
