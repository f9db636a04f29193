"""``uavmesh/Exploration-v0``: API checkers, determinism, rewards against the formulas."""

from __future__ import annotations

import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

from tests.plan.formulas import FormulaWorld, entropy
from uavmesh.plan import ENV_ID, THESIS_2022, UAVMESH, EpisodeOverError, ExplorationEnv, StateError


def hand_made_state(preset: str) -> dict[str, Any]:
    p = UAVMESH if preset == "uavmesh" else THESIS_2022
    nx, ny = p.shape
    x = np.arange(nx)[:, None] * np.ones((1, ny))
    y = np.ones((nx, 1)) * np.arange(ny)[None, :]
    wind = np.stack((0.45 * np.sin(x / 13.0 + 0.3), 0.35 * np.cos(y / 9.0) * np.sin(x / 21.0)))
    if preset == "uavmesh":
        conf = 0.5 + 0.45 * (0.5 + 0.5 * np.sin(x / 7.0) * np.cos(y / 11.0))
    else:
        conf = np.clip(0.5 + 0.8 * np.sin(x / 7.0) * np.cos(y / 11.0), 0.0, 1.0)
    return {"wind": wind, "confidence": conf, "pose": (nx / 2 - 3.3, ny / 2 + 1.7, 0.4)}


@pytest.mark.parametrize("window", [True, False])
@pytest.mark.parametrize("preset", ["uavmesh", "thesis-2022"])
def test_checkers_and_spaces(preset: str, window: bool) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(ENV_ID, preset=preset, window=window)
    p = UAVMESH if preset == "uavmesh" else THESIS_2022
    shape = (3, 46, 46) if window else (3, *p.shape)
    assert env.observation_space["image"].shape == shape  # type: ignore[index]
    assert env.observation_space["vector"].shape == (5,)  # type: ignore[index]
    assert env.action_space.shape == (1,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checkers' warnings count as failures
        gym_check_env(env.unwrapped, skip_render_check=True)
        # The float32 image is by design (docs/planning.md; SAC uses normalize_images=False).
        warnings.filterwarnings("ignore", message=".*is an image but")
        sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_render_rgb_array() -> None:
    env = ExplorationEnv(render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img is not None and img.shape == (50, 100, 3) and img.dtype == np.uint8


def rollout(seed: int, steps: int = 120, **kw: Any) -> list[tuple[Any, ...]]:
    env = gym.make(ENV_ID, **kw)
    obs, info = env.reset(seed=seed)
    actions = np.random.default_rng(99).uniform(-1, 1, size=(steps, 1)).astype(np.float32)
    out: list[tuple[Any, ...]] = [(obs["image"].copy(), obs["vector"].copy(), info["entropy"])]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs["image"].copy(), obs["vector"].copy(), r, term, trunc, info["cell"]))
        if term or trunc:
            break
    return out


