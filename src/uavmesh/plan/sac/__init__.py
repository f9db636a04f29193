"""Soft Actor-Critic training for the exploration POMDP (needs the ``train`` extra: torch, SB3).

Nothing outside this subpackage imports torch: planning and evaluation run the exported ONNX
files through :class:`uavmesh.plan.onnx_policy.OnnxPolicy`.
"""

from uavmesh.plan.sac.config import TrainConfig
from uavmesh.plan.sac.export import export_onnx
from uavmesh.plan.sac.extractor import WindowCnn
from uavmesh.plan.sac.teacher import DemoStats, behaviour_clone, collect_demonstrations
from uavmesh.plan.sac.train import TrainResult, train

__all__ = [
    "DemoStats",
    "TrainConfig",
    "TrainResult",
    "WindowCnn",
    "behaviour_clone",
    "collect_demonstrations",
    "export_onnx",
    "train",
]
