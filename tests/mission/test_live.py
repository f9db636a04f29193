"""What a mission pushes into the live views: map, belief, plans after each round, progress."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np

from uavmesh.dashboard import LiveState
from uavmesh.mission.live import LivePublisher
from uavmesh.mission.predict import Pose
from uavmesh.sim import Plan


class FakeFeed:
    def __init__(self) -> None:
        self.callbacks: list[Any] = []

    def subscribe(self, callback: Any) -> str:
        self.callbacks.append(callback)
        return "subscription"


def publisher(state: LiveState) -> tuple[LivePublisher, Any]:
    preset = SimpleNamespace(shape=(50, 30), speed=2.0, gravity=9.81)
    picture = SimpleNamespace(preset=preset, frame=SimpleNamespace(cell_m=10.0,
                                                                   to_cells=lambda a, b: (a, b)),
                              belief=SimpleNamespace(confidence=np.full((50, 30), 0.5)))
    loop = SimpleNamespace(hostnames=("uav1", "uav2"), rounds=[],
                           logs={"uav1": SimpleNamespace(plans=[]),
                                 "uav2": SimpleNamespace(plans=[])})
    clock = SimpleNamespace(now=lambda: 1_000_000_000.0)
    return LivePublisher(state, picture, loop, clock, 0.0), loop  # type: ignore[arg-type]


def test_the_map_and_the_belief_go_out_at_the_start() -> None:
    state = LiveState()
    pub, _loop = publisher(state)
    feed = FakeFeed()
    assert pub.start(SimpleNamespace(feed=feed)) == "subscription"
    assert feed.callbacks == [state.on_row]
    grid = state.map_view()["grid"]
    assert (grid["width"], grid["height"], grid["cell_m"]) == (50, 30, 10.0)
    assert state.parts(["belief"])["belief"] is not None


def test_each_round_publishes_the_path_its_rolls_fly() -> None:
    state = LiveState()
    pub, loop = publisher(state)
    pub.tick({"uav1": "ok"}, {"information_gain": 0.1, "wind_rmse": math.nan})
    assert state.parts(["plans"])["plans"] == {}
    assert state.parts(["progress"])["progress"] == {"information_gain": 0.1, "wind_rmse": None}
    loop.logs["uav1"].plans.append(Plan(10.0, 0.2, (0.0,) * 10, 4))
    loop.rounds.append(SimpleNamespace(round_id=4, poses=(Pose(10.0, 5.0, 7.0, 0.0), None)))
    pub.tick({"uav1": "OFF MAP"}, {}, force=True)
    plans = state.parts(["plans"])["plans"]
    assert set(plans) == {"uav1"} and plans["uav1"]["round"] == 4
    path = plans["uav1"]["path"]
    assert len(path) == 11 and path[0] == [5.0, 7.0]
    assert abs(path[-1][0] - (5.0 + 10 * 0.2 * 2.0)) < 1e-9 and path[-1][1] == 7.0  # east
    line = state.fleet()[0]
    assert line["plan_round"] == 4 and line["status"] == "OFF MAP"


def test_ticks_are_rate_limited() -> None:
    state = LiveState()
    pub, _loop = publisher(state)
    pub.tick({}, {"rounds": 1})
    pub.tick({}, {"rounds": 2})
    assert state.parts(["progress"])["progress"] == {"rounds": 1}
