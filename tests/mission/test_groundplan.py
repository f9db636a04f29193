"""The planner on the ground station: ``[plan]`` / ``[map]`` resolved, errors named, one round
planned from rows on a stand-in station, and the ``ground.toml`` a mission writes."""

from __future__ import annotations

import math
import multiprocessing
import time
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from uavmesh.cli import main
from uavmesh.clock import ManualClock
from uavmesh.ground.config import GroundConfig, load_config
from uavmesh.ground.errors import GroundConfigError
from uavmesh.ground.schema import Row
from uavmesh.mission.config import MissionConfig
from uavmesh.mission.groundplan import StationPlanner, ground_document, plan_setup
from uavmesh.mission.loop import PLAN_TOPIC
from uavmesh.mission.picture import FIX_TYPE
from uavmesh.mission.planner import RoundPlanner
from uavmesh.mission.planworker import PlannerWorker
from uavmesh.mission.tomlout import dumps
from uavmesh.msgs import ROLL_PLAN_TYPE, load_typestore
from uavmesh.timescale import gps_to_unix, unix_to_gps

AREA = {"origin_latitude": 46.5, "origin_longitude": 6.5, "cell_m": 10.0, "width": 60,
        "height": 40}


def config(**sections: Any) -> GroundConfig:
    doc: dict[str, Any] = {"radio": {"port": "/dev/null"}, "map": AREA,
                           "plan": {"uavs": ["uav1", "uav2"]}}
    doc.update(sections)
    return GroundConfig.model_validate({k: v for k, v in doc.items() if v is not None})


def test_no_policy_no_plan() -> None:
    assert plan_setup(config()) is None


def test_the_setup_puts_the_preset_on_the_configured_map() -> None:
    setup = plan_setup(config(), "lawnmower")
    assert setup is not None and setup.policy == "lawnmower"
    assert setup.hostnames == ("uav1", "uav2") and setup.preset.shape == (60, 40)
    assert setup.settings.round_s == pytest.approx(2.0) and setup.settings.plan_copies == 2
    assert setup.frame.to_cells(46.5, 6.5) == pytest.approx((0.0, 0.0), abs=1e-9)
    lat, lon = setup.frame.to_geodetic(10.0, 0.0)
    assert lat == pytest.approx(46.5) and lon > 6.5  # x is east
    coarse = plan_setup(config(map={**AREA, "cell_m": 20.0}), "lawnmower")
    assert coarse is not None  # the same aircraft crosses half as many cells per second
    assert coarse.preset.speed == pytest.approx(setup.preset.speed / 2)
    assert coarse.frame.to_cells(*setup.frame.to_geodetic(10.0, 4.0)) == pytest.approx((5, 2))


@pytest.mark.parametrize(("ground", "policy", "key"), [
    (config(map=None), "lawnmower", "map"),
    (config(plan={"policy": "lawnmower"}), None, "plan.uavs"),
    (config(), "no-such-policy", "--plan"),
    (config(plan={"policy": "no-such-policy", "uavs": ["a"]}), None, "plan.policy"),
    (config(plan={"uavs": ["a"], "preset": "nope"}), "lawnmower", "plan.preset"),
])
def test_a_bad_plan_names_its_key(ground: GroundConfig, policy: str | None, key: str) -> None:
    with pytest.raises(GroundConfigError) as info:
        plan_setup(ground, policy)
    assert info.value.key == key


