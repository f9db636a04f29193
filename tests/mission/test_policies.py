"""The mission flies any registered policy, or a trained policy directory, by name."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.plan.throwaway import STEADY_ROLL, steady_registered
from uavmesh.cli import main
from uavmesh.mission.config import MissionConfig
from uavmesh.mission.errors import MissionConfigError
from uavmesh.mission.planner import RoundInput, RoundPlanner
from uavmesh.mission.predict import Pose
from uavmesh.plan.belief import BeliefMap
from uavmesh.plan.errors import PolicyError
from uavmesh.plan.presets import get_preset
from uavmesh.plan.registry import PolicySpec, build_policy, policy_names, resolve_policy
from uavmesh.plan.shipped import shipped_policy_dir

PRESET = get_preset("uavmesh")


@pytest.fixture
def steady() -> Iterator[list[PolicySpec]]:
    with steady_registered() as specs:
        yield specs


def _help(command: str, capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit):
        main([command, "--help"])
    return capsys.readouterr().out


def test_a_registered_policy_is_in_every_cli_and_the_mission_config(
    steady: list[PolicySpec], capsys: pytest.CaptureFixture[str]
) -> None:
    assert "steady" in policy_names() and "steady" in policy_names(mission=True)
    assert "steady" in _help("evaluate", capsys)
    assert "steady" in _help("mission", capsys)
    assert MissionConfig(policy="steady").policy == "steady"


def test_an_unregistered_policy_is_gone(capsys: pytest.CaptureFixture[str]) -> None:
    assert "steady" not in policy_names()
    assert "steady" not in _help("mission", capsys)
    with pytest.raises(MissionConfigError, match=r"unknown policy 'steady'.*greedy"):
        MissionConfig(policy="steady")


def test_the_mission_plans_a_registered_policy(steady: list[PolicySpec]) -> None:
    planner = RoundPlanner(PRESET, 2, "steady", seed=3)
    belief = BeliefMap.from_preset(PRESET, np.full(PRESET.shape, 0.6))
    poses = [Pose(0.0, 30.0, 25.0, 0.0), Pose(0.0, 60.0, 25.0, math.pi)]
    plans = planner.plan(belief, np.zeros((2, *PRESET.shape)), RoundInput(0, poses))
    assert plans == [(STEADY_ROLL * PRESET.max_roll,) * 10] * 2
    assert [s.wind_known for s in steady] == [False, False]  # the ground only estimates it


def test_a_trained_policy_directory_resolves_for_evaluate_and_the_mission() -> None:
    directory = shipped_policy_dir("uavmesh")
    assert resolve_policy(str(directory)) == directory
    assert resolve_policy(str(directory / "actor.onnx")) == directory  # a file names its dir
    assert MissionConfig(policy=str(directory)).policy == str(directory)
    planner = RoundPlanner(PRESET, 2, str(directory))
    assert planner._tt is not None and planner.window  # a critic: turn-taking
    policy = build_policy(str(directory), PolicySpec(PRESET))
    assert policy.name == f"sac:{directory.name}"


def test_a_directory_without_a_policy_is_refused_with_the_names(tmp_path: Path) -> None:
    with pytest.raises(MissionConfigError, match=r"policy\.json is missing.*lawnmower"):
        MissionConfig(policy=str(tmp_path))
    with pytest.raises(PolicyError, match="choose one of sac, lookahead, greedy, lawnmower"):
        resolve_policy(str(tmp_path / "nowhere"))
