"""A small strided CNN over the belief image plus the pose vector, for SB3's MultiInputPolicy."""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn


class WindowCnn(BaseFeaturesExtractor):
    """Strided convolutions over ``image`` (3, H, W), concatenated with ``vector``.

    The thesis used stride-1 64-channel convolutions; on two CPU cores that is ~70x slower
    for no shown gain (docs/planning.md). Footprints span a few cells, so the first layer looks at
    4x4 patches with stride 4 (the cheapest layer on CPU by far) and the rest runs on 11x11.
    """

    def __init__(self, observation_space: gym.spaces.Dict, image_features: int = 64) -> None:
        image_space = observation_space["image"]
        vector_space = observation_space["vector"]
        assert isinstance(image_space, gym.spaces.Box) and isinstance(vector_space, gym.spaces.Box)
        channels = image_space.shape[0]
        cnn = nn.Sequential(
            nn.Conv2d(channels, 16, kernel_size=4, stride=4),
            nn.ReLU(),
            nn.Conv2d(16, 32, kernel_size=3, stride=2, padding=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = cnn(torch.zeros(1, *image_space.shape)).shape[1]
        super().__init__(observation_space, features_dim=image_features + vector_space.shape[0])
        self.cnn = cnn
        self.project = nn.Sequential(nn.Linear(flat, image_features), nn.ReLU())

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        image = self.project(self.cnn(observations["image"]))
        return torch.cat([image, observations["vector"]], dim=1)
