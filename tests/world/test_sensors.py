"""The models behind the simulated sensors: geodetic origin, standard atmosphere, ppm."""

from __future__ import annotations

import pytest

from uavmesh.world.sensors import GeoOrigin, isa_pressure_hpa, isa_temperature_c, ppm_from_g_m3


def test_geo_origin_round_trip() -> None:
    origin = GeoOrigin(46.5, 6.5, 400.0)
    lat, lon, alt = origin.cell_to_geodetic(100.0, 50.0, 120.0)  # 1 km east, 500 m north
    assert lat > 46.5 and lon > 6.5 and alt == 520.0
    assert (lat - 46.5) * 111_132 == pytest.approx(500.0, rel=0.01)
    east, north, up = origin.to_local(lat, lon, alt)
    assert (east, north, up) == pytest.approx((1000.0, 500.0, 120.0), abs=1e-6)
    with pytest.raises(ValueError):
        GeoOrigin(95.0, 0.0)


def test_standard_atmosphere_and_ppm() -> None:
    assert isa_pressure_hpa(0.0) == pytest.approx(1013.25)
    assert isa_pressure_hpa(1000.0) == pytest.approx(898.75, abs=0.1)
    assert isa_temperature_c(1000.0) == pytest.approx(8.5)
    assert ppm_from_g_m3(16.04e-3, 16.04) == pytest.approx(24.45)
