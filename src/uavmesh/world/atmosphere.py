"""The simulated atmosphere: wind plus an optional contaminant plume, sampled at a point.

This is what a simulated UAV's sensors read::

    rng = np.random.default_rng(1)
    wind = WindField.random(rng, (100, 50))
    atmosphere = Atmosphere(wind, GaussianPlume.from_wind(wind, source=(20.0, 25.0)))
    s = atmosphere.sample(42.3, 17.8, t=12.0)          # AtmosphereSample(u, v, concentration)
    s = atmosphere.sample(42.3, 17.8, t=12.0, rng=rng, wind_noise=0.05, gas_noise=0.1)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavmesh.world.errors import WorldError
from uavmesh.world.fields import WindField
from uavmesh.world.plume import GaussianPlume

__all__ = ["Atmosphere", "AtmosphereSample"]


@dataclass(frozen=True)
class AtmosphereSample:
    """One reading: wind ``(u, v)`` in cells/s and concentration in g/m^3 (0 without plume)."""

    u: float
    v: float
    concentration: float


@dataclass(frozen=True)
class Atmosphere:
    """Wind field and optional plume over one map."""

    wind: WindField
    plume: GaussianPlume | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.wind.shape

    def sample(
        self,
        x: float,
        y: float,
        t: float = 0.0,
        *,
        rng: np.random.Generator | None = None,
        wind_noise: float = 0.0,
        gas_noise: float = 0.0,
    ) -> AtmosphereSample:
        """Read the atmosphere at cell coordinates ``(x, y)`` and time ``t``.

        With ``rng``, adds Gaussian noise: ``wind_noise`` (cells/s, standard deviation, each
        component) and ``gas_noise`` (relative, multiplicative; the reading stays >= 0).
        """
        uv = self.wind.sample(x, y, t)
        u, v = float(uv[0]), float(uv[1])
        conc = float(self.plume.concentration(x, y)) if self.plume is not None else 0.0
        if rng is not None:
            if wind_noise < 0 or gas_noise < 0:
                raise WorldError("noise levels must be >= 0")
            if wind_noise:
                u += float(rng.normal(0.0, wind_noise))
                v += float(rng.normal(0.0, wind_noise))
            if gas_noise:
                conc = max(0.0, conc * (1.0 + float(rng.normal(0.0, gas_noise))))
        elif wind_noise or gas_noise:
            raise WorldError("noisy sampling needs an rng")
        return AtmosphereSample(u, v, conc)
