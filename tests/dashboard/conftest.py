"""Fixtures of the dashboard tests: a SQLite store whose live feed drives a dashboard."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from uavmesh.codec import Layout, compile_layout
from uavmesh.dashboard import Dashboard, parse_listen
from uavmesh.ground.schema import Sample
from uavmesh.ground.store import Store, open_store
from uavmesh.msgs import load_typestore

T0 = 1_400_000_000.0
"""A GPS time for the samples (2024)."""


@pytest.fixture(scope="session")
def typestore() -> Any:
    return load_typestore()


@pytest.fixture(scope="session")
def pth(typestore: Any) -> Layout:
    return compile_layout(typestore, "environ_msgs/msg/Pth")


@pytest.fixture(scope="session")
def navsatfix(typestore: Any) -> Layout:
    return compile_layout(typestore, "sensor_msgs/msg/NavSatFix")


@pytest.fixture
def store(tmp_path: Path) -> Iterator[Store]:
    with open_store(f"sqlite:///{tmp_path / 'store.sqlite'}") as opened:
        yield opened


@pytest.fixture
def dashboard(store: Store) -> Iterator[Dashboard]:
    """A dashboard on a free loopback port, fed by ``store``'s live feed."""
    with Dashboard(parse_listen("127.0.0.1:0"), store=store) as board, \
            store.feed.subscribe(board.state.on_row):
        yield board


class Samples:
    """Builds samples with increasing ``seq`` per stream."""

    def __init__(self, pth: Layout, navsatfix: Layout) -> None:
        self.pth = pth
        self.navsatfix = navsatfix
        self._seq: dict[tuple[str, str], itertools.count[int]] = {}

    def _next(self, uav: str, topic: str) -> int:
        return next(self._seq.setdefault((uav, topic), itertools.count())) % 256

    def pth_sample(self, uav: str, t: float, pressure: float = 1000.0,
                   delay: float = 0.05) -> Sample:
        return Sample(self.pth, uav, "pth", t, t + delay, self._next(uav, "pth"),
                      (7, pressure, 20.0, 50.0))

    def fix(self, uav: str, t: float, lat: float, lon: float, delay: float = 0.05) -> Sample:
        values = (0, 1, lat, lon, 100.0, *([0.0] * 9), 0)
        return Sample(self.navsatfix, uav, "gps", t, t + delay, self._next(uav, "gps"), values)


@pytest.fixture
def samples(pth: Layout, navsatfix: Layout) -> Samples:
    return Samples(pth, navsatfix)
