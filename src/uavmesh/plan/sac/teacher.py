"""``lookahead`` as SAC's teacher: demonstrations in the replay buffer, a behaviour-cloning
warm start of the actor and a critic warm-up on the demonstrations.

The teacher flies the training env itself (same observations, same rewards). Its rolls are
already the env's action (``[-1, 1]``, +-1 = the preset's maximum bank), and the Box(-1, 1)
action space makes SB3's action scaling the identity, so demonstrations go into the buffer
unchanged; the mapping is exact. The one loss is in the actor: a tanh-squashed Gaussian
never outputs exactly +-1, so a max-bank loiter is imitated as a roll of ~0.99.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.logger import Logger
from tqdm import tqdm

from uavmesh.plan.lookahead import LookaheadConfig, LookaheadPolicy
from uavmesh.plan.policies import PolicyContext

__all__ = [
    "TEACHER_SEED",
    "DemoStats",
    "behaviour_clone",
    "collect_demonstrations",
    "demo_batch",
    "imitation_loss",
    "join",
    "plot_teaching",
    "save_stats",
    "student_rollouts",
    "warm_up_critic",
]

log = logging.getLogger(__name__)

TEACHER_SEED = 3_000_000
"""Teacher episodes use seeds from here (training seed x 10 000 added): disjoint from the
training evaluation (1 000 000+), checkpoint selection (2 000 000+) and ``uavmesh evaluate``."""
ACTION_EDGE = 1.0 - 1e-3
"""Teacher actions are clipped to this for the log-probability (tanh never reaches +-1)."""
BC_FILE = "bc.jsonl"


@dataclass(frozen=True)
class DemoStats:
    """What the teacher's episodes put into the replay buffer."""

    episodes: int
    transitions: int
    reward_mean: float
    crash_rate: float


def _start_episode(env: Any, sim: Any, teacher: Any, episode_seed: int) -> tuple[
        Any, LookaheadPolicy, PolicyContext]:
    """Reset ``env`` on ``episode_seed`` and give the teacher a fresh planner for it."""
    obs, _info = env.reset(seed=episode_seed)
    policy = LookaheadPolicy(teacher)
    ctx = PolicyContext(sim, 0, np.random.default_rng(episode_seed))
    policy.reset(ctx)
    return obs, policy, ctx


def _store(model: Any, obs: Any, next_obs: Any, action: np.ndarray, reward: float,
           terminated: bool, truncated: bool) -> None:
    """One transition into SAC's replay buffer, flagged as SB3's own collection flags it."""
    model.replay_buffer.add(
        _batched(obs), _batched(next_obs), action[None],
        np.array([reward], dtype=np.float32), np.array([terminated or truncated]),
        [{"TimeLimit.truncated": truncated and not terminated}],
    )


