"""ExplorationSim: candidate scores agree with the step they preview, crashes included."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from uavmesh.plan import GREEDY_ROLLS, THESIS_2022, UAVMESH, ExplorationSim, StateError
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


def flying(preset: Preset = UAVMESH, n: int = 1, **kwargs: object) -> ExplorationSim:
    sim = ExplorationSim(preset, n, **kwargs)  # type: ignore[arg-type]
    sim.reset(np.random.default_rng(11), poses=[(30.0 + 10 * i, 20.0, 0.3) for i in range(n)])
    return sim


def test_a_copy_steps_alone_and_the_original_is_untouched() -> None:
    sim = flying(n=2, record=True)
    sim.step([0.2, -0.2])
    before = (sim.belief.confidence.copy(), [a.pose for a in sim.aircraft], sim.steps)  # type: ignore[union-attr]
    obs_before = sim.observe(0)
    twin = sim.copy()
    expected = copy.deepcopy(sim).step([1.0, -1.0])
    out = twin.step([1.0, -1.0])
    assert out.rewards == expected.rewards and out.cells == expected.cells
    twin.step([1.0, 1.0])
    assert len(twin.measurements) == 6 and len(sim.measurements) == 2
    np.testing.assert_array_equal(sim.belief.confidence, before[0])  # type: ignore[union-attr]
    assert [a.pose for a in sim.aircraft] == before[1] and sim.steps == before[2]
    assert sim.alive == [True, True] and sim.live_uavs() == [0, 1]
    obs = sim.observe(0)
    np.testing.assert_array_equal(obs["image"], obs_before["image"])
    np.testing.assert_array_equal(obs["vector"], obs_before["vector"])


def test_a_crash_in_a_copy_leaves_the_original_flying() -> None:
    sim = at_the_east_edge(UAVMESH)
    twin = sim.copy()
    assert twin.step([0.0]).crashed == [True]
    assert sim.alive == [True] and not sim.done and twin.done


def test_a_copy_of_a_time_varying_world_keeps_its_own_wind_images() -> None:
    sim = flying(wind_period_s=2.0)
    twin = sim.copy()
    for _ in range(15):
        twin.step([0.0])
    image = sim.observe(0)["image"]
    np.testing.assert_array_equal(image, flying(wind_period_s=2.0).observe(0)["image"])
    assert not np.array_equal(twin.observe(0)["image"][:2], image[:2])


def test_live_uavs_are_those_not_crashed() -> None:
    nx = UAVMESH.shape[0]
    sim = ExplorationSim(UAVMESH, 3)
    sim.reset(np.random.default_rng(0), poses=[(50.0, 25.0, 0.0), (nx - 0.6, 25.0, 0.0), None])
    out = sim.step([0.0, 0.0, 0.0])
    assert out.crashed == [False, True, False]
    assert sim.live_uavs() == [0, 2]


def test_step_alone_moves_one_uav_and_measures_the_true_wind() -> None:
    sim = flying(n=2, record=True)
    other = sim.aircraft[1].pose
    twin = copy.deepcopy(sim)
    got = sim.step_alone(0, 0.5)
    assert got is not None
    cx, cy, u, v = got
    assert (u, v) == (float(sim.wind_grid[0, cx, cy]), float(sim.wind_grid[1, cx, cy]))
    assert sim.aircraft[1].pose == other and sim.steps == 1
    out = twin.step([0.5, 0.0])
    assert out.cells[0] == (cx, cy)
    assert sim.measurements == [twin.measurements[0]]
    np.testing.assert_array_equal(sim.aircraft[0].pose, twin.aircraft[0].pose)


def test_step_alone_off_the_map_returns_none_and_crashes_the_uav() -> None:
    sim = at_the_east_edge(UAVMESH)
    assert sim.step_alone(0, 0.0) is None
    assert sim.alive == [False] and sim.steps == 1


@pytest.mark.parametrize("preset", [UAVMESH, THESIS_2022])
def test_evaluation_decay_scales_confidence_above_the_base_and_the_wind(preset: Preset) -> None:
    sim = flying(preset)
    c0 = sim.belief.confidence.copy()  # type: ignore[union-attr]
    w0 = sim.wind_grid.copy()
    sim.decay_world(0.8)
    base = preset.footprint_base
    np.testing.assert_allclose(sim.belief.confidence, base + (c0 - base) * 0.8, rtol=1e-15)  # type: ignore[union-attr]
    np.testing.assert_allclose(sim.wind_grid, w0 * 0.8, rtol=1e-15)
    r = preset.window_radius
    cx, cy = round(sim.aircraft[0].x), round(sim.aircraft[0].y)
    image = sim.observe(0)["image"]
    assert image[0, r, r] == np.float32(np.clip(w0[0, cx, cy] * 0.8, -1, 1))
    sim.decay_world(1.0)
    np.testing.assert_allclose(sim.wind_grid, w0 * 0.8, rtol=1e-15)


def test_evaluation_decay_refuses_bad_factors_and_a_varying_wind() -> None:
    sim = flying()
    for factor in (0.0, -0.5, 1.01):
        with pytest.raises(StateError, match=rf"^a decay factor is in \(0, 1\], got {factor}$"):
            sim.decay_world(factor)
    with pytest.raises(StateError, match=r"^the evaluation decay scales a static wind only$"):
        flying(wind_period_s=2.0).decay_world(0.5)


@pytest.mark.parametrize("window", [True, False])
def test_candidates_match_the_step_with_a_varying_wind_and_at_the_last_step(window: bool) -> None:
    preset = UAVMESH.replace(episode_s=1.0)  # 5 steps: the last one earns the expiry reward
    sim = flying(preset, window=window, wind_period_s=0.4)
    rolls = [-1.5, -1.0, -0.3, 0.0, 0.0, 0.3, 1.0, 1.5]
    for _ in range(preset.n_steps):
        scores = sim.candidate_rewards(0, rolls)
        assert scores[0] == scores[1] and scores[-1] == scores[-2]  # rolls clip to [-1, 1]
        for roll, score in zip(rolls, scores, strict=True):
            out = copy.deepcopy(sim).step([roll])
            assert score == pytest.approx(out.rewards[0], rel=1e-12, abs=1e-12)
        sim.step([0.3])
    assert sim.done
