"""``lookahead`` as SAC's teacher: demonstrations, behaviour cloning, critic warm-up (tiny)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch
from stable_baselines3 import SAC

from uavmesh.plan.env import ENV_ID
from uavmesh.plan.lookahead import LookaheadPolicy
from uavmesh.plan.policies import PolicyContext
from uavmesh.plan.sac import TrainConfig, train
from uavmesh.plan.sac.config import TrainConfigError
from uavmesh.plan.sac.teacher import (
    TEACHER_SEED,
    DemoStats,
    behaviour_clone,
    collect_demonstrations,
    demo_batch,
    imitation_loss,
    student_rollouts,
    warm_up_critic,
)
from uavmesh.plan.sac.train import _new_model

EPISODE_S = 8.0  # 40 steps of 0.2 s
EPISODES = 2


def short_env() -> gym.Env[Any, Any]:
    return gym.make(ENV_ID, preset="thesis-2022", episode_s=EPISODE_S, info_entropy=False)


def tiny_config(out: Path, **overrides: object) -> TrainConfig:
    values: dict[str, object] = {
        "out": out,
        "preset": "thesis-2022",
        "steps": 200,
        "seed": 2,
        "learning_starts": 0,
        "buffer_size": 1000,
        "batch_size": 32,
        "train_freq": 50,
        "gradient_steps": 5,
        "eval_every": 100,
        "eval_episodes": 1,
    }
    values.update(overrides)
    return TrainConfig(**values)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def taught(tmp_path_factory: pytest.TempPathFactory) -> tuple[SAC, DemoStats]:
    """A fresh SAC model whose buffer holds two short lookahead episodes (seed 2)."""
    config = tiny_config(tmp_path_factory.mktemp("teacher") / "run")
    torch.manual_seed(0)
    model = _new_model(config, short_env())
    stats = collect_demonstrations(model, short_env(), EPISODES, seed=2, progress=False)
    return model, stats


def teacher_actions(episode: int) -> list[float]:
    """The lookahead's rolls on the same episode, flown independently of the buffer."""
    env = short_env()
    episode_seed = TEACHER_SEED + 10_000 * 2 + episode
    env.reset(seed=episode_seed)
    sim = env.unwrapped.sim  # type: ignore[attr-defined]
    ctx = PolicyContext(sim, 0, np.random.default_rng(episode_seed))
    policy = LookaheadPolicy()
    policy.reset(ctx)
    actions, done = [], False
    while not done:
        action = policy.act(None, ctx)
        actions.append(action)
        _obs, _r, terminated, truncated, _info = env.step(np.array([action], np.float32))
        done = terminated or truncated
    return actions


def test_demonstrations_fill_the_buffer_with_the_teachers_actions(
    taught: tuple[SAC, DemoStats],
) -> None:
    model, stats = taught
    buffer = model.replay_buffer
    assert buffer is not None
    steps = int(EPISODE_S / 0.2)
    n = stats.transitions
    # the demonstrations come first (the DAgger test may add the actor's own after them)
    assert n == EPISODES * steps and buffer.pos >= n
    assert stats.crash_rate == 0.0 and stats.reward_mean > 0
    assert buffer.observations["image"].shape[1:] == (1, 3, 46, 46)  # type: ignore[index]
    assert buffer.actions.shape[1:] == (1, 1)
    expected = teacher_actions(0) + teacher_actions(1)
    np.testing.assert_allclose(buffer.actions[:n, 0, 0], expected, atol=1e-6)
    assert len(set(np.round(expected, 3))) > 3  # the teacher steers, not one constant roll
    # episode ends: done and truncated by the time limit, nowhere else
    ends = np.flatnonzero(buffer.dones[:n, 0])
    assert ends.tolist() == [steps - 1, 2 * steps - 1]
    assert buffer.timeouts[ends, 0].all()


def test_buffer_transitions_replay_in_the_env(taught: tuple[SAC, DemoStats]) -> None:
    """obs -> action -> (reward, next_obs) in the buffer is what the env does."""
    model, _stats = taught
    buffer = model.replay_buffer
    assert buffer is not None
    env = short_env()
    obs, _ = env.reset(seed=TEACHER_SEED + 10_000 * 2)
    for i in range(int(EPISODE_S / 0.2)):
        np.testing.assert_array_equal(buffer.observations["image"][i, 0], obs["image"])  # type: ignore[index]
        obs, reward, _te, _tr, _info = env.step(buffer.actions[i, 0])
        np.testing.assert_array_equal(buffer.next_observations["vector"][i, 0], obs["vector"])  # type: ignore[index]
        assert buffer.rewards[i, 0] == pytest.approx(float(reward), rel=1e-6)


