"""Models behind the simulated sensors (``sim.gps``, ``sim.pth``, ``sim.wind``, ``sim.gas``).

Pure functions and small value types, no runtime: the on-board ``Sensor`` classes that publish
them live in :mod:`uavmesh.sim.sensors` (``world`` sits below ``sim`` and never imports it).

* :class:`GeoOrigin` maps the local metric frame (x east, y north, metres; map cell = 10 m)
  to WGS-84 latitude / longitude around an origin, and back.
* :func:`isa_pressure_hpa`, :func:`isa_temperature_c`: the ICAO standard atmosphere.
* :func:`ppm_from_g_m3`: a gas concentration in g/m^3 as parts per million by volume.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "CELL_M",
    "GeoOrigin",
    "isa_pressure_hpa",
    "isa_temperature_c",
    "ppm_from_g_m3",
]

CELL_M = 10.0
"""Metres per map cell (docs/planning.md)."""

WGS84_A = 6_378_137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)

ISA_T0_K = 288.15
ISA_P0_HPA = 1013.25
ISA_LAPSE_K_M = 0.0065
ISA_G = 9.80665
ISA_R = 287.05287
MOLAR_VOLUME_L = 24.45
"""Litres per mole of an ideal gas at 25 °C and 1 atm (the usual ppm convention)."""


@dataclass(frozen=True)
class GeoOrigin:
    """A tangent-plane frame at ``(latitude, longitude, altitude)`` (degrees, degrees, metres).

    Uses the WGS-84 meridian and prime-vertical radii of curvature at the origin: accurate to
    centimetres over a few kilometres, which is the size of a mission map.
    """

    latitude: float
    longitude: float
    altitude: float = 0.0

    def __post_init__(self) -> None:
        if not -90.0 < self.latitude < 90.0:
            raise ValueError(f"origin latitude must be in (-90, 90), got {self.latitude}")
        if not -180.0 <= self.longitude <= 180.0:
            raise ValueError(f"origin longitude must be in [-180, 180], got {self.longitude}")

    @property
    def _radii(self) -> tuple[float, float]:
        phi = math.radians(self.latitude)
        s2 = math.sin(phi) ** 2
        meridian = WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2) ** 1.5
        normal = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s2)
        return meridian, normal * math.cos(phi)

    def to_geodetic(
        self, east_m: float, north_m: float, up_m: float = 0.0
    ) -> tuple[float, float, float]:
        """``(latitude, longitude, altitude)`` of a point of the local frame."""
        meridian, parallel = self._radii
        latitude = self.latitude + math.degrees(north_m / meridian)
        longitude = self.longitude + math.degrees(east_m / parallel)
        return latitude, longitude, self.altitude + up_m

    def to_local(
        self, latitude: float, longitude: float, altitude: float = 0.0
    ) -> tuple[float, float, float]:
        """``(east, north, up)`` metres of a geodetic point (inverse of :meth:`to_geodetic`)."""
        meridian, parallel = self._radii
        north = math.radians(latitude - self.latitude) * meridian
        east = math.radians(longitude - self.longitude) * parallel
        return east, north, altitude - self.altitude

    def cell_to_geodetic(
        self, x: float, y: float, up_m: float = 0.0, cell_m: float = CELL_M
    ) -> tuple[float, float, float]:
        """``to_geodetic`` of map coordinates in cells (x east, y north)."""
        return self.to_geodetic(x * cell_m, y * cell_m, up_m)


def isa_temperature_c(altitude_m: float) -> float:
    """Standard-atmosphere temperature (°C) at ``altitude_m`` (troposphere)."""
    return ISA_T0_K - ISA_LAPSE_K_M * altitude_m - 273.15


def isa_pressure_hpa(altitude_m: float) -> float:
    """Standard-atmosphere pressure (hPa) at ``altitude_m`` (troposphere)."""
    ratio = 1.0 - ISA_LAPSE_K_M * altitude_m / ISA_T0_K
    return ISA_P0_HPA * ratio ** (ISA_G / (ISA_R * ISA_LAPSE_K_M))


def ppm_from_g_m3(concentration_g_m3: float, molar_mass_g_mol: float) -> float:
    """Parts per million by volume of a gas of ``molar_mass_g_mol`` at ``concentration_g_m3``."""
    if not molar_mass_g_mol > 0:
        raise ValueError("molar mass must be > 0")
    return concentration_g_m3 * 1000.0 * MOLAR_VOLUME_L / molar_mass_g_mol