def test_the_command_exits_2_naming_the_key(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "ground.toml"
    path.write_text('[radio]\nport = "/dev/null"\n[plan]\nuavs = ["uav1"]\n')
    assert main(["ground", "--config", str(path), "--plan", "lawnmower"]) == 2
    assert "map: required section is missing" in capsys.readouterr().err
    area = "".join(f"{k} = {v}\n" for k, v in {**AREA, "width": -3}.items())
    path.write_text(f'[radio]\nport = "/dev/null"\n[map]\n{area}')
    assert main(["ground", "--config", str(path), "--plan", "lawnmower"]) == 2
    assert "map.width:" in capsys.readouterr().err
    assert main(["ground", "--replay", str(path), "--plan", "lawnmower"]) == 2
    assert "--plan runs on the live station" in capsys.readouterr().err


def test_a_station_that_cannot_start_ends_the_planners_worker(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    area = "".join(f"{k} = {v}\n" for k, v in AREA.items())
    path = tmp_path / "ground.toml"
    path.write_text(f'[radio]\nport = "{tmp_path / "no-such-radio"}"\n[map]\n{area}'
                    f'[plan]\nuavs = ["uav1"]\n[store]\ndb = "{tmp_path / "g.db"}"\n')
    before = set(multiprocessing.active_children())
    assert main(["ground", "--config", str(path), "--plan", "lawnmower"]) == 2
    assert "radio.port" in capsys.readouterr().err
    assert set(multiprocessing.active_children()) <= before  # the worker did not outlive it


class FakeStation:
    """What the planner sees of a ground station: it subscribes, and it sends."""

    def __init__(self) -> None:
        self.callbacks: list[Callable[[Row], None]] = []
        self.sent: list[tuple[str, str, str, Any]] = []
        self.closed = 0

    def subscribe(self, callback: Callable[[Row], None]) -> Any:
        self.callbacks.append(callback)
        station = self

        class Subscription:
            def close(self) -> None:
                station.closed += 1

        return Subscription()

    def send(self, uav_hostname: str, topic: str, type_name: str, msg: Any, *,
             on_status: Any = None) -> bool:
        self.sent.append((uav_hostname, topic, type_name, msg))
        return True

    def store(self, row: Row) -> None:
        for callback in self.callbacks:
            callback(row)


def test_the_station_planner_plans_from_the_stations_rows() -> None:
    gps0 = 1_400_000_000.0
    clock = ManualClock(gps_to_unix(gps0))  # stands still: the thread waits for round 0
    setup = plan_setup(config(), "lawnmower")
    assert setup is not None
    planner = StationPlanner(setup, load_typestore(), clock)
    assert isinstance(planner.planner, PlannerWorker)  # the search never holds the radio's GIL
    station = FakeStation()
    planner.start(station)
    try:
        assert len(station.callbacks) == 2  # the link monitor and the loop
        for k in range(8):  # uav1 flies east along y = 20, one cell per 0.5 s
            t = gps0 - 4.0 + 0.5 * k
            lat, lon = setup.frame.to_geodetic(20.0 + k, 20.0)
            station.store(Row("uav1", "gps/fix", FIX_TYPE, t, t + 0.1, 0.1, k,
                              {"latitude": lat, "longitude": lon, "altitude": 500.0}))
        assert planner.loop is not None
        record = planner.loop.run_round(gps0, gps0 + 1.0, 0)
    finally:
        planner.stop()
    assert station.closed == 2 and record.sent == ("uav1",)  # no fix from uav2: no plan
    assert [s[:3] for s in station.sent] == [("uav1", PLAN_TOPIC, ROLL_PLAN_TYPE)]  # once
    msg = station.sent[0][3]
    assert msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec == pytest.approx(gps0 + 1.0)
    assert len(msg.roll) == 10 and all(abs(r) <= math.radians(40.0) + 1e-9 for r in msg.roll)
    summary = planner.summary()
    assert summary["plans_sent"] == {"uav1": 1, "uav2": 0} and summary["error"] is None
    assert summary["rounds"] == 1 and summary["geofence_cuts"] == {"uav1": 0, "uav2": 0}
    assert planner.status_line() == "plan round 1 (late 0)"
    assert unix_to_gps(clock.now()) == pytest.approx(gps0)
    assert not multiprocessing.active_children()  # stop() ended the worker


def test_a_missions_ground_toml_runs_the_same_plan(tmp_path: Path) -> None:
    mission = MissionConfig(uavs=3, policy="lawnmower", out_dir=tmp_path, loiter_roll_deg=25.0)
    path = tmp_path / "ground.toml"
    path.write_text(dumps(ground_document(mission, (100, 50), "/dev/pts/9", 115200)))
    assert tomllib.loads(path.read_text())["plan"]["policy"] == "lawnmower"
    setup = plan_setup(load_config(path))
    assert setup is not None and setup.hostnames == ("uav1", "uav2", "uav3")
    assert setup.preset.shape == (100, 50) and setup.settings.loiter_roll_deg == 25.0
    lat, lon, _alt = mission.origin
    assert setup.frame.to_cells(lat, lon) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert load_config(path).store.db == mission.db


def test_the_station_planner_shows_its_map_belief_and_plans_in_the_live_views() -> None:
    from uavmesh.dashboard import LiveState

    gps0 = 1_400_000_000.0
    clock = ManualClock(gps_to_unix(gps0))
    setup = plan_setup(config(plan={"uavs": ["uav1", "uav2"], "process": False}), "lawnmower")
    assert setup is not None and not setup.process
    planner = StationPlanner(setup, load_typestore(), clock)
    assert isinstance(planner.planner, RoundPlanner)  # plan.process = false: on the thread
    station, live = FakeStation(), LiveState()
    planner.start(station, live)
    try:
        assert live.map_view()["grid"]["width"] == setup.preset.shape[0]
        assert live.parts(["belief"])["belief"] is not None  # the prior, announced at once
        for k in range(8):
            t = gps0 - 4.0 + 0.5 * k
            lat, lon = setup.frame.to_geodetic(20.0 + k, 20.0)
            station.store(Row("uav1", "gps/fix", FIX_TYPE, t, t + 0.1, 0.1, k,
                              {"latitude": lat, "longitude": lon, "altitude": 500.0}))
        assert planner.loop is not None
        planner.loop.run_round(gps0, gps0 + 1.0, 0)
        deadline = time.monotonic() + 10.0
        while "uav1" not in live.parts(["plans"])["plans"] and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        planner.stop()
    plans = live.parts(["plans", "progress"])
    assert list(plans["plans"]) == ["uav1"]  # uav2 sent no fix: no plan to draw
    assert plans["progress"]["rounds"] == 1
