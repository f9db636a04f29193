"""The plume estimate recovers a plume's source and rate from concentration samples."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmesh.mission.plume_fit import fit_plume
from uavmesh.mission.world import METHANE_G_MOL, build_world, upwind_source
from uavmesh.plan.presets import get_preset
from uavmesh.world.sensors import ppm_from_g_m3


def test_a_noisy_plume_is_found() -> None:
    world = build_world(get_preset("uavmesh"), 2, seed=4)
    plume = world.plume
    rng = np.random.default_rng(0)
    xs, ys = rng.uniform(0, 99, 600), rng.uniform(0, 49, 600)
    ppm = plume.concentration(xs, ys) * ppm_from_g_m3(1.0, METHANE_G_MOL)
    ppm *= 1 + rng.normal(0, 0.05, ppm.shape)
    wind = world.atmosphere.wind.mean()
    est = fit_plume(np.column_stack((xs, ys, ppm)), wind, world.shape)
    assert est is not None and est.samples == 600
    assert math.dist(est.source, plume.source) < 1.5
    assert est.rate_g_s == pytest.approx(plume.rate_g_s, rel=0.2)
    assert est.field_ppm.shape == world.shape


def test_no_samples_no_estimate() -> None:
    assert fit_plume(np.zeros((0, 3)), (0.1, 0.0), (20, 10)) is None
    assert fit_plume(np.array([[1.0, 1.0, 0.0]]), (0.1, 0.0), (20, 10)) is None


def test_the_source_is_upwind_of_the_centre() -> None:
    sx, sy = upwind_source((101, 51), (1.0, 0.0))
    assert (sx, sy) == pytest.approx((50 - 0.7 * 50, 25))
    sx, sy = upwind_source((101, 51), (0.0, 0.0))  # calm: as if from the west
    assert sx < 50


def test_the_world_is_reproducible() -> None:
    a = build_world(get_preset("uavmesh"), 3, seed=9)
    b = build_world(get_preset("uavmesh"), 3, seed=9)
    assert a.starts == b.starts and np.array_equal(a.prior, b.prior)
    assert np.array_equal(a.true_wind(), b.true_wind())
    for x, y, _psi in a.starts:
        assert 10 <= x <= 89 and 10 <= y <= 39
    assert a.true_plume_ppm().max() > 1.0
