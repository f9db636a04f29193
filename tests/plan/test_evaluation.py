"""Evaluation harness, wind estimate and plots."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from uavmesh.plan import PolicyError, evaluate, run_episode
from uavmesh.plan.errors import StateError
from uavmesh.plan.evaluation import EVAL_DECAY_RATE, EvalResult, episode_seeds, plot_results
from uavmesh.plan.policies import LawnmowerPolicy, PolicyContext
from uavmesh.plan.presets import get_preset
from uavmesh.plan.sim import ExplorationSim
from uavmesh.plan.wind_estimate import fit_wind, measurement_array, wind_rmse
from uavmesh.world import WindField

JSON_KEYS = {
    "policy",
    "preset",
    "uavs",
    "turn_taking",
    "episodes",
    "seed",
    "reward_mean",
    "reward_std",
    "reward_per_uav",
    "crash_rate",
    "entropy_removed",
    "wind_rmse",
    "eval_decay",
}


def test_episodes_are_identical_across_policies_and_fleet_sizes() -> None:
    a = run_episode("uavmesh", "greedy", 1, seed=3, episode=2, keep_trajectories=True)
    b = run_episode("uavmesh", "lawnmower", 1, seed=3, episode=2, keep_trajectories=True)
    c = run_episode("uavmesh", "random", 3, seed=3, episode=2, keep_trajectories=True)
    assert a.initial_confidence is not None and b.initial_confidence is not None
    np.testing.assert_array_equal(a.initial_confidence, b.initial_confidence)
    np.testing.assert_array_equal(a.initial_confidence, c.initial_confidence)  # type: ignore[arg-type]
    assert a.trajectories is not None and b.trajectories is not None and c.trajectories is not None
    np.testing.assert_array_equal(a.trajectories[0][0], b.trajectories[0][0])
    np.testing.assert_array_equal(a.trajectories[0][0], c.trajectories[0][0])
    assert a.initial_entropy == b.initial_entropy
    again = run_episode("uavmesh", "random", 3, seed=3, episode=2)
    assert again.rewards == c.rewards and again.wind_rmse == c.wind_rmse
    other = run_episode("uavmesh", "lawnmower", 1, seed=3, episode=3)
    assert other.rewards != b.rewards
    world, uavs = episode_seeds(3, 2, 2)
    assert len(uavs) == 2 and world.spawn_key == (2, 0)


def test_evaluate_summaries() -> None:
    results = evaluate(["lawnmower", "random"], [1, 2], episodes=2, seed=1, preset="thesis-2022")
    assert [(r.policy, r.uavs) for r in results] == [
        ("lawnmower", 1),
        ("lawnmower", 2),
        ("random", 1),
        ("random", 2),
    ]
    for r in results:
        row = r.to_json()
        assert set(row) == JSON_KEYS
        assert row["preset"] == "thesis-2022" and row["episodes"] == 2 and row["seed"] == 1
        assert row["reward_per_uav"] == pytest.approx(row["reward_mean"] / row["uavs"])
        assert 0.0 <= row["crash_rate"] <= 1.0 and math.isfinite(row["wind_rmse"])
    lawn = results[0]
    assert lawn.crash_rate == 0.0 and lawn.reward_mean > 0 and lawn.entropy_removed > 0
    assert lawn.sample is not None and lawn.sample.trajectories is not None
    parallel = evaluate(
        ["lawnmower", "random"], [1, 2], episodes=2, seed=1, preset="thesis-2022", workers=2
    )
    assert [r.to_json() for r in parallel] == [r.to_json() for r in results]


def test_turn_taking_needs_a_critic() -> None:
    with pytest.raises(PolicyError, match="needs a trained policy with a critic"):
        evaluate(["greedy"], [2], episodes=1, turn_taking=True)


def test_wind_estimate_recovers_a_smooth_field() -> None:
    wind = WindField.random(np.random.default_rng(0), (40, 30))
    truth = wind.grid()
    xs, ys = np.meshgrid(np.arange(0, 40, 3), np.arange(0, 30, 3), indexing="ij")
    rows = np.column_stack(
        (xs.ravel(), ys.ravel(), truth[0][xs, ys].ravel(), truth[1][xs, ys].ravel())
    )
    est = fit_wind(rows, (40, 30))
    assert wind_rmse(est, truth) < 0.2 * wind_rmse(np.zeros_like(truth), truth)
    assert np.array_equal(fit_wind([], (40, 30)), np.zeros((2, 40, 30)))
    assert wind_rmse(truth, truth) == 0.0
    assert measurement_array(rows).shape == rows.shape
    with pytest.raises(ValueError):
        wind_rmse(truth, truth[:, :3])


def test_plots(tmp_path: Path) -> None:
    results = evaluate(["lawnmower", "greedy"], [1, 2], episodes=1, seed=0, compute_wind_rmse=False)
    assert all(math.isnan(r.wind_rmse) for r in results)
    files = plot_results(results, tmp_path / "plots")
    names = sorted(p.name for p in files)
    assert names == [
        "reward_uavmesh.png",
        "trajectories_uavmesh_1uav.png",
        "trajectories_uavmesh_2uav.png",
    ]
    assert all(p.stat().st_size > 1000 for p in files)
    assert plot_results([], tmp_path) == []
    assert isinstance(results[0], EvalResult)


def test_entropy_is_compared_at_mission_end_even_after_an_early_crash() -> None:
    from tests.plan.formulas import entropy
    from uavmesh.plan import UAVMESH, ExplorationSim, GreedyPolicy, PolicyContext

    seed, episode = 0, 1
    result = run_episode("uavmesh", "greedy", 1, seed, episode)
    world, _ = episode_seeds(seed, episode, 1)
    sim = ExplorationSim(UAVMESH, 1)
    sim.reset(np.random.default_rng(world))
    ctx = PolicyContext(sim, 0)
    while not sim.done:
        sim.step([GreedyPolicy().act(None, ctx)])
    assert sim.steps == result.steps < UAVMESH.n_steps, "this episode's greedy UAV crashes"
    remaining = UAVMESH.n_steps - sim.steps
    c = 0.5 + (sim.belief.confidence - 0.5) * UAVMESH.decay_factor**remaining  # type: ignore[union-attr]
    assert result.final_entropy == pytest.approx(entropy(c), rel=1e-9)
    assert result.entropy_removed == pytest.approx(
        (result.initial_entropy - entropy(c)) / result.initial_entropy
    )


def test_decay_world_scales_confidence_towards_the_base_and_the_wind() -> None:
    for name in ("thesis-2022", "uavmesh"):
        preset = get_preset(name)
        sim = ExplorationSim(preset, window=False)
        sim.reset(np.random.default_rng(0))
        assert sim.belief is not None
        c0 = sim.belief.confidence.copy()
        w0 = sim.wind_grid.copy()
        sim.decay_world(0.9)
        base = preset.footprint_base
        np.testing.assert_allclose(sim.belief.confidence, base + (c0 - base) * 0.9)
        np.testing.assert_allclose(sim.wind_grid, w0 * 0.9)
        np.testing.assert_allclose(sim.observe(0)["image"][0:2], w0 * 0.9, rtol=1e-6)
        with pytest.raises(StateError):
            sim.decay_world(0.0)
    varying = ExplorationSim(get_preset("uavmesh"), wind_period_s=10.0)
    varying.reset(np.random.default_rng(0))
    with pytest.raises(StateError):
        varying.decay_world(0.9)


def test_eval_decay_is_applied_every_step_in_evaluation_only() -> None:
    preset = get_preset("thesis-2022").replace(episode_s=20.0)
    plain = run_episode(preset, "lawnmower", 1, 0, 0, compute_wind_rmse=False)
    decayed = run_episode(
        preset, "lawnmower", 1, 0, 0, compute_wind_rmse=False, eval_decay=True
    )
    assert decayed.total_reward != plain.total_reward
    # By hand: the same loop with the world scaled after every step.
    world_ss, _ = episode_seeds(0, 0, 1)
    sim = ExplorationSim(preset, record=True)
    sim.reset(np.random.default_rng(world_ss))
    policy = LawnmowerPolicy()
    ctx = PolicyContext(sim)
    policy.reset(ctx)
    total = 0.0
    while not sim.done:
        total += sim.step([policy.act(None, ctx)]).rewards[0]
        sim.decay_world(1.0 - EVAL_DECAY_RATE * preset.dt)
    assert decayed.total_reward == pytest.approx(total)
    summary = evaluate(["lawnmower"], [1], episodes=1, preset=preset, eval_decay=True)
    assert summary[0].eval_decay and summary[0].to_json()["eval_decay"] is True
