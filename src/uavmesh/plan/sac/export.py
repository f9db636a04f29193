"""Export a trained SB3 SAC policy to ONNX: the actor's mean action and the critic's Q."""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import SAC
from torch import nn

ACTOR_FILE = "actor.onnx"
CRITIC_FILE = "critic.onnx"
META_FILE = "policy.json"


class _MeanActor(nn.Module):
    """``tanh(mu(s))``: the deterministic action of SB3's squashed Gaussian actor."""

    def __init__(self, model: SAC) -> None:
        super().__init__()
        self.actor = model.policy.actor

    def forward(self, image: torch.Tensor, vector: torch.Tensor) -> torch.Tensor:
        obs = {"image": image, "vector": vector}
        features = self.actor.extract_features(obs, self.actor.features_extractor)
        return torch.tanh(self.actor.mu(self.actor.latent_pi(features)))


class _MinCritic(nn.Module):
    """``min(Q1, Q2)(s, a)``, the value SAC itself trusts."""

    def __init__(self, model: SAC) -> None:
        super().__init__()
        self.critic = model.policy.critic

    def forward(
        self, image: torch.Tensor, vector: torch.Tensor, action: torch.Tensor
    ) -> torch.Tensor:
        obs = {"image": image, "vector": vector}
        q_values = self.critic(obs, action)
        return torch.min(torch.cat(q_values, dim=1), dim=1, keepdim=True).values


def _sample_inputs(model: SAC) -> tuple[torch.Tensor, torch.Tensor]:
    space = model.observation_space
    image = torch.zeros((1, *space["image"].shape), dtype=torch.float32)  # type: ignore[index]
    vector = torch.zeros((1, *space["vector"].shape), dtype=torch.float32)  # type: ignore[index]
    return image, vector


def export_onnx(model: SAC, out_dir: Path, meta: dict[str, Any]) -> dict[str, Path]:
    """Write ``actor.onnx``, ``critic.onnx`` and ``policy.json`` (``meta``: preset, window, ...)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    model.policy.set_training_mode(False)
    image, vector = _sample_inputs(model)
    action = torch.zeros((1, 1), dtype=torch.float32)
    batch = {0: "batch"}
    paths = {
        "actor": out_dir / ACTOR_FILE,
        "critic": out_dir / CRITIC_FILE,
        "meta": out_dir / META_FILE,
    }
    # The TorchScript exporter is deprecated but needs no onnxscript and handles these nets.
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            _MeanActor(model),
            (image, vector),
            str(paths["actor"]),
            dynamo=False,
            input_names=["image", "vector"],
            output_names=["action"],
            dynamic_axes={"image": batch, "vector": batch, "action": batch},
        )
        torch.onnx.export(
            _MinCritic(model),
            (image, vector, action),
            str(paths["critic"]),
            dynamo=False,
            input_names=["image", "vector", "action"],
            output_names=["q"],
            dynamic_axes={"image": batch, "vector": batch, "action": batch, "q": batch},
        )
    info = {
        **meta,
        "image_shape": list(image.shape[1:]),
        "vector_shape": list(vector.shape[1:]),
        "format": "uavmesh-sac-onnx-1",
    }
    paths["meta"].write_text(json.dumps(info, indent=2) + "\n")
    return paths


def torch_outputs(
    model: SAC, image: np.ndarray, vector: np.ndarray, action: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The torch actor's mean action and min-Q for a batch: the reference for ONNX parity."""
    model.policy.set_training_mode(False)
    with torch.no_grad():
        tensors = [torch.as_tensor(a, dtype=torch.float32) for a in (image, vector, action)]
        act = _MeanActor(model)(tensors[0], tensors[1]).numpy()
        q = _MinCritic(model)(*tensors).numpy()
    return act, q
