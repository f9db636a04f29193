"""The policy registry: one entry makes a policy known to ``uavmesh evaluate`` and evaluation."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.plan.throwaway import SteadyPolicy, steady_registered
from uavmesh.cli import main
from uavmesh.plan.errors import PolicyError
from uavmesh.plan.evaluation import run_episode
from uavmesh.plan.presets import get_preset
from uavmesh.plan.registry import (
    PolicySpec,
    policy_names,
    register_policy,
    resolve_policy,
    unregister_policy,
)

PRESET = get_preset("uavmesh")


@pytest.fixture
def steady() -> Iterator[list[PolicySpec]]:
    with steady_registered() as specs:
        yield specs


def test_a_registered_policy_is_in_the_evaluate_cli(
    steady: list[PolicySpec], capsys: pytest.CaptureFixture[str]
) -> None:
    assert "steady" in policy_names()
    with pytest.raises(SystemExit):
        main(["evaluate", "--help"])
    assert "steady" in capsys.readouterr().out


def test_evaluate_flies_a_registered_policy(steady: list[PolicySpec]) -> None:
    result = run_episode(PRESET, "steady", 2, seed=4, episode=0, compute_wind_rmse=False)
    assert result.policy == "steady" and result.steps > 0
    assert [(s.n_uavs, s.uav, s.seed, s.wind_known) for s in steady] == [
        (2, 0, 4, True),
        (2, 1, 4, True),
    ]


def test_a_name_cannot_be_registered_twice(steady: list[PolicySpec]) -> None:
    with pytest.raises(PolicyError, match="already registered"):
        register_policy("steady", SteadyPolicy, "again")
    with pytest.raises(PolicyError, match="no policy"):
        unregister_policy("nope")


def test_random_is_for_evaluation_only() -> None:
    assert "random" in policy_names() and "random" not in policy_names(mission=True)
    with pytest.raises(PolicyError, match="unknown policy"):
        resolve_policy("random", mission=True)
