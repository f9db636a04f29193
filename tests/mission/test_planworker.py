"""The round planner in a worker process plans what it would plan in the mission's process."""

from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from uavmesh.mission.errors import MissionError
from uavmesh.mission.picture import WindSamples
from uavmesh.mission.planner import RoundInput, RoundPlanner
from uavmesh.mission.planworker import PlannerWorker
from uavmesh.mission.predict import Pose
from uavmesh.plan.belief import BeliefMap
from uavmesh.plan.presets import get_preset

PRESET = get_preset("uavmesh")


def inputs(step: int) -> tuple[BeliefMap, np.ndarray, RoundInput]:
    rng = np.random.default_rng(step)
    belief = BeliefMap.from_preset(PRESET, rng.uniform(0.5, 0.9, PRESET.shape))
    wind = np.zeros((2, *PRESET.shape))
    wind[0] += 0.2
    poses = [Pose(0.0, 30.0 + step / 10, 25.0, 0.0), Pose(0.0, 96.0, 20.0, 0.0)]
    return belief, wind, RoundInput(step, poses)


@pytest.mark.parametrize("policy", ["lookahead", "greedy"])
def test_the_worker_plans_the_same_rounds_and_keeps_its_state_between_them(policy: str) -> None:
    here = RoundPlanner(PRESET, 2, policy, seed=3)
    with PlannerWorker(PRESET, 2, policy, seed=3) as worker:
        worker.warm_up(np.full(PRESET.shape, 0.5))
        here.warm_up(np.full(PRESET.shape, 0.5))
        for step in (0, 10, 20):  # the lookahead warm starts from its last plan
            assert worker.plan(*inputs(step)) == here.plan(*inputs(step))
        assert worker.geofence_cuts == here.geofence_cuts
    if policy == "greedy":
        assert here.geofence_cuts[1] > 0  # the aircraft at x = 96 heading east is turned back


def test_the_worker_fits_the_wind_it_plans_on_as_the_mission_would() -> None:
    rng = np.random.default_rng(4)
    samples = WindSamples(np.column_stack([rng.integers(0, 60, (40, 2)),
                                           rng.normal(0.2, 0.05, (40, 2))]), 30, 0.02)
    belief, _wind, rin = inputs(0)
    here = RoundPlanner(PRESET, 2, "lookahead", seed=3)
    with PlannerWorker(PRESET, 2, "lookahead", seed=3) as worker:
        plans = worker.plan(belief, samples, rin)
        with threadpool_limits(limits=1):  # as in the mission's process
            assert plans == here.plan(belief, samples, rin)
            np.testing.assert_array_equal(worker.wind, samples.fit(PRESET.shape))
    np.testing.assert_array_equal(worker.wind, here.wind)
    assert np.abs(worker.wind).max() > 0.1


def test_a_failing_worker_is_a_mission_error() -> None:
    worker = PlannerWorker(PRESET, 1, "no-such-policy")
    try:
        with pytest.raises(MissionError, match="worker"):
            worker.warm_up(np.full(PRESET.shape, 0.5))
    finally:
        worker.close()
