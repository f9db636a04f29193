"""Baselines (greedy, lawnmower, random), the Policy protocol and the independent planner."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from uavmesh.plan import (
    GREEDY_ROLLS,
    THESIS_2022,
    UAVMESH,
    ExplorationEnv,
    ExplorationSim,
    GreedyPolicy,
    IndependentPlanner,
    LawnmowerPolicy,
    Policy,
    PolicyContext,
    PolicyError,
    RandomPolicy,
    ValuePolicy,
    make_policy,
)


def test_greedy_candidates_are_17_rolls_5_degrees_apart() -> None:
    assert len(GREEDY_ROLLS) == 17
    degrees = np.array(GREEDY_ROLLS) * 40.0
    np.testing.assert_allclose(np.diff(degrees), 5.0)
    assert degrees[0] == -40.0 and degrees[-1] == 40.0


@pytest.mark.parametrize("preset", ["uavmesh", "thesis-2022"])
def test_greedy_picks_the_argmax_of_the_real_step(preset: str) -> None:
    env = ExplorationEnv(preset=preset)
    env.reset(seed=11)
    greedy = GreedyPolicy()
    ctx = PolicyContext(env.sim, 0)
    greedy.reset(ctx)
    for _ in range(60):
        rewards = []
        for a in GREEDY_ROLLS:  # brute force: step a copy of the whole env with each roll
            twin = copy.deepcopy(env)
            rewards.append(float(twin.step(np.array([a], np.float32))[1]))
        assert greedy.scores(ctx) == pytest.approx(rewards, rel=1e-12, abs=1e-12)
        choice = greedy.act(None, ctx)
        best = max(rewards)
        assert rewards[GREEDY_ROLLS.index(choice)] == best
        ties = [a for a, r in zip(GREEDY_ROLLS, rewards, strict=True) if r == best]
        assert abs(choice) == min(abs(a) for a in ties)  # tie-break: fly straightest
        _, _, term, trunc, _ = env.step(np.array([choice], np.float32))
        if term or trunc:
            break


def test_greedy_avoids_leaving_when_it_can() -> None:
    sim = ExplorationSim(UAVMESH, 1)
    sim.reset(np.random.default_rng(0), poses=[(98.0, 25.0, 0.0)])  # 1.5 cells from the edge
    ctx = PolicyContext(sim, 0)
    for _ in range(5):
        sim.step([GreedyPolicy().act(None, ctx)])
    assert sim.alive[0]


@pytest.mark.parametrize("preset", [UAVMESH, THESIS_2022])
def test_lawnmower_never_leaves_the_map_in_100_episodes(preset: object) -> None:
    rng = np.random.default_rng(2024)
    crashes = 0
    for _ in range(100):
        sim = ExplorationSim(preset, 1)  # type: ignore[arg-type]
        sim.reset(rng)
        policy = LawnmowerPolicy()
        ctx = PolicyContext(sim, 0)
        policy.reset(ctx)
        while not sim.done:
            out = sim.step([policy.act(None, ctx)])
        crashes += out.crashed[0]
        assert sim.steps == 500
    assert crashes == 0


def test_lawnmower_flies_lanes_along_the_long_axis() -> None:
    for preset, axis in ((UAVMESH, 0), (THESIS_2022, 1)):
        sim = ExplorationSim(preset, 1)
        sim.reset(np.random.default_rng(1), poses=[(25.0, 25.0, 0.3)])
        policy = LawnmowerPolicy(spacing=6.0)
        ctx = PolicyContext(sim, 0)
        policy.reset(ctx)
        cross = []
        for _ in range(120):
            sim.step([policy.act(None, ctx)])
            cross.append(sim.aircraft[0].pose[1 - axis])
        # After settling on the first lane, the cross coordinate stays on it.
        assert np.ptp(cross[20:60]) < 0.5 or np.ptp(cross[-30:]) < 0.5


def cross_track(preset: object, policy: LawnmowerPolicy, wind: np.ndarray) -> list[float]:
    sim = ExplorationSim(preset, 1)  # type: ignore[arg-type]
    sim.reset(np.random.default_rng(3), poses=[(25.0, 20.0, 0.0)], wind=wind)
    ctx = PolicyContext(sim, 0)
    policy.reset(ctx)
    axis = 0 if sim.preset.map_x >= sim.preset.map_y else 1
    track = []
    while not sim.done:
        sim.step([policy.act(None, ctx)])
        track.append(sim.aircraft[0].pose[1 - axis])
    return track


@pytest.mark.parametrize("preset", [UAVMESH, THESIS_2022])
def test_lawnmower_default_spacing_is_the_footprint_fwhm(preset: object) -> None:
    # Footprint sigma = sqrt(max(cov_scale |w|, var_floor)) cells; lanes one FWHM apart.
    wind = np.full((2, *preset.shape), 0.25)  # type: ignore[attr-defined]
    sigma = math.sqrt(max(20.0 * 0.25, 0.5))
    fwhm = 2.0 * math.sqrt(2.0 * math.log(2.0)) * sigma  # 5.27 cells
    default = cross_track(preset, LawnmowerPolicy(), wind)
    assert default == pytest.approx(cross_track(preset, LawnmowerPolicy(spacing=fwhm), wind))
    assert default != pytest.approx(cross_track(preset, LawnmowerPolicy(spacing=fwhm + 1), wind))


def test_random_policy_is_reproducible_and_bounded() -> None:
    sim = ExplorationSim(UAVMESH, 1)
    sim.reset(np.random.default_rng(0))
    a = [
        RandomPolicy().act(None, PolicyContext(sim, 0, np.random.default_rng(5))) for _ in range(3)
    ]
    ctx = PolicyContext(sim, 0, np.random.default_rng(5))
    p = RandomPolicy()
    b = [p.act(None, ctx) for _ in range(100)]
    assert a[0] == b[0] and all(-1.0 <= x <= 1.0 for x in b)


def test_protocols_and_factory() -> None:
    for name in ("greedy", "lawnmower", "random"):
        policy = make_policy(name)
        assert isinstance(policy, Policy) and policy.name == name
        assert not isinstance(policy, ValuePolicy)
    with pytest.raises(PolicyError, match="unknown policy"):
        make_policy("nope")
    with pytest.raises(PolicyError, match="unknown policy"):
        make_policy("missing/model.onnx")


@pytest.mark.parametrize("preset", ["uavmesh", "thesis-2022"])
def test_sac_is_the_shipped_policy_of_the_preset(preset: str) -> None:
    policy = make_policy("sac", preset)
    assert isinstance(policy, ValuePolicy) and policy.name == "sac"
    assert policy.preset == preset  # type: ignore[attr-defined]
    assert make_policy(str(policy.directory)).directory == policy.directory  # type: ignore[attr-defined]


def test_a_path_without_policy_files_is_refused(tmp_path: Path) -> None:
    with pytest.raises(PolicyError, match=r"policy\.json is missing"):
        make_policy(str(tmp_path))


class ConstantCritic:
    """A stand-in for a trained policy: needs the observation, has a critic."""

    name = "constant"
    needs_observation = True

    def __init__(self) -> None:
        self.seen: list[tuple[int, ...]] = []

    def reset(self, ctx: PolicyContext) -> None:
        pass

    def act(self, observation: dict[str, np.ndarray] | None, ctx: PolicyContext) -> float:
        assert observation is not None
        self.seen.append(observation["image"].shape)
        return 0.2

    def value(self, observation: dict[str, np.ndarray], action: float) -> float:
        return math.nan


def test_independent_planner_skips_crashed_uavs() -> None:
    sim = ExplorationSim(UAVMESH, 2)
    sim.reset(np.random.default_rng(0), poses=[(99.3, 10.0, 0.0), (50.0, 25.0, 0.0)])
    critic = ConstantCritic()
    assert isinstance(critic, ValuePolicy)
    planner = IndependentPlanner([critic, GreedyPolicy()])
    contexts = [PolicyContext(sim, i) for i in range(2)]
    planner.reset(sim, contexts)
    out = sim.step(planner.actions(sim, contexts))
    assert out.crashed == [True, False]
    actions = planner.actions(sim, contexts)
    assert actions[0] is None and isinstance(actions[1], float)
    assert critic.seen == [(3, 46, 46)]
    with pytest.raises(PolicyError):
        IndependentPlanner([critic]).reset(sim, contexts)
