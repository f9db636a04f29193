"""The typed configuration of one training run (validated at the edge, saved with the run)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from uavmesh.plan.errors import PlanError


class TrainConfigError(PlanError):
    """A training option is out of range or inconsistent."""


@dataclass(frozen=True)
class TrainConfig:
    """One ``uavmesh train`` run. Defaults are the thesis hyperparameters mapped to SB3.

    The thesis did 0.2 gradient updates per environment step with the target network updated
    every 20 updates: in SB3 that is ``train_freq=100`` steps, ``gradient_steps=20`` and
    ``target_update_interval=20`` (SB3 counts that interval inside one ``train`` call, so the
    target moves once per call, i.e. once per 20 updates).
    """

    out: Path
    preset: str = "uavmesh"
    window: bool = True
    steps: int = 200_000
    seed: int = 0
    gamma: float = 0.95
    tau: float = 0.007
    learning_rate: float = 5e-5
    ent_coef: float = 0.1
    batch_size: int = 256
    buffer_size: int = 100_000
    learning_starts: int = 10_000
    train_freq: int = 100
    gradient_steps: int = 20
    target_update_interval: int = 20
    net_arch: tuple[int, ...] = (256, 256)
    image_features: int = 64
    share_features_extractor: bool = False
    """SB3 trains a shared extractor through the actor only (the critic's pass runs without
    gradients and its optimiser leaves the extractor out): the critic's CNN could not learn."""
    eval_every: int = 10_000
    eval_episodes: int = 10
    eval_seed: int = 1_000_000
    threads: int = 1
    teacher_episodes: int = 0
    """Episodes of the ``lookahead`` planner put into the replay buffer before SAC learns
    (``plan/sac/teacher.py``); 0: none. They must fit in ``buffer_size``."""
    bc_epochs: int = 0
    """Behaviour-cloning epochs of the actor on the teacher's episodes before SAC learns."""
    bc_learning_rate: float = 1e-3
    bc_log_prob_weight: float = 0.01
    """Weight of the teacher action's negative log-probability beside the action MSE."""
    dagger_rounds: int = 0
    """After cloning: rounds of DAgger (the actor flies ``dagger_episodes``, the teacher
    labels every state it visits, the actor is cloned ``dagger_epochs`` on all labels)."""
    dagger_episodes: int = 4
    dagger_epochs: int = 4
    critic_warmup_steps: int = 0
    """Critic-only SAC updates on the teacher's episodes (actor frozen) after cloning."""

    def __post_init__(self) -> None:
        positive = (
            "steps",
            "batch_size",
            "buffer_size",
            "train_freq",
            "gradient_steps",
            "target_update_interval",
            "eval_every",
            "eval_episodes",
            "threads",
        )
        for name in positive:
            if getattr(self, name) < 1:
                raise TrainConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0 < self.gamma < 1 or not 0 < self.tau <= 1:
            raise TrainConfigError("gamma must be in (0, 1) and tau in (0, 1]")
        if self.learning_rate <= 0 or self.ent_coef < 0 or self.learning_starts < 0:
            raise TrainConfigError("learning_rate > 0, ent_coef >= 0, learning_starts >= 0")
        teaching = ("teacher_episodes", "bc_epochs", "critic_warmup_steps", "dagger_rounds")
        for name in teaching:
            if getattr(self, name) < 0:
                raise TrainConfigError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.dagger_episodes < 1 or self.dagger_epochs < 1:
            raise TrainConfigError("dagger_episodes and dagger_epochs must be >= 1")
        if (self.bc_epochs or self.critic_warmup_steps or self.dagger_rounds) and not (
            self.teacher_episodes
        ):
            raise TrainConfigError(
                "bc_epochs, dagger_rounds and critic_warmup_steps need teacher_episodes > 0"
            )
        if self.bc_learning_rate <= 0 or self.bc_log_prob_weight < 0:
            raise TrainConfigError("bc_learning_rate > 0 and bc_log_prob_weight >= 0")
        if not self.net_arch or min(self.net_arch) < 1:
            raise TrainConfigError("net_arch needs at least one layer of positive width")

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["out"] = str(self.out)
        data["net_arch"] = list(self.net_arch)
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise TrainConfigError(f"unknown training option(s): {', '.join(sorted(unknown))}")
        values = dict(data)
        values["out"] = Path(values["out"])
        if "net_arch" in values:
            values["net_arch"] = tuple(values["net_arch"])
        return cls(**values)

    def save(self, path: Path) -> None:
        path.write_text(json.dumps(self.to_json(), indent=2) + "\n")
