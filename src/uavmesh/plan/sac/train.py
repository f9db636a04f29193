"""``train``: SB3 SAC on ``uavmesh/Exploration-v0`` with periodic evaluation and checkpoints."""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.utils import FloatSchedule, update_learning_rate
from tqdm import tqdm

import uavmesh.plan  # noqa: F401  (registers uavmesh/Exploration-v0)
from uavmesh.plan.onnx_policy import OnnxPolicy
from uavmesh.plan.sac.config import TrainConfig, TrainConfigError
from uavmesh.plan.sac.export import export_onnx
from uavmesh.plan.sac.extractor import WindowCnn
from uavmesh.plan.sac.teacher import (
    DemoStats,
    behaviour_clone,
    collect_demonstrations,
    demo_batch,
    join,
    plot_teaching,
    save_stats,
    student_rollouts,
    warm_up_critic,
)

log = logging.getLogger(__name__)

ENV_ID = "uavmesh/Exploration-v0"
EVAL_FILE = "eval.jsonl"
CHECKPOINTS = "checkpoints"
BEST_MODEL = "best.zip"
DAGGER_FILE = "dagger.jsonl"
SB3_LOGS = "sb3"


@dataclass(frozen=True)
class EvalPoint:
    """One evaluation during training."""

    step: int
    wall_s: float
    reward_mean: float
    reward_std: float
    crash_rate: float
    episodes: int


@dataclass(frozen=True)
class TrainResult:
    """What a run produced."""

    out: Path
    steps: int
    wall_s: float
    best: EvalPoint | None
    onnx_dir: Path


def make_env(config: TrainConfig) -> gym.Env[Any, Any]:
    # Training never reads the map's exact entropy (a third of a step's time with decay).
    return gym.make(ENV_ID, preset=config.preset, window=config.window, info_entropy=False)


class OnnxPredictor:
    """An exported policy directory (a shipped one) behind SB3's ``predict``."""

    def __init__(self, directory: Path) -> None:
        self.policy = OnnxPolicy(directory)

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[Any, Any]:
        return self.policy.actions(observation).reshape(1).astype(np.float32), None


def evaluate_model(
    model: SAC | OnnxPredictor, env: gym.Env[Any, Any], seeds: list[int]
) -> tuple[list[float], list[bool]]:
    """Total reward and crash flag of one deterministic episode per seed."""
    rewards, crashes = [], []
    for seed in seeds:
        obs, _info = env.reset(seed=seed)
        total, done, crashed = 0.0, False, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            crashed = crashed or bool(info.get("crashed", False))
            done = terminated or truncated
        rewards.append(total)
        crashes.append(crashed)
    return rewards, crashes


class _EvalCheckpoint(BaseCallback):
    """Every ``eval_every`` steps: evaluate on fixed seeds, log a JSON line, checkpoint."""

    def __init__(self, config: TrainConfig, started: float) -> None:
        super().__init__()
        self.config = config
        self.started = started
        self.env = make_env(config)
        self.seeds = [config.eval_seed + i for i in range(config.eval_episodes)]
        self.best: EvalPoint | None = None
        self.bar: tqdm[Any] | None = None

    def _on_training_start(self) -> None:
        self.bar = tqdm(
            total=self.config.steps,
            initial=self.num_timesteps,
            unit="step",
            desc=f"SAC {self.config.preset}",
            dynamic_ncols=True,
        )

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(1)
        if self.num_timesteps % self.config.eval_every == 0:
            self.evaluate()
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def evaluate(self) -> EvalPoint:
        rewards, crashes = evaluate_model(self.model, self.env, self.seeds)  # type: ignore[arg-type]
        point = EvalPoint(
            step=self.num_timesteps,
            wall_s=round(time.monotonic() - self.started, 1),
            reward_mean=float(np.mean(rewards)),
            reward_std=float(np.std(rewards)),
            crash_rate=float(np.mean(crashes)),
            episodes=len(rewards),
        )
        with (self.config.out / EVAL_FILE).open("a") as fh:
            fh.write(json.dumps(point.__dict__) + "\n")
        self.model.save(self.config.out / CHECKPOINTS / f"step_{self.num_timesteps:09d}.zip")
        if self.best is None or _better(point, self.best):
            self.best = point
            self.model.save(self.config.out / BEST_MODEL)
        if self.bar is not None:
            self.bar.set_postfix(reward=f"{point.reward_mean:.1f}", crash=f"{point.crash_rate:.0%}")
        log.info(
            "step %d: reward %.1f +- %.1f, crash %.0f%%",
            point.step,
            point.reward_mean,
            point.reward_std,
            100 * point.crash_rate,
        )
        return point