def assert_same(a: list[tuple[Any, ...]], b: list[tuple[Any, ...]]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            if isinstance(u, np.ndarray):
                np.testing.assert_array_equal(u, v)
            else:
                assert u == v


@pytest.mark.parametrize("preset", ["uavmesh", "thesis-2022"])
def test_determinism_under_a_seed(preset: str) -> None:
    assert_same(rollout(5, preset=preset), rollout(5, preset=preset))
    other = rollout(6, preset=preset)
    assert not np.array_equal(other[0][0], rollout(5, preset=preset)[0][0])


def test_reset_seed_none_continues_the_stream() -> None:
    env = ExplorationEnv()
    a, _ = env.reset(seed=1)
    b, _ = env.reset()
    c, _ = ExplorationEnv().reset(seed=1)
    np.testing.assert_array_equal(a["image"], c["image"])
    assert not np.array_equal(a["image"], b["image"])


@pytest.mark.parametrize("preset", ["uavmesh", "thesis-2022"])
def test_rewards_of_hand_made_state_match_formulas(preset: str) -> None:
    state = hand_made_state(preset)
    env = ExplorationEnv(preset=preset, episode_s=30.0)  # 150 steps, to reach expiry
    _, info = env.reset(seed=0, options=state)
    np.testing.assert_array_equal(env.sim.wind_grid, state["wind"])
    np.testing.assert_array_equal(env.sim.belief.confidence, state["confidence"])  # type: ignore[union-attr]
    assert info["entropy"] == pytest.approx(entropy(state["confidence"]), rel=1e-12)
    p = env.preset
    ref = FormulaWorld(p, state["wind"], state["confidence"].copy(), *state["pose"])
    rng = np.random.default_rng(3)
    total = 0.0
    for k in range(p.n_steps):
        a = float(np.float32(0.25 + 0.5 * rng.uniform(-1, 1)))  # loops that drift slowly
        _, r, term, trunc, info = env.step(np.array([a], np.float32))
        r_ref, term_ref, trunc_ref = ref.step(a)
        assert float(r) == pytest.approx(r_ref, rel=1e-9, abs=1e-9), f"step {k}"
        assert (term, trunc) == (term_ref, trunc_ref)
        assert info["entropy"] == pytest.approx(entropy(ref.c), rel=1e-9)
        total += float(r)
        if term or trunc:
            break
    assert trunc and not term, "the test path must stay on the map until expiry"
    assert k == p.n_steps - 1
    bonus = 20.0 if preset == "uavmesh" else 0.0
    assert float(r) - info["gain"] == pytest.approx(bonus)
    assert total > 0


@pytest.mark.parametrize("preset", ["uavmesh", "thesis-2022"])
def test_leaving_the_map_terminates_with_minus_20(preset: str) -> None:
    env = ExplorationEnv(preset=preset)
    nx, _ = env.preset.shape
    env.reset(seed=0, options={"pose": (nx - 0.8, 20.0, 0.0)})  # heading +x, at the edge
    obs, r, term, trunc, info = env.step(np.zeros(1, np.float32))
    assert (r, term, trunc) == (-20.0, True, False)
    assert info["crashed"] and info["cell"] == (nx, 20) and info["gain"] == 0.0
    assert obs["image"].shape == (3, 46, 46)
    assert env.observation_space.contains(obs)
    with pytest.raises(EpisodeOverError):
        env.step(np.zeros(1, np.float32))


def test_truncation_after_500_steps_with_time_bonus() -> None:
    env = ExplorationEnv()
    env.reset(seed=0, options={"pose": (50.0, 25.0, 0.0)})
    for k in range(500):
        _, r, term, trunc, info = env.step(np.ones(1, np.float32))  # tight circle
        assert not term
        if k < 499:
            assert not trunc
    assert trunc and float(r) == pytest.approx(info["gain"] + 20.0)


def test_window_observation() -> None:
    env = ExplorationEnv()
    state = hand_made_state("uavmesh")
    state["pose"] = (3.2, 40.6, math.pi / 2)
    obs, _ = env.reset(seed=0, options=state)
    img, vec = obs["image"], obs["vector"]
    r = 23
    # UAV cell (3, 41) sits at index (r, r); window covers cells cx-r .. cx+r-1.
    assert img[2, r, r] == np.float32(state["confidence"][3, 41])
    assert img[0, r, r] == np.float32(state["wind"][0, 3, 41])
    assert img[1, r + 5, r - 7] == np.float32(state["wind"][1, 8, 34])
    assert np.all(img[:, : r - 3, :] == -1.0)  # x < 0 is off the map
    assert np.all(img[:, :, r + 9 :] == -1.0)  # y > 49 is off the map
    assert np.all(img[2, r - 3 :, : r + 9] >= 0.5)
    np.testing.assert_allclose(vec, [3.2 / 100, 40.6 / 50, 0.0, 1.0, 0.0], atol=1e-7)
    obs, *_ = env.step(np.zeros(1, np.float32))
    assert obs["vector"][4] == pytest.approx(0.2 / 100.0)


def test_full_map_observation() -> None:
    env = ExplorationEnv(window=False)
    state = hand_made_state("uavmesh")
    obs, _ = env.reset(seed=0, options=state)
    np.testing.assert_array_equal(obs["image"][0], state["wind"][0].astype(np.float32))
    np.testing.assert_array_equal(obs["image"][2], state["confidence"].astype(np.float32))
    env.step(np.zeros(1, np.float32))
    o2 = env.sim.observe(0)
    assert o2["image"] is not obs["image"]  # fresh arrays every time


def test_reset_options_are_validated() -> None:
    env = ExplorationEnv()
    with pytest.raises(StateError):
        env.reset(options={"wind": np.zeros((2, 50, 100))})
    with pytest.raises(StateError):
        env.reset(options={"confidence": np.full((100, 50), 0.2)})
    with pytest.raises(StateError):
        env.reset(options={"pose": (-5.0, 3.0, 0.0)})
    with pytest.raises(StateError):
        env.reset(options={"pose": (5.0, 3.0)})
    obs, _ = env.reset(seed=0, options={"pose": (10.0, 10.0, 1.0)})
    assert obs["vector"][0] == pytest.approx(0.1)


def test_map_size_and_time_varying_wind() -> None:
    env = ExplorationEnv(map_size=(40, 30), episode_s=10.0, wind_period_s=2.0)
    env.reset(seed=4, options={"pose": (20.0, 15.0, 0.0)})
    assert env.preset.shape == (40, 30) and env.preset.n_steps == 50
    w0 = env.sim.wind_grid.copy()
    for _ in range(10):
        env.step(np.full(1, 0.8, np.float32))
    assert not np.allclose(env.sim.wind_grid, w0)
    np.testing.assert_allclose(env.sim.wind_grid, env.sim.wind.grid(2.0))  # type: ignore[union-attr]


def test_info_entropy_can_be_left_out() -> None:
    env = ExplorationEnv(info_entropy=False)
    _, info = env.reset(seed=0)
    assert "entropy" in info
    _, r, _, _, info = env.step(np.zeros(1, np.float32))
    assert set(info) == {"crashed", "cell", "gain"} and float(r) == info["gain"]