def test_behaviour_cloning_lowers_the_imitation_loss(
    taught: tuple[SAC, DemoStats], tmp_path: Path
) -> None:
    model, stats = taught
    obs, actions = demo_batch(model, stats.transitions)
    before = imitation_loss(model, obs, actions)
    history = behaviour_clone(model, obs, actions, 15, 1e-3, 0.01, 32, out=tmp_path)
    assert history[-1] < 0.5 * before
    assert history[-1] == pytest.approx(imitation_loss(model, obs, actions))
    lines = (tmp_path / "bc.jsonl").read_text().splitlines()
    assert [json.loads(x)["epoch"] for x in lines] == list(range(1, 16))


def test_critic_warm_up_trains_the_critic_only(taught: tuple[SAC, DemoStats]) -> None:
    model, _stats = taught
    actor = [p.detach().clone() for p in model.actor.parameters()]
    critic = [p.detach().clone() for p in model.critic.parameters()]
    warm_up_critic(model, 3)
    assert all(torch.equal(a, b) for a, b in zip(actor, model.actor.parameters(), strict=True))
    assert any(
        not torch.equal(a, b) for a, b in zip(critic, model.critic.parameters(), strict=True)
    )
    assert all(p.requires_grad for p in model.actor.parameters())


def test_student_rollouts_are_labelled_by_the_teacher(taught: tuple[SAC, DemoStats]) -> None:
    """DAgger: states the actor visits, with the roll the teacher would fly from each."""
    model, _stats = taught
    buffer = model.replay_buffer
    assert buffer is not None
    before = buffer.pos
    states, labels, student = student_rollouts(model, short_env(), 1, seed=5, progress=False)
    n = student.transitions
    assert labels.shape == (n, 1) and states["image"].shape == (n, 3, 46, 46)
    assert buffer.pos == before + n  # the student's own transitions
    flown = buffer.actions[before : before + n, 0, 0]
    # the buffer holds the actor's actions; the labels are the teacher's: not the same
    assert not np.allclose(flown, labels[:, 0].numpy(), atol=1e-3)
    env = short_env()
    env.reset(seed=TEACHER_SEED + 10_000 * 5 + 5_000)
    sim = env.unwrapped.sim  # type: ignore[attr-defined]
    ctx = PolicyContext(sim, 0, np.random.default_rng(TEACHER_SEED + 10_000 * 5 + 5_000))
    teacher = LookaheadPolicy()
    teacher.reset(ctx)
    assert labels[0, 0] == pytest.approx(teacher.act(None, ctx))  # first state: a fresh plan


def test_teacher_run_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "run"
    config = tiny_config(
        out, teacher_episodes=1, bc_epochs=2, critic_warmup_steps=5, dagger_rounds=1,
        dagger_episodes=1, dagger_epochs=1,
    )
    result = train(config)
    assert result.steps == 200
    teacher = json.loads((out / "teacher.json").read_text())
    assert teacher["episodes"] == 1 and teacher["transitions"] == 500
    rows = [json.loads(x) for x in (out / "bc.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2, 1]
    dagger = json.loads((out / "dagger.jsonl").read_text())
    assert rows[-1]["samples"] == 500 + dagger["transitions"]  # demonstrations + DAgger labels
    steps = [json.loads(x)["step"] for x in (out / "eval.jsonl").read_text().splitlines()]
    assert steps == [0, 100, 200]  # step 0: the warm-started actor before fine-tuning
    assert (out / "checkpoints" / "step_000000000.zip").is_file()
    for name in ("actor.onnx", "critic.onnx", "policy.json", "best.zip", "teaching.png"):
        assert (out / name).is_file(), name
    assert TrainConfig.from_json(json.loads((out / "config.json").read_text())) == config


def test_teacher_options_are_validated(tmp_path: Path) -> None:
    with pytest.raises(TrainConfigError, match="need teacher_episodes"):
        tiny_config(tmp_path, bc_epochs=3)
    with pytest.raises(TrainConfigError, match="teacher_episodes must be >= 0"):
        tiny_config(tmp_path, teacher_episodes=-1)
    with pytest.raises(TrainConfigError, match="do not fit"):
        train(tiny_config(tmp_path / "big", teacher_episodes=3))


def test_cli_passes_the_teacher_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from uavmesh.cli import main

    code = main(["train", "--preset", "thesis-2022", "--bc-epochs", "2", "--out", str(tmp_path)])
    assert code == 2
    assert "need teacher_episodes" in capsys.readouterr().err


def test_select_against_sac_is_the_shipped_policy() -> None:
    from uavmesh.plan.shipped import shipped_policy_dir
    from uavmesh.plan.train_cli import _policy_dir

    assert _policy_dir("sac", "thesis-2022", True) == shipped_policy_dir("thesis-2022", True)
    assert _policy_dir("runs/x", "thesis-2022", True) == Path("runs/x")