def _batched(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {key: np.asarray(value)[None] for key, value in obs.items()}


def collect_demonstrations(
    model: SAC,
    env: gym.Env[Any, Any],
    episodes: int,
    seed: int = 0,
    teacher: LookaheadConfig | None = None,
    progress: bool = True,
) -> DemoStats:
    """Fly ``episodes`` lookahead episodes in ``env``; every transition goes into the buffer.

    Terminal handling is SB3's: ``done`` on crash or expiry, ``TimeLimit.truncated`` on
    expiry, so the critic bootstraps through the time limit as in SAC's own collection.
    """
    sim = env.unwrapped.sim  # type: ignore[attr-defined]
    totals, crashes = [], []
    transitions = 0
    bar = tqdm(
        total=episodes * sim.preset.n_steps,
        unit="step",
        desc="lookahead demonstrations",
        dynamic_ncols=True,
        disable=not progress,
    )
    for episode in range(episodes):
        obs, policy, ctx = _start_episode(env, sim, teacher,
                                          TEACHER_SEED + 10_000 * seed + episode)
        total, done, crashed = 0.0, False, False
        while not done:
            action = np.clip(np.array([policy.act(None, ctx)], dtype=np.float32), -1.0, 1.0)
            next_obs, reward, terminated, truncated, info = env.step(action)
            done = bool(terminated or truncated)
            _store(model, obs, next_obs, action, float(reward), bool(terminated), bool(truncated))
            obs = next_obs
            total += float(reward)
            crashed = crashed or bool(info.get("crashed", False))
            transitions += 1
            bar.update(1)
        totals.append(total)
        crashes.append(crashed)
        bar.set_postfix(reward=f"{np.mean(totals):.1f}", crash=f"{np.mean(crashes):.0%}")
    bar.close()
    stats = DemoStats(episodes, transitions, float(np.mean(totals)), float(np.mean(crashes)))
    log.info("teacher: %d episodes, %d transitions, reward %.1f", episodes, transitions,
             stats.reward_mean)
    return stats


def demo_batch(model: SAC, count: int) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
    """The first ``count`` buffer entries (the demonstrations) as tensors: obs, actions."""
    buffer = model.replay_buffer
    assert isinstance(buffer, DictReplayBuffer)
    obs = {key: torch.as_tensor(value[:count, 0]) for key, value in buffer.observations.items()}
    return obs, torch.as_tensor(buffer.actions[:count, 0])


def _losses(
    model: SAC, obs: dict[str, torch.Tensor], actions: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """MSE of the deterministic action to the teacher's, and the teacher action's NLL."""
    actor = model.actor
    mean, log_std, kwargs = actor.get_action_dist_params(obs)
    mse = ((torch.tanh(mean) - actions) ** 2).mean()
    dist = actor.action_dist.proba_distribution(mean, log_std, **kwargs)
    nll = -dist.log_prob(actions.clamp(-ACTION_EDGE, ACTION_EDGE)).mean()
    return mse, nll


def imitation_loss(model: SAC, obs: dict[str, torch.Tensor], actions: torch.Tensor) -> float:
    """Mean squared difference between the actor's deterministic action and ``actions``."""
    with torch.no_grad():
        mse, _nll = _losses(model, obs, actions)
    return float(mse)


def behaviour_clone(
    model: SAC,
    obs: dict[str, torch.Tensor],
    actions: torch.Tensor,
    epochs: int,
    learning_rate: float,
    log_prob_weight: float,
    batch_size: int,
    seed: int = 0,
    out: Path | None = None,
) -> list[float]:
    """Supervised warm start of the actor on states ``obs`` and teacher rolls ``actions``.

    Loss: MSE of tanh(mean) to the teacher's roll (what deterministic evaluation flies) plus
    ``log_prob_weight`` x the teacher action's negative log-probability (so the spread
    shrinks too and SAC's first stochastic rollouts look like the teacher). Its own Adam:
    SAC's rate (5e-5) is too slow for a few epochs. Returns the MSE after each epoch
    (also appended to ``out/bc.jsonl``).
    """
    count = int(actions.shape[0])
    optimizer = torch.optim.Adam(model.actor.parameters(), lr=learning_rate)
    generator = torch.Generator().manual_seed(seed)
    model.actor.set_training_mode(True)
    history = []
    for epoch in tqdm(range(epochs), desc="behaviour cloning", unit="epoch", dynamic_ncols=True):
        order = torch.randperm(count, generator=generator)
        for start in range(0, count, batch_size):
            idx = order[start : start + batch_size]
            mse, nll = _losses(model, {k: v[idx] for k, v in obs.items()}, actions[idx])
            loss = mse + log_prob_weight * nll
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        history.append(imitation_loss(model, obs, actions))
        if out is not None:
            with (out / BC_FILE).open("a") as fh:
                row = {"epoch": epoch + 1, "samples": count, "imitation_mse": history[-1]}
                fh.write(json.dumps(row) + "\n")
        log.info("behaviour cloning epoch %d: imitation MSE %.4f", epoch + 1, history[-1])
    model.actor.set_training_mode(False)
    return history


def student_rollouts(
    model: SAC,
    env: gym.Env[Any, Any],
    episodes: int,
    seed: int,
    teacher: LookaheadConfig | None = None,
    progress: bool = True,
) -> tuple[dict[str, torch.Tensor], torch.Tensor, DemoStats]:
    """DAgger: the actor flies, the teacher labels every state it visits.

    Cloning alone crashed in half the episodes: the teacher never shows the states near the
    edge that the student's small errors lead to. Here the teacher replans from each visited
    state (its previous plan is only a warm start) and its first roll is the label. The
    student's own transitions (its actions, not the labels) also go into the replay buffer.
    Returns the states, the labels and the student's score.
    """
    sim = env.unwrapped.sim  # type: ignore[attr-defined]
    images, vectors, labels = [], [], []
    totals, crashes = [], []
    bar = tqdm(total=episodes * sim.preset.n_steps, unit="step", desc="DAgger",
               dynamic_ncols=True, disable=not progress)
    for episode in range(episodes):
        obs, policy, ctx = _start_episode(env, sim, teacher,
                                          TEACHER_SEED + 10_000 * seed + 5_000 + episode)
        total, done, crashed = 0.0, False, False
        while not done:
            policy.replan(sim, 0, sim.belief, ctx)
            images.append(obs["image"])
            vectors.append(obs["vector"])
            labels.append(policy.current_action(sim))
            action, _ = model.predict(obs, deterministic=True)
            action = np.asarray(action, dtype=np.float32).reshape(1)
            next_obs, reward, terminated, truncated, info = env.step(action)
            done = bool(terminated or truncated)
            _store(model, obs, next_obs, action, float(reward), bool(terminated), bool(truncated))
            obs = next_obs
            total += float(reward)
            crashed = crashed or bool(info.get("crashed", False))
            bar.update(1)
        totals.append(total)
        crashes.append(crashed)
        bar.set_postfix(reward=f"{np.mean(totals):.1f}", crash=f"{np.mean(crashes):.0%}")
    bar.close()
    states = {
        "image": torch.as_tensor(np.stack(images)),
        "vector": torch.as_tensor(np.stack(vectors)),
    }
    stats = DemoStats(episodes, len(labels), float(np.mean(totals)), float(np.mean(crashes)))
    return states, torch.as_tensor(np.array(labels, dtype=np.float32)).reshape(-1, 1), stats


def join(
    a: tuple[dict[str, torch.Tensor], torch.Tensor], b: tuple[dict[str, torch.Tensor], torch.Tensor]
) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
    """Two (states, labels) data sets as one."""
    return {k: torch.cat([a[0][k], b[0][k]]) for k in a[0]}, torch.cat([a[1], b[1]])


def warm_up_critic(model: SAC, gradient_steps: int) -> None:
    """SAC's own critic updates on the buffer (the demonstrations) with the actor frozen.

    A fresh critic's dQ/da would otherwise undo the cloned actor in SAC's first updates.
    Freezing the actor's parameters leaves SB3's update as it is: the actor loss still runs,
    but no actor weight has a gradient, so Adam leaves them alone.
    """
    # SB3 configures its logger in learn(); train() needs one before that (records nothing).
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.actor.requires_grad_(False)
    try:
        with tqdm(total=gradient_steps, desc="critic warm-up", unit="update") as bar:
            done = 0
            while done < gradient_steps:
                chunk = min(100, gradient_steps - done)
                model.train(gradient_steps=chunk, batch_size=model.batch_size)
                done += chunk
                bar.update(chunk)
    finally:
        model.actor.requires_grad_(True)


def plot_teaching(out: Path, dagger_file: str = "dagger.jsonl") -> Path | None:
    """``teaching.png``: imitation MSE per cloning epoch, and the DAgger student's reward and
    crash rate per round (from ``bc.jsonl`` and ``dagger.jsonl``)."""
    bc_path = out / BC_FILE
    if not bc_path.exists():
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [json.loads(x) for x in bc_path.read_text().splitlines() if x.strip()]
    dagger_path = out / dagger_file
    rounds = (
        [json.loads(x) for x in dagger_path.read_text().splitlines() if x.strip()]
        if dagger_path.exists()
        else []
    )
    fig, (ax_bc, ax_dg) = plt.subplots(2, 1, figsize=(7, 6))
    ax_bc.plot(range(1, len(epochs) + 1), [e["imitation_mse"] for e in epochs], color="tab:blue")
    ax_bc.set_xlabel("cloning epoch (demonstrations, then DAgger rounds)")
    ax_bc.set_ylabel("imitation MSE")
    if rounds:
        index = [r["round"] for r in rounds]
        ax_dg.plot(index, [r["reward_mean"] for r in rounds], "o-", color="tab:green")
        ax_dg.set_ylabel("student reward (DAgger episodes)")
        ax_crash = ax_dg.twinx()
        ax_crash.plot(index, [100 * r["crash_rate"] for r in rounds], "s--", color="tab:red")
        ax_crash.set_ylabel("student crash rate (%)")
        ax_dg.set_xlabel("DAgger round (flown by the actor cloned so far)")
    fig.suptitle(f"lookahead as teacher — {out.name}")
    fig.tight_layout()
    path = out / "teaching.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def save_stats(stats: DemoStats, out: Path) -> None:
    (out / "teacher.json").write_text(json.dumps(asdict(stats), indent=2) + "\n")
