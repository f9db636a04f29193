"""A steady Gaussian plume: the contaminant the simulated gas sensor (``sim.gas``) measures.

A point source at ``source`` (cell coordinates) releases ``rate_g_s`` grams per second at
``release_height_m``; the plume travels along the mean wind. With downwind distance ``d`` and
crosswind distance ``s`` (metres), wind speed ``U`` (m/s) and sampling altitude ``z``::

    C = rate / (2 pi U sy sz) * exp(-s^2 / (2 sy^2))
        * (exp(-(z - H)^2 / (2 sz^2)) + exp(-(z + H)^2 / (2 sz^2)))      for d > 0, else 0

(ground reflection included), in g/m^3. ``sy(d)``, ``sz(d)`` are the Briggs open-country
fits of the Pasquill-Gifford dispersion coefficients for stability class A (very unstable)
to F (very stable); D (neutral) is the default.

Map coordinates are cells; ``cell_m`` (10 m) converts them to metres and wind (cells/s)
to m/s. A calm mean wind is floored at ``min_speed_ms`` so the plume stays defined.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavmesh.world.errors import WorldError
from uavmesh.world.fields import WindField

__all__ = ["BRIGGS_RURAL", "GaussianPlume", "StabilityClass"]

StabilityClass = Literal["A", "B", "C", "D", "E", "F"]

# (ay, az, bz, pz): sy = ay d / sqrt(1 + 1e-4 d); sz = az d (1 + bz d) ** pz (d in metres).
BRIGGS_RURAL: dict[str, tuple[float, float, float, float]] = {
    "A": (0.22, 0.20, 0.0, 0.0),
    "B": (0.16, 0.12, 0.0, 0.0),
    "C": (0.11, 0.08, 0.0002, -0.5),
    "D": (0.08, 0.06, 0.0015, -0.5),
    "E": (0.06, 0.03, 0.0003, -1.0),
    "F": (0.04, 0.016, 0.0003, -1.0),
}


@dataclass(frozen=True)
class GaussianPlume:
    """A steady Gaussian plume over the planner's map.

    ``direction`` is the downwind unit vector (x, y); build one from a wind field with
    :meth:`from_wind`. :meth:`concentration` is vectorised over points, :meth:`field` gives
    the whole map ``(X, Y)``.
    """

    source: tuple[float, float]
    direction: tuple[float, float]
    speed_ms: float
    rate_g_s: float = 1.0
    release_height_m: float = 10.0
    altitude_m: float = 10.0
    stability: StabilityClass = "D"
    cell_m: float = 10.0

    def __post_init__(self) -> None:
        if self.stability not in BRIGGS_RURAL:
            raise WorldError(f"unknown stability class {self.stability!r} (A-F)")
        if not self.speed_ms > 0:
            raise WorldError(f"plume wind speed must be > 0 m/s, got {self.speed_ms}")
        norm = math.hypot(*self.direction)
        if not norm > 0:
            raise WorldError("plume direction must be a non-zero vector")
        object.__setattr__(self, "direction", (self.direction[0] / norm, self.direction[1] / norm))

    @classmethod
    def from_wind(
        cls,
        wind: WindField,
        source: tuple[float, float],
        *,
        t: float = 0.0,
        min_speed_ms: float = 0.5,
        rate_g_s: float = 1.0,
        release_height_m: float = 10.0,
        altitude_m: float = 10.0,
        stability: StabilityClass = "D",
        cell_m: float = 10.0,
    ) -> GaussianPlume:
        """A plume carried by the map's mean wind at time ``t`` (calm: along +x)."""
        u, v = wind.mean(t)
        speed = math.hypot(u, v) * cell_m
        direction = (u, v) if math.hypot(u, v) > 1e-12 else (1.0, 0.0)
        return cls(
            source=(float(source[0]), float(source[1])),
            direction=direction,
            speed_ms=max(speed, min_speed_ms),
            rate_g_s=rate_g_s,
            release_height_m=release_height_m,
            altitude_m=altitude_m,
            stability=stability,
            cell_m=cell_m,
        )

    def sigmas(self, downwind_m: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Dispersion coefficients ``(sigma_y, sigma_z)`` in metres at downwind distances."""
        d = np.asarray(downwind_m, dtype=np.float64)
        ay, az, bz, pz = BRIGGS_RURAL[self.stability]
        sy = ay * d / np.sqrt(1.0 + 1e-4 * d)
        sz = az * d * (1.0 + bz * d) ** pz
        return sy, sz

    def concentration(self, x: ArrayLike, y: ArrayLike) -> NDArray[np.float64]:
        """Concentration (g/m^3) at cell coordinates ``x, y`` (broadcast), 0 upwind."""
        xs = np.asarray(x, dtype=np.float64)
        ys = np.asarray(y, dtype=np.float64)
        dx = (xs - self.source[0]) * self.cell_m
        dy = (ys - self.source[1]) * self.cell_m
        ex, ey = self.direction
        down = dx * ex + dy * ey
        cross = -dx * ey + dy * ex
        ahead = down > 0.0
        d = np.where(ahead, down, 1.0)
        sy, sz = self.sigmas(d)
        h = self.release_height_m
        z = self.altitude_m
        vertical = np.exp(-((z - h) ** 2) / (2 * sz**2)) + np.exp(-((z + h) ** 2) / (2 * sz**2))
        c = self.rate_g_s / (2 * math.pi * self.speed_ms * sy * sz)
        c = c * np.exp(-(cross**2) / (2 * sy**2)) * vertical
        out: NDArray[np.float64] = np.where(ahead, c, 0.0)
        return out

    def field(self, shape: tuple[int, int]) -> NDArray[np.float64]:
        """Concentration on every cell centre of an ``(X, Y)`` map."""
        gx, gy = np.meshgrid(
            np.arange(shape[0], dtype=np.float64),
            np.arange(shape[1], dtype=np.float64),
            indexing="ij",
        )
        return self.concentration(gx, gy)