def _better(a: EvalPoint, b: EvalPoint) -> bool:
    """Fewer crashes first (a crash loses the aircraft), then more reward."""
    return (a.crash_rate, -a.reward_mean) < (b.crash_rate, -b.reward_mean)


def _new_model(config: TrainConfig, env: gym.Env[Any, Any]) -> SAC:
    policy_kwargs = {
        "features_extractor_class": WindowCnn,
        "features_extractor_kwargs": {"image_features": config.image_features},
        "normalize_images": False,
        "net_arch": list(config.net_arch),
        "share_features_extractor": config.share_features_extractor,
    }
    return SAC(
        "MultiInputPolicy",
        env,
        learning_rate=config.learning_rate,
        buffer_size=config.buffer_size,
        learning_starts=config.learning_starts,
        batch_size=config.batch_size,
        tau=config.tau,
        gamma=config.gamma,
        train_freq=(config.train_freq, "step"),
        gradient_steps=config.gradient_steps,
        ent_coef=config.ent_coef,
        target_update_interval=config.target_update_interval,
        policy_kwargs=policy_kwargs,
        seed=config.seed,
        device="cpu",
        verbose=0,
    )


def _change_learning_rate(model: SAC, config: TrainConfig) -> None:
    """Continue with another learning rate; the change is recorded in ``resume.jsonl``."""
    old = model.learning_rate
    model.learning_rate = config.learning_rate
    # SB3 sets every optimiser's rate from ``lr_schedule`` at each update; set both so the
    # saved checkpoints and the optimisers agree from the first step on.
    model.lr_schedule = FloatSchedule(config.learning_rate)
    for optimizer in (model.actor.optimizer, model.critic.optimizer):
        update_learning_rate(optimizer, config.learning_rate)
    with (config.out / "resume.jsonl").open("a") as fh:
        fh.write(
            json.dumps(
                {
                    "step": model.num_timesteps,
                    "learning_rate": config.learning_rate,
                    "previous_learning_rate": old,
                }
            )
            + "\n"
        )
    log.info("learning rate %s -> %s from step %d", old, config.learning_rate, model.num_timesteps)


def _clone(
    model: SAC,
    data: tuple[dict[str, torch.Tensor], torch.Tensor],
    epochs: int,
    seed: int,
    config: TrainConfig,
) -> None:
    behaviour_clone(
        model,
        data[0],
        data[1],
        epochs,
        config.bc_learning_rate,
        config.bc_log_prob_weight,
        config.batch_size,
        seed=seed,
        out=config.out,
    )


def _teach(model: SAC, config: TrainConfig) -> DemoStats:
    """Teacher demonstrations into the buffer, then cloning, DAgger and the critic warm-up."""
    env = make_env(config)
    n_steps = env.unwrapped.sim.preset.n_steps  # type: ignore[attr-defined]
    episodes = config.teacher_episodes + config.dagger_rounds * config.dagger_episodes
    if episodes * n_steps > config.buffer_size:
        raise TrainConfigError(
            f"{episodes} teacher and DAgger episodes ({episodes * n_steps} transitions at "
            f"most) do not fit in buffer_size {config.buffer_size}"
        )
    stats = collect_demonstrations(model, env, config.teacher_episodes, seed=config.seed)
    save_stats(stats, config.out)
    data = demo_batch(model, stats.transitions)
    if config.bc_epochs:
        _clone(model, data, config.bc_epochs, config.seed, config)
    for round_ in range(1, config.dagger_rounds + 1):
        states, labels, student = student_rollouts(
            model, env, config.dagger_episodes, seed=100 * config.seed + round_
        )
        with (config.out / DAGGER_FILE).open("a") as fh:
            fh.write(json.dumps({"round": round_, **student.__dict__}) + "\n")
        data = join(data, (states, labels))
        _clone(model, data, config.dagger_epochs, round_, config)
    plot_teaching(config.out, DAGGER_FILE)
    if config.critic_warmup_steps:
        warm_up_critic(model, config.critic_warmup_steps)
    return stats


