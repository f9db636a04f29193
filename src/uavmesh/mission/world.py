"""The simulated world of a mission: true wind, gas plume, prior belief and starts.

Everything is drawn from the mission seed, so a mission is reproducible. The wind is the
preset's random field (docs/planning.md); the aircraft's wind probes read it through a dense grid
(bilinear between cell centres, equal to the spline on them), which costs microseconds per
sample instead of a spline solve. The plume's source sits upwind of the map centre, so the
plume crosses the map whatever the wind's direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavmesh.plan.presets import Preset
from uavmesh.world import Atmosphere, GaussianPlume, WindField, random_confidence
from uavmesh.world.sensors import ppm_from_g_m3

__all__ = ["METHANE_G_MOL", "MissionWorld", "build_world", "upwind_source"]

FloatArray = NDArray[np.float64]
Pose = tuple[float, float, float]
METHANE_G_MOL = 16.04
"""Molar mass of the simulated gas (the ``sim.gas`` default), for ppm."""
SOURCE_FRACTION = 0.7
"""The source sits this fraction of the way from the map centre to the upwind edge."""


@dataclass(frozen=True)
class MissionWorld:
    """The truth of one mission (what the sensors read) and what the planner starts from."""

    preset: Preset
    atmosphere: Atmosphere
    prior: FloatArray
    """Prior confidence ``(X, Y)``: the planner's belief before any measurement."""
    starts: tuple[Pose, ...]
    """Each aircraft's start ``(x, y, psi)`` in cells and radians."""

    @property
    def shape(self) -> tuple[int, int]:
        return self.preset.shape

    @property
    def plume(self) -> GaussianPlume:
        assert self.atmosphere.plume is not None
        return self.atmosphere.plume

    def true_wind(self) -> FloatArray:
        """The wind ``(2, X, Y)`` in cells/s."""
        return np.array(self.atmosphere.wind.grid(), dtype=np.float64)

    def true_plume_ppm(self) -> FloatArray:
        """The plume's concentration on every cell, ppm (what ``sim.gas`` reads, noise-free)."""
        field = self.plume.field(self.shape)
        return np.asarray(ppm_from_g_m3(1.0, METHANE_G_MOL) * field, dtype=np.float64)


def upwind_source(shape: tuple[int, int], mean_wind: tuple[float, float]) -> tuple[float, float]:
    """A source :data:`SOURCE_FRACTION` of the way from the centre to the upwind edge."""
    hx, hy = (shape[0] - 1) / 2.0, (shape[1] - 1) / 2.0
    u, v = mean_wind
    norm = math.hypot(u, v)
    if norm < 1e-9:
        u, v, norm = 1.0, 0.0, 1.0
    dx, dy = u / norm, v / norm
    reach = min(hx / abs(dx) if abs(dx) > 1e-9 else math.inf,
                hy / abs(dy) if abs(dy) > 1e-9 else math.inf)
    return hx - SOURCE_FRACTION * reach * dx, hy - SOURCE_FRACTION * reach * dy


def _starts(rng: np.random.Generator, preset: Preset, n: int) -> tuple[Pose, ...]:
    pad = preset.start_padding
    out = []
    for _ in range(n):
        x = float(rng.uniform(pad, preset.map_x - 1 - pad))
        y = float(rng.uniform(pad, preset.map_y - 1 - pad))
        out.append((x, y, float(rng.uniform(-math.pi, math.pi))))
    return tuple(out)


def build_world(preset: Preset, n_uavs: int, seed: int) -> MissionWorld:
    """The world of a mission: wind, plume, prior confidence and starts from ``seed``."""
    rng = np.random.default_rng(seed)
    spline = WindField.random(
        rng, preset.shape, spacing=preset.wind_spacing, amplitude=preset.wind_amplitude
    )
    prior = random_confidence(
        rng, preset.shape, spacing=preset.confidence_spacing, low=preset.confidence_low,
        high=preset.confidence_high, mode=preset.confidence_mode,
    )
    if preset.gain == "entropy":  # the entropy gain needs c < 1 (thesis-2022 clips to 1)
        prior = np.minimum(prior, 1.0 - 1e-6)
    plume = GaussianPlume.from_wind(spline, source=upwind_source(preset.shape, spline.mean()))
    atmosphere = Atmosphere(WindField.from_grid(spline.grid()), plume)
    return MissionWorld(preset, atmosphere, prior, _starts(rng, preset, n_uavs))
