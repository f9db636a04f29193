"""The plume estimate from the received gas samples: a Gaussian plume fitted by least squares.

The model is the simulator's (:class:`~uavmesh.world.GaussianPlume`, stability D, release and
sampling at the default heights) carried by the *estimated* mean wind; unknown are the
source position and the release rate. The concentration is linear in the rate, so for each
candidate source the best rate is closed-form, ``r = max(0, <k, y> / <k, k>)`` with ``k``
the unit-rate concentrations at the samples; the source is found on a grid over the map
(``coarse`` cells apart), then refined on a finer grid around the best.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavmesh.world import GaussianPlume
from uavmesh.world.sensors import CELL_M, ppm_from_g_m3

__all__ = ["PlumeEstimate", "fit_plume"]

FloatArray = NDArray[np.float64]
MIN_SPEED_MS = 0.5


@dataclass(frozen=True)
class PlumeEstimate:
    """The fitted plume: source (cells), release rate (g/s), the field (ppm) and fit RMS."""

    source: tuple[float, float]
    rate_g_s: float
    field_ppm: FloatArray
    rms_ppm: float
    samples: int
    plume: GaussianPlume


def _plume(source: tuple[float, float], wind: tuple[float, float], rate: float) -> GaussianPlume:
    u, v = wind
    speed = math.hypot(u, v)
    direction = (u, v) if speed > 1e-12 else (1.0, 0.0)
    return GaussianPlume(source=source, direction=direction,
                         speed_ms=max(speed * CELL_M, MIN_SPEED_MS), rate_g_s=rate)


def _score(source: tuple[float, float], wind: tuple[float, float], xs: FloatArray,
           ys: FloatArray, y: FloatArray, to_ppm: float) -> tuple[float, float]:
    """(residual sum of squares, best rate) of a source."""
    k = _plume(source, wind, 1.0).concentration(xs, ys) * to_ppm
    kk = float(k @ k)
    if kk <= 0.0:
        return float(y @ y), 0.0
    rate = max(0.0, float(k @ y) / kk)
    resid = y - rate * k
    return float(resid @ resid), rate


def _search(candidates: list[tuple[float, float]], wind: tuple[float, float], xs: FloatArray,
            ys: FloatArray, y: FloatArray, to_ppm: float) -> tuple[float, tuple[float, float],
                                                                   float]:
    best = (math.inf, candidates[0], 0.0)
    for source in candidates:
        rss, rate = _score(source, wind, xs, ys, y, to_ppm)
        if rss < best[0]:
            best = (rss, source, rate)
    return best


def fit_plume(samples: FloatArray, mean_wind: tuple[float, float], shape: tuple[int, int], *,
              molar_mass_g_mol: float = 16.04, coarse: float = 2.0,
              fine: float = 0.25) -> PlumeEstimate | None:
    """Fit the plume to ``samples`` ``(n, 3)`` = ``(x, y, ppm)``; None without samples."""
    arr = np.asarray(samples, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] == 0 or not np.any(arr[:, 2] > 0):
        return None
    xs, ys, y = arr[:, 0], arr[:, 1], arr[:, 2]
    to_ppm = ppm_from_g_m3(1.0, molar_mass_g_mol)
    nx, ny = shape
    grid = [(float(a), float(b)) for a in np.arange(0.0, nx, coarse)
            for b in np.arange(0.0, ny, coarse)]
    _rss, (sx, sy), _rate = _search(grid, mean_wind, xs, ys, y, to_ppm)
    offsets = np.arange(-coarse, coarse + fine / 2, fine)
    local = [(sx + a, sy + b) for a in offsets for b in offsets]
    rss, source, rate = _search(local, mean_wind, xs, ys, y, to_ppm)
    plume = _plume(source, mean_wind, rate)
    field = plume.field(shape) * to_ppm
    return PlumeEstimate(source, rate, field, math.sqrt(rss / len(y)), len(y), plume)
