"""ExplorationSim: candidate scores agree with the step they preview, crashes included."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from uavmesh.plan import (
    GREEDY_ROLLS,
    THESIS_2022,
    UAVMESH,
    BeliefMap,
    EpisodeOverError,
    ExplorationSim,
    StateError,
)
from uavmesh.plan.presets import Preset
from uavmesh.plan.sim import Measurement
from uavmesh.world import WindField, cubic_interpolate, random_confidence, random_wind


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


def reference_window(sim: ExplorationSim, i: int, c: np.ndarray) -> np.ndarray:
    """The window image written out cell by cell: wind (clipped) and confidence, -1 off the map."""
    r = sim.preset.window_radius
    nx, ny = sim.preset.shape
    cx, cy = round(sim.aircraft[i].x), round(sim.aircraft[i].y)
    xs = np.arange(cx - r, cx + r)[:, None]
    ys = np.arange(cy - r, cy + r)[None, :]
    on_map = (xs >= 0) & (xs < nx) & (ys >= 0) & (ys < ny)
    x, y = np.clip(xs, 0, nx - 1), np.clip(ys, 0, ny - 1)
    wind = np.clip(sim.wind_grid, -1.0, 1.0)
    cells = np.stack((wind[0][x, y], wind[1][x, y], c[x, y])).astype(np.float32)
    return np.where(on_map, cells, np.float32(-1.0))


def test_window_observations_anywhere_on_the_map_match_the_cells() -> None:
    nx, ny = UAVMESH.shape
    poses = [(50.0, 25.0, 0.0), (0.2, 0.3, 0.0), (nx - 1.2, ny - 0.8, 0.0), (23.0, 23.0, 1.0),
             (24.0, 27.0, -1.0), (76.0, 26.6, 2.0), (10.0, 45.0, 0.5), (nx - 0.6, 3.0, 0.0)]
    sim = ExplorationSim(UAVMESH, len(poses))
    sim.reset(np.random.default_rng(2), poses=poses)
    for _ in range(3):
        for i in sim.live_uavs():
            image = sim.observe(i)["image"]
            np.testing.assert_array_equal(image, reference_window(sim, i, sim.belief.confidence))  # type: ignore[union-attr]
        sim.step([0.4] * len(poses))
    crashed = sim.alive.index(False)  # the last pose left the map: its window still works
    np.testing.assert_array_equal(
        sim.observe(crashed)["image"], reference_window(sim, crashed, sim.belief.confidence)  # type: ignore[union-attr]
    )


def test_observe_on_another_belief_map() -> None:
    sim = flying()
    other = BeliefMap.from_preset(UAVMESH, np.full(UAVMESH.shape, 0.7))
    image = sim.observe(0, other)["image"]
    np.testing.assert_array_equal(image, reference_window(sim, 0, other.confidence))
    np.testing.assert_array_equal(
        sim.observe(0)["image"], reference_window(sim, 0, sim.belief.confidence)  # type: ignore[union-attr]
    )


def test_actions_may_be_numpy_values_and_are_clipped() -> None:
    steps = []
    for action in (np.float32(0.3), np.array([0.3], np.float32), np.array([[0.3]]), 0.3):
        sim = flying()
        sim.step([action])
        steps.append(sim.aircraft[0].pose)
    assert steps[0] == steps[1] != steps[2] == steps[3]  # float32 0.3 is not 0.3
    for high, edge in ((1.7, 1.0), (-3.0, -1.0)):
        a, b = flying(), flying()
        a.step([high])
        b.step([edge])
        assert a.aircraft[0].pose == b.aircraft[0].pose
    with pytest.raises(StateError, match=r"^UAV 0 flies and needs an action$"):
        flying().step([None])
    with pytest.raises(StateError, match=r"^UAV 0's action is NaN$"):
        flying().step([float("nan")])


def test_step_outcome_of_a_crash_a_crashed_uav_and_the_expiry() -> None:
    preset = UAVMESH.replace(episode_s=0.6)  # 3 steps
    nx = preset.shape[0]
    sim = ExplorationSim(preset, 2)
    sim.reset(np.random.default_rng(4), poses=[(40.0, 25.0, 0.0), (nx - 0.6, 25.0, 0.0)])
    with pytest.raises(StateError, match=r"^1 actions for 2 UAVs$"):
        sim.step([0.0])
    gain = sim.candidate_rewards(0, [0.2])[0]
    out = sim.step([0.2, 0.0])
    assert out.rewards == [gain, preset.crash_reward] and out.gains == [gain, 0.0]
    assert out.crashed == [False, True] and out.active == [True, True]
    assert out.cells[1] == (nx, 25) and not out.expired and not out.done
    assert out.cells[0] == (round(sim.aircraft[0].x), round(sim.aircraft[0].y))
    out = sim.step([0.2, None])
    assert out.rewards[1] == 0.0 and out.gains[1] == 0.0
    assert out.crashed == [False, False] and out.active == [True, False]
    assert out.cells[1] == (nx, 25) and not out.done
    gain = sim.candidate_rewards(0, [0.2])[0] - preset.expiry_reward
    out = sim.step([0.2, None])
    assert out.rewards == [pytest.approx(gain + preset.expiry_reward), 0.0]
    assert out.gains == [pytest.approx(gain), 0.0]
    assert out.expired and out.done and sim.done
    with pytest.raises(EpisodeOverError, match=r"^the episode is over; call reset\(\)$"):
        sim.step([0.0, None])


def test_the_episode_ends_when_every_uav_crashed() -> None:
    sim = at_the_east_edge(UAVMESH)
    out = sim.step([0.0])
    assert out.done and not out.expired and sim.done


def test_step_one_is_step_for_one_uav() -> None:
    preset = UAVMESH.replace(episode_s=0.4)
    sim, twin = ExplorationSim(preset, 1), ExplorationSim(preset, 1)
    for s in (sim, twin):
        s.reset(np.random.default_rng(8), poses=[(40.0, 25.0, 0.0)])
    for _ in range(2):
        reward, gain, crashed, cell, expired = sim.step_one(0.5)
        out = twin.step([0.5])
        assert (reward, gain, crashed, cell, expired) == (
            out.rewards[0], out.gains[0], out.crashed[0], out.cells[0], out.expired
        )
    assert expired and sim.done
    with pytest.raises(EpisodeOverError, match=r"^the episode is over; call reset\(\)$"):
        sim.step_one(0.0)
    with pytest.raises(StateError, match=r"^step_one\(\) is for a one-UAV world; use step\(\)$"):
        flying(n=2).step_one(0.0)
    edge = at_the_east_edge(UAVMESH)
    reward, gain, crashed, _, expired = edge.step_one(0.0)
    assert (reward, gain, crashed, expired) == (UAVMESH.crash_reward, 0.0, True, False)
    assert edge.done


@pytest.mark.parametrize(("episode_s", "period_s"), [(100.0, None), (3.0, 1.2), (1.0, 2.0)])
def test_reset_draws_wind_confidence_and_starts_in_the_documented_order(
    episode_s: float, period_s: float | None
) -> None:
    preset = THESIS_2022.replace(
        episode_s=episode_s,
        speed=3.0,
        gravity=9.5,
        wind_spacing=17,
        wind_amplitude=0.3,
        confidence_spacing=7,
    )
    sim = ExplorationSim(preset, 2, wind_period_s=period_s)
    sim.reset(np.random.default_rng(21))
    rng = np.random.default_rng(21)
    frames = 1 if period_s is None else math.ceil(episode_s / period_s) + 1
    shape, pad = preset.shape, preset.start_padding
    ctrl = random_wind(
        rng, shape, spacing=preset.wind_spacing, amplitude=preset.wind_amplitude, frames=frames
    )
    conf = random_confidence(
        rng,
        shape,
        spacing=preset.confidence_spacing,
        low=preset.confidence_low,
        high=preset.confidence_high,
        mode=preset.confidence_mode,
    )
    starts = [
        (rng.uniform(pad, shape[0] - 1 - pad), rng.uniform(pad, shape[1] - 1 - pad),
         rng.uniform(-math.pi, math.pi))
        for _ in range(2)
    ]
    wind = WindField(cubic_interpolate(ctrl, shape), period_s=period_s, control=ctrl)
    assert sim.wind is not None and sim.wind.time_varying == (period_s is not None)
    assert sim.wind.period_s == period_s
    np.testing.assert_array_equal(sim.wind.control, wind.control)  # type: ignore[arg-type]
    for t in (0.0, 0.7, episode_s):
        np.testing.assert_array_equal(sim.wind.grid(t), wind.grid(t))
    np.testing.assert_array_equal(sim.wind_grid, wind.grid(0.0))
    np.testing.assert_array_equal(sim.belief.confidence, conf)  # type: ignore[union-attr]
    np.testing.assert_array_equal(sim.initial_confidence, conf)  # type: ignore[arg-type]
    assert sim.initial_entropy == sim.belief.entropy()  # type: ignore[union-attr]
    assert [a.pose for a in sim.aircraft] == starts
    assert [(a.speed, a.gravity) for a in sim.aircraft] == [(3.0, 9.5)] * 2
    assert sim.alive == [True, True] and sim.steps == 0 and sim.measurements == []
    assert not sim.done


def test_reset_takes_a_wind_field_or_grid_and_refuses_wrong_shapes() -> None:
    nx, ny = UAVMESH.shape
    field = WindField.from_grid(np.full((2, nx, ny), 0.25))
    sim = ExplorationSim(UAVMESH)
    sim.reset(np.random.default_rng(0), wind=field)
    assert sim.wind is field
    strong = np.full((2, nx, ny), 1.7)
    strong[1] = -2.5
    sim.reset(np.random.default_rng(0), wind=strong, poses=[(50.0, 25.0, 0.0)])
    np.testing.assert_array_equal(sim.wind_grid, strong)
    r = UAVMESH.window_radius
    assert tuple(sim.observe(0)["image"][:2, r, r]) == (1.0, -1.0)  # the image clips to [-1, 1]
    full = ExplorationSim(UAVMESH, window=False)
    full.reset(np.random.default_rng(0), wind=strong)
    assert full.observe(0)["image"].shape == full.image_shape == (3, nx, ny)
    assert full.observe(0)["image"][0].max() == 1.0 and full.observe(0)["image"][1].min() == -1.0
    refusals = [
        ({"wind": WindField.from_grid(np.zeros((2, 10, 10)))},
         rf"wind field is \(10, 10\), the map is \({nx}, {ny}\)"),
        ({"wind": np.zeros((2, nx, nx))},
         rf"wind must be \(2, {nx}, {ny}\), got \(2, {nx}, {nx}\)"),
        ({"confidence": np.full((ny, nx), 0.6)},
         rf"confidence must be \({nx}, {ny}\), got \({ny}, {nx}\)"),
        ({"poses": [None, None]}, "2 poses given for 1 UAVs"),
        ({"poses": [(1.0, 2.0)]},
         r"a pose is three finite numbers \(x, y, psi\), got \(1.0, 2.0\)"),
        ({"poses": [(1.0, 2.0, math.nan)]}, r"a pose is three finite numbers \(x, y, psi\)"),
        ({"poses": [(-0.6, 2.0, 0.0)]}, r"UAV 0 starts off the map at \(-0.6, 2.0\)"),
    ]
    for options, message in refusals:
        with pytest.raises(StateError, match=f"^{message}"):
            sim.reset(np.random.default_rng(0), **options)  # type: ignore[arg-type]


def test_a_new_world_needs_a_reset_and_flies_one_uav_in_a_window() -> None:
    sim = ExplorationSim(UAVMESH)
    assert sim.n_uavs == 1 and sim.window and not sim.record
    r = UAVMESH.window_radius
    assert sim.image_shape == (3, 2 * r, 2 * r)
    assert sim.done and sim.steps == 0 and sim.t == 0.0
    assert (sim.wind, sim.belief, sim.initial_confidence) == (None, None, None)
    assert (sim.aircraft, sim.alive, sim.measurements, sim.initial_entropy) == ([], [], [], 0.0)
    with pytest.raises(EpisodeOverError):
        sim.step([0.0])
    with pytest.raises(StateError, match=r"^need at least one UAV, got 0$"):
        ExplorationSim(UAVMESH, 0)
    sim.reset(np.random.default_rng(0))
    sim.step([0.0])
    assert sim.measurements == []  # recorded only when asked


def test_recorded_measurements_and_landing_on_the_edge_cells() -> None:
    nx, ny = UAVMESH.shape
    # each flies 0.4 cells straight out of the map's edge cells: rounds to the edge or beyond
    poses = [(0.3, 25.0, math.pi), (40.0, 0.3, -math.pi / 2), (nx - 1.0, 25.0, 0.0),
             (60.0, ny - 1.0, math.pi / 2), (0.1, 30.0, math.pi), (50.0, ny - 0.6, math.pi / 2)]
    sim = ExplorationSim(UAVMESH, len(poses), record=True)
    sim.reset(np.random.default_rng(1), poses=poses)
    scores = [sim.candidate_rewards(i, [0.0])[0] for i in range(len(poses))]
    out = sim.step([0.0] * len(poses))
    assert out.cells == [(0, 25), (40, 0), (nx - 1, 25), (60, ny - 1), (-0, 30), (50, ny)]
    assert out.crashed == [False, False, False, False, False, True]
    assert scores[5] == UAVMESH.crash_reward
    # the first four are far apart: no earlier footprint in the step changes their gains
    assert scores[:4] == pytest.approx(out.rewards[:4], rel=1e-12)
    grid = sim.wind_grid
    assert sim.measurements == [
        Measurement(1, i, cx, cy, float(grid[0, cx, cy]), float(grid[1, cx, cy]))
        for i, (cx, cy) in enumerate(out.cells[:5])
    ]


def test_uavs_after_a_crashed_one_still_fly_and_measure() -> None:
    nx = UAVMESH.shape[0]
    sim = ExplorationSim(UAVMESH, 2)
    sim.reset(np.random.default_rng(6), poses=[(nx - 0.6, 25.0, 0.0), (40.0, 20.0, 0.0)])
    assert sim.step([0.0, 0.0]).crashed == [True, False]
    gain = sim.candidate_rewards(1, [0.3])[0]
    out = sim.step([None, 0.3])
    assert out.active == [False, True] and out.crashed == [False, False]
    assert out.rewards == [0.0, gain] and out.gains == [0.0, gain] and gain > 0.0
    assert out.cells[1] == (round(sim.aircraft[1].x), round(sim.aircraft[1].y))


def test_a_copy_observes_the_whole_map_and_headings_stay_wrapped() -> None:
    sim = flying(window=False)
    twin = sim.copy()
    np.testing.assert_array_equal(twin.observe(0)["image"], sim.observe(0)["image"])
    for _ in range(40):
        twin.step([1.0])
        assert -math.pi <= twin.aircraft[0].psi < math.pi
    assert not sim.steps
