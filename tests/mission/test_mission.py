"""Short missions end to end: emulated mesh, UAV nodes, ground station, planner, report.

Each mission flies 2 UAVs for 60 simulated seconds at x10 (a few seconds of wall time plus
start-up and the report). The default policy's (``lookahead``) mission runs through the Python
API (its running parts stay inspectable), the ``lawnmower`` one through the command line.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from uavmesh.cli import main
from uavmesh.ground import open_store
from uavmesh.mission.config import MissionConfig
from uavmesh.mission.result import MissionResult
from uavmesh.mission.runner import Mission
from uavmesh.mission.tracks import GeoFrame
from uavmesh.plan.belief import BeliefMap
from uavmesh.uav import parse_config
from uavmesh.uav.config import DEFAULT_ORIGIN
from uavmesh.world.sensors import GeoOrigin

pytestmark = pytest.mark.slow
pytest.importorskip("digi.xbee")

UAVS = ("uav1", "uav2")
TOPICS = {"gps/fix", "wind", "gas", "pth"}
SPEED = 10.0
DURATION = 60.0
SEED = 3
FIGURES = ("tracks", "wind", "plume", "delay_map", "progress")


def config(out: Path, **changes: Any) -> MissionConfig:
    return MissionConfig(uavs=2, duration_s=DURATION, speed=SPEED, seed=SEED, out_dir=out,
                         view="off", **changes)


@pytest.fixture(scope="module")
def default(tmp_path_factory: pytest.TempPathFactory) -> tuple[Mission, MissionResult]:
    mission = Mission(config(tmp_path_factory.mktemp("default")))
    return mission, mission.run()


@pytest.fixture(scope="module")
def lawnmower(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("lawnmower") / "run"
    code = main(["mission", "--uavs", "2", "--duration", str(DURATION), "--speed", str(SPEED),
                 "--seed", str(SEED), "--policy", "lawnmower", "--out", str(out), "--quiet"])
    assert code == 0
    return out


def received_track(db: str, uav: str) -> np.ndarray:
    frame = GeoFrame(GeoOrigin(*DEFAULT_ORIGIN))
    with open_store(db, create=False) as store:
        rows = store.query(uav=uav, topic="gps/fix")
    return np.array([(r.t, *frame.to_cells(r.fields["latitude"], r.fields["longitude"]))
                     for r in rows])


def test_every_uav_registers_and_stores_every_topic(default: tuple[Mission, MissionResult]) -> None:
    mission, result = default
    assert mission.live is not None
    for uav in UAVS:
        assert mission.live.station.session.address_of(uav) is not None
    with open_store(result.config.db, create=False) as store:
        streams = {(s.uav, s.topic) for s in store.streams()}
        assert streams == {(u, t) for u in UAVS for t in TOPICS}
        for uav in UAVS:
            assert len(store.query(uav=uav, topic="wind")) > 0.8 * DURATION * 2.0
    for u in result.uavs:
        assert u.drop_rate < 10.0 and u.delay_median is not None and u.delay_median < 2.0


def test_plans_are_delivered_and_followed(default: tuple[Mission, MissionResult]) -> None:
    _mission, result = default
    rounds = DURATION / result.config.round_s
    assert result.rounds >= 0.8 * rounds
    for u in result.uavs:
        assert u.plans_received is not None and u.plans_received >= 0.7 * rounds
        assert u.plans_sent >= u.plans_received
        assert u.plan_covered is not None and u.plan_covered > 0.7
        assert u.plan_followed is not None and u.plan_followed > 0.95
        assert u.off_map_steps == 0 and u.left_map_at is None


def test_the_measurements_remove_entropy(default: tuple[Mission, MissionResult]) -> None:
    mission, result = default
    assert mission.live is not None
    picture = mission.live.picture
    assert result.entropy_measured > 0.01
    # net of the decay, the map knows more than the prior left to decay for as long
    decayed = BeliefMap.from_preset(picture.preset, mission.live.picture.belief.confidence)
    decayed.set_confidence(_prior(result))
    for _ in range(picture.steps):
        decayed.decay()
    assert picture.belief.entropy() < decayed.entropy()
    gain = (decayed.entropy() - picture.belief.entropy()) / picture.initial_entropy
    assert result.information_gain == pytest.approx(gain) and gain > 0.005
    assert result.wind_rmse is not None and result.wind_rmse < 0.2
    history = mission.live.loop.history
    assert history[-1].entropy_measured > history[len(history) // 2].entropy_measured > 0


def _prior(result: MissionResult) -> np.ndarray:
    from uavmesh.mission.world import build_world
    from uavmesh.plan.presets import get_preset

    return build_world(get_preset(result.config.preset), result.config.uavs, SEED).prior


def test_the_report_and_the_files(default: tuple[Mission, MissionResult]) -> None:
    _mission, result = default
    out = result.out_dir
    report = (out / "report.md").read_text()
    assert "entropy removed" in report and "Table 2.3" in report
    for name in FIGURES:
        path = out / "figures" / f"{name}.png"
        assert f"figures/{name}.png" in report
        with Image.open(path) as image:
            image.verify()
        with Image.open(path) as image:
            assert image.size[0] > 300 and image.size[1] > 200
    summary = json.loads((out / "summary.json").read_text())
    assert summary["uavs"] == 2 and summary["policy"] == "lookahead" and summary["duration"] == 60
    assert summary["entropy_removed"] == pytest.approx(result.entropy_removed)
    assert summary["information_gain"] == pytest.approx(result.information_gain)
    assert "information gain" in report and summary["speed_achieved"] > 0
    assert sum(summary["pace_causes"].values()) == summary["pace_slowdowns"]
    walls = summary["round_wall_s"]
    assert 0 < walls["median"] <= walls["max"] and "ms of wall time (median)" in report
    assert set(summary["pace_causes"]) <= {"late rounds", "planning time", "ground queueing",
                                           "on-board backlog"}
    assert summary["plans"]["sent"] >= summary["plans"]["applied"] > 0
    resent = summary["plans"]["resent"]
    assert resent == result.plan_resends and f"{resent} plans were sent again" in report
    assert set(summary["per_uav"]) == set(UAVS)
    for key in ("wall_s", "wind_rmse", "entropy_measured"):
        assert math.isfinite(summary[key])
    for uav in UAVS:
        assert list((out / "flights" / uav).glob("*.mcap"))
        doc = tomllib.loads((out / "config" / f"{uav}.toml").read_text())
        assert parse_config(doc).hostname == uav
    assert (out / "mission.sqlite").stat().st_size > 0


def test_the_default_and_lawnmower_fly_different_tracks(
        default: tuple[Mission, MissionResult], lawnmower: Path) -> None:
    _mission, result = default
    summary = json.loads((lawnmower / "summary.json").read_text())
    assert summary["policy"] == "lawnmower" and (lawnmower / "report.md").is_file()
    assert all(u["plan_followed"] > 0.95 for u in summary["per_uav"].values())
    for uav in UAVS:
        a = received_track(result.config.db, uav)
        b = received_track(f"sqlite:///{lawnmower / 'mission.sqlite'}", uav)
        assert np.allclose(a[0, 1:], b[0, 1:], atol=2.0)  # the same start
        n = min(len(a), len(b))
        gap = np.hypot(*(a[:n, 1:] - b[:n, 1:]).T)
        assert gap[n // 2:].mean() > 3.0  # then apart: the plans flew them


def test_a_lost_uplink_keeps_every_aircraft_on_the_map(tmp_path: Path) -> None:
    cut = DURATION / 2
    mission = Mission(config(tmp_path / "cut", cut_uplink_at_s=cut))
    result = mission.run()
    assert mission.live is not None
    shape = mission.live.picture.preset.shape
    for uav, node in mission.live.fleet.nodes.items():
        states = list(node.sim.flight.trajectory)
        assert all(0 <= s.cell[0] < shape[0] and 0 <= s.cell[1] < shape[1] for s in states)
        assert node.sim.flight.left_map_at is None
        plans = mission.live.fleet.onboard[uav].received()
        assert plans, "plans flew before the cut"
        assert max(p.plan.start for p in plans) - mission.live.gps0 < cut + 5.0
        summary = result.uav(uav)
        assert summary.plan_covered is not None and summary.plan_covered < 0.6
    assert result.rounds >= 0.8 * DURATION / result.config.round_s  # it kept planning
