"""The multi-UAV AEC environment on one shared belief map."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import api_test

from uavmesh.plan import ExplorationSim, MultiExplorationEnv, get_preset


@pytest.mark.parametrize(
    ("n", "preset", "episode_s"),
    [(3, "uavmesh", None), (2, "thesis-2022", 6.0), (1, "uavmesh", 4.0)],
)
def test_pettingzoo_api(n: int, preset: str, episode_s: float | None) -> None:
    env = MultiExplorationEnv(n_uavs=n, preset=preset, episode_s=episode_s)
    api_test(env, num_cycles=600)


def test_crashed_uav_is_removed_and_the_rest_fly_on() -> None:
    env = MultiExplorationEnv(n_uavs=3, episode_s=4.0)  # 20 steps
    poses = [(99.2, 25.0, 0.0), (50.0, 25.0, 0.0), (30.0, 20.0, 1.0)]  # uav_0 heads off the map
    env.reset(seed=1, options={"poses": poses})
    seen_rewards: dict[str, list[float]] = {a: [] for a in env.possible_agents}
    finished: list[tuple[str, bool, bool]] = []
    for agent in env.agent_iter(1000):
        _, reward, term, trunc, _ = env.last()
        seen_rewards[agent].append(float(reward))
        if term or trunc:
            finished.append((agent, term, trunc))
            env.step(None)
            continue
        env.step(np.array([0.5 if agent == "uav_2" else 0.0], np.float32))
    assert finished[0] == ("uav_0", True, False)
    assert seen_rewards["uav_0"][-1] == -20.0
    assert {a for a, _, trunc in finished[1:] if trunc} == {"uav_1", "uav_2"}
    assert not env.agents


def test_aec_rewards_equal_the_shared_simulation() -> None:
    env = MultiExplorationEnv(n_uavs=2, episode_s=10.0)
    env.reset(seed=3)
    sim = ExplorationSim(get_preset("uavmesh").replace(episode_s=10.0), 2)
    sim.reset(
        np.random.default_rng(0),
        wind=env.sim.wind_grid.copy(),
        confidence=env.sim.belief.confidence.copy(),  # type: ignore[union-attr]
        poses=[a.pose for a in env.sim.aircraft],
    )
    actions = {"uav_0": 0.3, "uav_1": -0.6}
    totals = {a: 0.0 for a in env.possible_agents}
    expected = [0.0, 0.0]
    for agent in env.agent_iter(1000):
        _, reward, term, trunc, _ = env.last()
        totals[agent] += float(reward)
        if term or trunc:
            env.step(None)
            continue
        env.step(np.array([actions[agent]], np.float32))
    while not sim.done:
        out = sim.step([float(np.float32(0.3)), float(np.float32(-0.6))])
        expected = [e + r for e, r in zip(expected, out.rewards, strict=True)]
    assert totals["uav_0"] == pytest.approx(expected[0], rel=1e-12)
    assert totals["uav_1"] == pytest.approx(expected[1], rel=1e-12)


def test_shared_map_does_not_count_overlaps_twice() -> None:
    sim = ExplorationSim(get_preset("uavmesh"), 2)
    sim.reset(np.random.default_rng(0), poses=[(50.0, 25.0, 0.0), (50.0, 25.0, 0.0)])
    out = sim.step([0.0, 0.0])
    assert out.cells[0] == out.cells[1]
    assert out.rewards[0] > 0.0
    assert out.rewards[1] == 0.0  # the second UAV's footprint was already laid
    state = MultiExplorationEnv(n_uavs=2)
    state.reset(seed=0)
    assert state.state().shape == (3, 100, 50)