def _log_updates(model: SAC, out: Path) -> None:
    """SB3's own statistics (losses, entropy coefficient, fps) into the run directory, one
    CSV per training segment: SB3's default logger would leave an empty ``SB3-<time>`` folder
    in the system's temp directory on every run, and its CSV writer truncates an existing file.
    """
    name = f"from-step-{model.num_timesteps:09d}"
    folder = out / SB3_LOGS / name
    again = 1
    while folder.exists():  # resumed from the same checkpoint as an earlier segment
        again += 1
        folder = out / SB3_LOGS / f"{name}-{again}"
    model.set_logger(configure(str(folder), ["csv"]))


def latest_checkpoint(out: Path) -> Path | None:
    found = sorted((out / CHECKPOINTS).glob("step_*.zip"))
    return found[-1] if found else None


def train(config: TrainConfig, resume: bool = False) -> TrainResult:
    """Train (or resume) one SAC run; export the best evaluated policy to ONNX in ``out``."""
    torch.set_num_threads(config.threads)
    started = time.monotonic()
    env = make_env(config)
    checkpoint = latest_checkpoint(config.out) if resume else None
    if resume and checkpoint is None:
        raise TrainConfigError(f"--resume: no checkpoint under {config.out / CHECKPOINTS}")
    if not resume:
        if config.out.exists() and any(config.out.iterdir()):
            raise TrainConfigError(
                f"{config.out} is not empty: pass --resume to continue that run or pick a new --out"
            )
        (config.out / CHECKPOINTS).mkdir(parents=True, exist_ok=True)
        config.save(config.out / "config.json")
    if checkpoint is not None:
        # The replay buffer is not checkpointed (5 GB windowed); it refills after a short
        # warm-up of one batch.
        model = SAC.load(checkpoint, env=env, device="cpu", learning_starts=0)
        if model.learning_rate != config.learning_rate:
            _change_learning_rate(model, config)
        log.info("resuming from %s at step %d", checkpoint, model.num_timesteps)
    else:
        model = _new_model(config, env)
    callback = _EvalCheckpoint(config, started)
    callback.best = _best_so_far(config.out)
    if checkpoint is None and config.teacher_episodes:
        # On --resume the buffer (and with it the demonstrations) is gone: not collected again.
        _teach(model, config)
        callback.init_callback(model)
        callback.num_timesteps = 0
        callback.evaluate()  # step 0: the warm-started policy before SAC fine-tuning
    remaining = config.steps - model.num_timesteps
    if remaining > 0:
        _log_updates(model, config.out)
        model.learn(remaining, callback=callback, reset_num_timesteps=checkpoint is None)
    model.save(config.out / "final.zip")
    if callback.best is None:
        callback.num_timesteps = model.num_timesteps
        callback.model = model
        callback.evaluate()
    best = SAC.load(config.out / BEST_MODEL, device="cpu")
    meta = {
        "preset": config.preset,
        "window": config.window,
        "steps": model.num_timesteps,
        "seed": config.seed,
        "best": callback.best.__dict__ if callback.best else None,
    }
    export_onnx(best, config.out, meta)
    plot_training(config.out)
    return TrainResult(
        config.out, model.num_timesteps, time.monotonic() - started, callback.best, config.out
    )


SELECTION_FILE = "selection.jsonl"
SELECTION_SEED = 2_000_000


