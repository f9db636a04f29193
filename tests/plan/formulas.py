"""An independent, literal implementation of the formulas of docs/planning.md for checking the env.

Whole-map, straightforward numpy: no boxes, no caches, no shared code with uavmesh.plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavmesh.plan.presets import Preset


def entropy(c: np.ndarray) -> float:
    c = np.clip(c, 1e-300, 1 - 1e-16)
    return float(np.sum(-c * np.log(c) - (1 - c) * np.log(1 - c)))


def footprint(
    preset: Preset, shape: tuple[int, int], cx: int, cy: int, u: float, v: float
) -> np.ndarray:
    var_x = max(preset.cov_scale * abs(u), preset.var_floor)
    var_y = max(preset.cov_scale * abs(v), preset.var_floor)
    x = np.arange(shape[0])[:, None]
    y = np.arange(shape[1])[None, :]
    q = (x - cx) ** 2 / var_x + (y - cy) ** 2 / var_y
    return preset.footprint_base + preset.footprint_amp * np.exp(-q / 2)


@dataclass
class FormulaWorld:
    preset: Preset
    wind: np.ndarray
    c: np.ndarray
    x: float
    y: float
    psi: float
    steps: int = 0
    crashed: bool = False

    def step(self, action: float) -> tuple[float, bool, bool]:
        """(reward, terminated, truncated) of one step, per docs/planning.md."""
        p = self.preset
        phi = max(-1.0, min(1.0, action)) * math.radians(p.max_roll_deg)
        self.psi += p.gravity / p.speed * math.tan(phi) * p.dt  # yaw first
        self.x += p.speed * math.cos(self.psi) * p.dt
        self.y += p.speed * math.sin(self.psi) * p.dt
        self.steps += 1
        self.c = 0.5 + (self.c - 0.5) * (1 - p.decay_rate * p.dt)  # decay the whole map
        cx, cy = int(np.rint(self.x)), int(np.rint(self.y))
        nx, ny = self.c.shape
        truncated = self.steps >= round(p.episode_s / p.dt)
        if not (0 <= cx <= nx - 1 and 0 <= cy <= ny - 1):
            self.crashed = True
            return p.crash_reward, True, False
        u, v = self.wind[0, cx, cy], self.wind[1, cx, cy]
        new = np.maximum(self.c, footprint(p, (nx, ny), cx, cy, u, v))
        if p.gain == "entropy":
            reward = entropy(self.c) - entropy(new)
        else:
            reward = float(np.sum(new - self.c))
        self.c = new
        if truncated:
            reward += p.expiry_reward
        return reward, False, truncated
