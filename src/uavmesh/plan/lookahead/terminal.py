"""What lies beyond the horizon: a terminal value for a plan's end, and the fleet's territory.

A horizon of tens of steps sees a few cells ahead (0.4 cells a step on both presets), so
without a value beyond it a plan cannot tell an end pose facing unmapped ground from one
facing ground just mapped, and UAVs planning alone drift into the same region. The terminal
value of an end cell is the mean *potential gain* of the cells within ``radius`` (what a
peak footprint measurement would gain in each, on the plan's belief) as a fraction of the
most a cell can gain (from the preset's lowest confidence), times ``weight``: the same
weight means the same on both presets' reward scales.

With several UAVs planning in turns (``territory``) the potential is also scaled down near
the end cells of the UAVs that planned before, by ``1 - exp(-d² / (2 sigma²))``: a soft claim
on the region each is heading for, so the next one heads elsewhere. Alone, no claims.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from uavmesh.plan.presets import Preset

__all__ = ["TerminalValue", "potential_gain"]

FloatArray = NDArray[np.float64]


def _gain_measure(c: FloatArray, entropy: bool) -> FloatArray:
    if not entropy:
        return c
    q = np.clip(1.0 - c, 1e-12, 1.0)
    p = np.clip(c, 1e-12, 1.0)
    out: FloatArray = p * np.log(p) + q * np.log(q)
    return out


def potential_gain(preset: Preset, confidence: FloatArray) -> FloatArray:
    """Per cell, the gain of raising it to the footprint's peak (0 where it is higher)."""
    peak = preset.footprint_base + preset.footprint_amp
    entropy = preset.gain == "entropy"
    raised = np.maximum(confidence, peak)
    out: FloatArray = _gain_measure(raised, entropy) - _gain_measure(confidence, entropy)
    return np.maximum(out, 0.0)


def _box_mean(values: FloatArray, radius: int) -> FloatArray:
    """Mean over the ``(2 radius + 1)²`` box around each cell, clipped to the map."""
    nx, ny = values.shape
    integral = np.zeros((nx + 1, ny + 1))
    integral[1:, 1:] = values.cumsum(axis=0).cumsum(axis=1)
    ix = np.arange(nx)
    iy = np.arange(ny)
    x0 = np.clip(ix - radius, 0, nx)[:, None]
    x1 = np.clip(ix + radius + 1, 0, nx)[:, None]
    y0 = np.clip(iy - radius, 0, ny)[None, :]
    y1 = np.clip(iy + radius + 1, 0, ny)[None, :]
    total = integral[x1, y1] - integral[x0, y1] - integral[x1, y0] + integral[x0, y0]
    out: FloatArray = total / ((x1 - x0) * (y1 - y0))
    return out


class TerminalValue:
    """``weight`` x the mean potential gain around an end cell (see the module docstring)."""

    def __init__(
        self,
        preset: Preset,
        confidence: FloatArray,
        weight: float,
        radius: int,
        claims: Sequence[tuple[float, float]] = (),
        sigma: float = 0.0,
    ) -> None:
        potential = potential_gain(preset, confidence)
        lowest = potential_gain(preset, np.full((1, 1), preset.confidence_low))
        potential = potential / max(float(lowest[0, 0]), 1e-12)
        if claims and sigma > 0:
            gx = np.arange(preset.shape[0], dtype=np.float64)[:, None]
            gy = np.arange(preset.shape[1], dtype=np.float64)[None, :]
            for x, y in claims:
                potential = potential * (
                    1.0 - np.exp(((gx - x) ** 2 + (gy - y) ** 2) * (-0.5 / sigma**2))
                )
        self.values = weight * _box_mean(potential, radius)

    def __call__(self, x: FloatArray, y: FloatArray) -> FloatArray:
        nx, ny = self.values.shape
        cx = np.clip(np.rint(x).astype(np.int64), 0, nx - 1)
        cy = np.clip(np.rint(y).astype(np.int64), 0, ny - 1)
        out: FloatArray = self.values[cx, cy]
        return out