def select_checkpoint(config: TrainConfig, episodes: int, last: int = 10) -> EvalPoint:
    """Re-evaluate the ``last`` checkpoints on ``episodes`` fresh validation seeds; ship the best.

    The periodic evaluation uses 10 episodes, too few to tell a 0 % from a 10 % crash rate.
    Here every candidate flies the same larger validation set (seeds disjoint from training
    evaluation and from ``uavmesh evaluate``'s defaults); the one with the fewest crashes, then
    the most reward, becomes ``best.zip`` and is exported to ONNX. Results go to
    ``selection.jsonl``.
    """
    torch.set_num_threads(config.threads)
    candidates = sorted((config.out / CHECKPOINTS).glob("step_*.zip"))[-last:]
    if not candidates:
        raise TrainConfigError(f"no checkpoint under {config.out / CHECKPOINTS}")
    env = make_env(config)
    seeds = [SELECTION_SEED + i for i in range(episodes)]
    best: tuple[EvalPoint, Path] | None = None
    for path in tqdm(candidates, desc="select checkpoint", unit="ckpt"):
        model = SAC.load(path, device="cpu")
        rewards, crashes = evaluate_model(model, env, seeds)
        point = EvalPoint(
            model.num_timesteps,
            0.0,
            float(np.mean(rewards)),
            float(np.std(rewards)),
            float(np.mean(crashes)),
            episodes,
        )
        with (config.out / SELECTION_FILE).open("a") as fh:
            fh.write(json.dumps({**point.__dict__, "checkpoint": path.name}) + "\n")
        if best is None or _better(point, best[0]):
            best = (point, path)
    assert best is not None
    point, path = best
    model = SAC.load(path, device="cpu")
    model.save(config.out / BEST_MODEL)
    meta = {
        "preset": config.preset,
        "window": config.window,
        "steps": point.step,
        "seed": config.seed,
        "best": point.__dict__,
        "selected_from": path.name,
    }
    export_onnx(model, config.out, meta)
    plot_training(config.out)
    return point


def validate_policy_dir(config: TrainConfig, directory: Path, episodes: int) -> EvalPoint:
    """An exported policy (e.g. the shipped one) on the episodes :func:`select_checkpoint`
    uses, so a new run is shipped only if it beats the old one on the same episodes."""
    env = make_env(config)
    seeds = [SELECTION_SEED + i for i in range(episodes)]
    rewards, crashes = evaluate_model(OnnxPredictor(directory), env, seeds)
    point = EvalPoint(
        -1, 0.0, float(np.mean(rewards)), float(np.std(rewards)), float(np.mean(crashes)), episodes
    )
    with (config.out / SELECTION_FILE).open("a") as fh:
        fh.write(json.dumps({**point.__dict__, "checkpoint": str(directory)}) + "\n")
    return point


def read_eval(out: Path) -> list[EvalPoint]:
    path = out / EVAL_FILE
    if not path.exists():
        return []
    return [EvalPoint(**json.loads(line)) for line in path.read_text().splitlines() if line.strip()]


def _best_so_far(out: Path) -> EvalPoint | None:
    best = None
    for point in read_eval(out):
        if best is None or _better(point, best):
            best = point
    return best


def plot_training(out: Path) -> Path | None:
    """Reward and crash rate over training steps (thesis Figs. 3.6, 3.7) as ``training.png``."""
    points = read_eval(out)
    if not points:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([p.step for p in points])
    mean = np.array([p.reward_mean for p in points])
    std = np.array([p.reward_std for p in points])
    fig, (ax_r, ax_c) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax_r.plot(steps, mean, color="tab:blue")
    ax_r.fill_between(steps, mean - std, mean + std, color="tab:blue", alpha=0.2)
    ax_r.set_ylabel("evaluation reward (mean ± std)")
    ax_c.plot(steps, [100 * p.crash_rate for p in points], color="tab:red")
    ax_c.set_ylabel("crash rate (%)")
    ax_c.set_xlabel("environment steps")
    fig.suptitle(f"SAC training — {out.name}")
    fig.tight_layout()
    path = out / "training.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
