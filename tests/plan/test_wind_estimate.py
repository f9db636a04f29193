"""The wind estimate's grid mean: the separable computation is the GP's own prediction."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from uavmesh.plan.wind_estimate import _select, fit_wind, grid_mean


@pytest.mark.parametrize("optimize", [False, True])
@pytest.mark.parametrize("shape", [(40, 30), (17, 9)])
def test_the_grid_mean_is_what_the_gp_predicts(optimize: bool, shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(3)
    n = 60
    x = np.column_stack((rng.integers(0, shape[0], n), rng.integers(0, shape[1], n)))
    x = np.unique(x, axis=0).astype(np.float64)  # cells, as the fit keeps them
    y = rng.normal(0.0, 0.3, (x.shape[0], 2))
    kernel = ConstantKernel(0.3**2, (1e-4, 10.0)) * RBF(15.0, (3.0, 200.0)) + \
        WhiteKernel(1e-4, (1e-10, 1e-1))
    gp = GaussianProcessRegressor(kernel=kernel, optimizer="fmin_l_bfgs_b" if optimize else None,
                                  normalize_y=False).fit(x, y)
    gx, gy = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
    predicted = gp.predict(np.column_stack((gx.ravel(), gy.ravel())).astype(np.float64))
    expected = np.stack([predicted[:, c].reshape(shape) for c in range(2)])
    assert np.allclose(grid_mean(gp, shape), expected, rtol=1e-9, atol=1e-12)


def test_the_estimate_interpolates_its_measurements() -> None:
    rows = np.array([[3.0, 4.0, 0.5, -0.2], [20.0, 10.0, -0.3, 0.1]])
    est = fit_wind(rows, (100, 60))
    assert est.shape == (2, 100, 60)
    assert est[:, 3, 4] == pytest.approx([0.5, -0.2], abs=1e-3)  # noise 1e-6: near exact
    assert est[:, 20, 10] == pytest.approx([-0.3, 0.1], abs=1e-3)
    assert np.abs(est[:, 99, 59]).max() < 1e-6  # far from both: the prior mean, 0


def test_the_fixed_fit_is_scikit_learns_to_the_bit() -> None:
    rng = np.random.default_rng(5)
    rows = np.column_stack((rng.integers(0, 60, 400), rng.integers(0, 40, 400),
                            rng.normal(0.0, 0.3, (400, 2)))).astype(np.float64)
    noise = 0.02**2
    est = fit_wind(rows, (60, 40), max_points=150, noise=noise)
    kernel = ConstantKernel(0.3**2, (1e-4, 10.0)) * RBF(15.0, (3.0, 200.0)) + \
        WhiteKernel(noise, (1e-10, 1e-1))
    kept = _select(rows, 150)
    gp = GaussianProcessRegressor(kernel=kernel, optimizer=None, normalize_y=False)
    gp.fit(kept[:, :2], kept[:, 2:4])
    np.testing.assert_array_equal(est, grid_mean(gp, (60, 40)))
