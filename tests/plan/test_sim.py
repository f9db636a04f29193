"""ExplorationSim: candidate scores agree with the step they preview, crashes included."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from uavmesh.plan import GREEDY_ROLLS, THESIS_2022, UAVMESH, ExplorationSim
from uavmesh.plan.presets import Preset


def at_the_east_edge(preset: Preset) -> ExplorationSim:
    """One UAV in the east edge's cells, heading out: straight on leaves, a hard turn stays.

    A step flies 0.4 cells; the hardest roll turns 0.82 rad, so it moves 0.27 cells east.
    """
    sim = ExplorationSim(preset, 1)
    nx, ny = preset.shape
    sim.reset(np.random.default_rng(5), poses=[(nx - 0.85, ny / 2.0, 0.0)])
    return sim


@pytest.mark.parametrize("preset", [UAVMESH, THESIS_2022])
def test_candidate_off_the_map_scores_the_crash_reward(preset: Preset) -> None:
    sim = at_the_east_edge(preset)
    scores = sim.candidate_rewards(0, GREEDY_ROLLS)
    crashes = 0
    for action, score in zip(GREEDY_ROLLS, scores, strict=True):
        twin = copy.deepcopy(sim)
        out = twin.step([action])
        assert score == pytest.approx(out.rewards[0], rel=1e-12, abs=1e-12)
        if out.crashed[0]:
            crashes += 1
            assert score == preset.crash_reward < 0.0
    assert 0 < crashes < len(GREEDY_ROLLS)  # the case needs both kinds of candidate
