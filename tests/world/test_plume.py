"""Gaussian plume and atmosphere sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmesh.world import Atmosphere, GaussianPlume, WindField, WorldError


def plume(**kw: object) -> GaussianPlume:
    args: dict[str, object] = {"source": (10.0, 20.0), "direction": (1.0, 0.0), "speed_ms": 4.0}
    args.update(kw)
    return GaussianPlume(**args)  # type: ignore[arg-type]


def test_plume_formula_on_the_centre_line() -> None:
    p = plume(rate_g_s=2.0, release_height_m=10.0, altitude_m=10.0)
    d = 500.0  # 50 cells downwind
    sy = 0.08 * d / math.sqrt(1 + 1e-4 * d)
    sz = 0.06 * d / math.sqrt(1 + 0.0015 * d)
    expected = 2.0 / (2 * math.pi * 4.0 * sy * sz) * (1 + math.exp(-(20.0**2) / (2 * sz**2)))
    assert float(p.concentration(60.0, 20.0)) == pytest.approx(expected, rel=1e-12)
    assert p.sigmas(d)[0] == pytest.approx(sy)


def test_plume_is_zero_upwind_and_symmetric_across() -> None:
    p = plume()
    assert float(p.concentration(5.0, 20.0)) == 0.0
    assert float(p.concentration(10.0, 20.0)) == 0.0
    left, right = p.concentration(40.0, 17.0), p.concentration(40.0, 23.0)
    assert float(left) == pytest.approx(float(right), rel=1e-12)
    assert float(p.concentration(40.0, 20.0)) > float(left) > 0.0
    field = p.field((60, 40))
    assert field.shape == (60, 40) and np.all(field >= 0)
    assert np.unravel_index(field.argmax(), field.shape)[1] == 20


def test_plume_follows_mean_wind() -> None:
    grid = np.zeros((2, 30, 30))
    grid[1] = 0.3  # wind towards +y
    p = GaussianPlume.from_wind(WindField.from_grid(grid), (15.0, 5.0))
    assert p.direction == pytest.approx((0.0, 1.0))
    assert p.speed_ms == pytest.approx(3.0)
    assert float(p.concentration(15.0, 25.0)) > 0 and float(p.concentration(15.0, 2.0)) == 0
    calm = GaussianPlume.from_wind(WindField.from_grid(np.zeros((2, 8, 8))), (1.0, 1.0))
    assert calm.direction == (1.0, 0.0) and calm.speed_ms == 0.5


def test_plume_validates() -> None:
    with pytest.raises(WorldError):
        plume(stability="Z")
    with pytest.raises(WorldError):
        plume(speed_ms=0.0)
    with pytest.raises(WorldError):
        plume(direction=(0.0, 0.0))


def test_atmosphere_sample() -> None:
    wind = WindField.random(np.random.default_rng(4), (50, 40))
    atm = Atmosphere(wind, GaussianPlume.from_wind(wind, (5.0, 20.0)))
    s = atm.sample(12.3, 20.1, t=5.0)
    np.testing.assert_allclose([s.u, s.v], wind.sample(12.3, 20.1))
    assert s.concentration == pytest.approx(float(atm.plume.concentration(12.3, 20.1)))  # type: ignore[union-attr]
    a = atm.sample(12.3, 20.1, rng=np.random.default_rng(1), wind_noise=0.1, gas_noise=0.2)
    b = atm.sample(12.3, 20.1, rng=np.random.default_rng(1), wind_noise=0.1, gas_noise=0.2)
    assert a == b and a != s and a.concentration >= 0
    assert Atmosphere(wind).sample(1.0, 1.0).concentration == 0.0
    with pytest.raises(WorldError):
        atm.sample(1.0, 1.0, wind_noise=0.1)
