"""Run an exported SAC policy with onnxruntime only (no torch): actor and critic."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort

from uavmesh.plan.errors import PolicyError
from uavmesh.plan.policies import PolicyContext
from uavmesh.plan.sim import Observation

ACTOR_FILE = "actor.onnx"
CRITIC_FILE = "critic.onnx"
META_FILE = "policy.json"


def _session(path: Path) -> ort.InferenceSession:
    options = ort.SessionOptions()
    # Planning runs beside the radio and the ground station: one thread keeps it predictable.
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    try:
        return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own untyped errors
        raise PolicyError(f"cannot load ONNX model {path}: {exc}") from exc


class OnnxPolicy:
    """A trained policy: ``act`` is the actor's mean action, ``value`` the critic's min-Q.

    ``directory`` holds ``actor.onnx``, ``critic.onnx`` and ``policy.json`` as written by
    ``uavmesh train``. The policy is stateless, so one instance may serve every UAV.
    """

    needs_observation = True

    def __init__(self, directory: Path, name: str | None = None) -> None:
        self.directory = Path(directory)
        meta_path = self.directory / META_FILE
        if not meta_path.is_file():
            raise PolicyError(f"{self.directory} is not an exported policy: {META_FILE} is missing")
        try:
            self.meta: dict[str, Any] = json.loads(meta_path.read_text())
        except (OSError, ValueError) as exc:
            raise PolicyError(f"cannot read {meta_path}: {exc}") from exc
        self.name = name or f"sac:{self.directory.name}"
        self._actor = _session(self.directory / ACTOR_FILE)
        self._critic = _session(self.directory / CRITIC_FILE)
        self.image_shape = tuple(self.meta.get("image_shape", ()))

    @property
    def preset(self) -> str | None:
        return self.meta.get("preset")

    @property
    def window(self) -> bool:
        return bool(self.meta.get("window", True))

    def reset(self, ctx: PolicyContext) -> None:
        pass

    def _batch(self, observation: Observation) -> dict[str, np.ndarray]:
        image = np.asarray(observation["image"], dtype=np.float32)
        if self.image_shape and tuple(image.shape[-3:]) != self.image_shape:
            raise PolicyError(
                f"{self.name} expects images of shape {self.image_shape}, got {image.shape} "
                "(windowed vs full-map policy, or another map size?)"
            )
        vector = np.asarray(observation["vector"], dtype=np.float32)
        return {
            "image": image.reshape(-1, *image.shape[-3:]),
            "vector": vector.reshape(-1, vector.shape[-1]),
        }

    def actions(self, observations: Observation) -> np.ndarray:
        """Mean actions for a batch (or one) of observations, shape ``(N,)``."""
        (action,) = self._actor.run(["action"], self._batch(observations))
        return np.asarray(action, dtype=np.float64).reshape(-1)

    def values(self, observations: Observation, actions: np.ndarray) -> np.ndarray:
        """``min(Q1, Q2)`` for a batch of observations and actions, shape ``(N,)``."""
        inputs = self._batch(observations)
        inputs["action"] = np.asarray(actions, dtype=np.float32).reshape(-1, 1)
        (q,) = self._critic.run(["q"], inputs)
        return np.asarray(q, dtype=np.float64).reshape(-1)

    def act(self, observation: Observation | None, ctx: PolicyContext) -> float:
        if observation is None:
            raise PolicyError(f"{self.name} needs an observation")
        return float(self.actions(observation)[0])

    def value(self, observation: Observation, action: float) -> float:
        return float(self.values(observation, np.array([action]))[0])
