"""Wind-field estimate from the measurements taken: Gaussian-process regression (scikit-learn).

The user of a mapping mission cares about the map, not the reward: the evaluation reports
the RMSE between the true wind and this estimate. Measurements are deduplicated by cell (a
UAV at 2 cells/s measures the same cell two or three steps in a row), then subsampled evenly
in time to at most ``max_points`` so the fit stays cheap (O(n^3)). Both components share
one kernel ``C * RBF(length_scale) + White``: by default with fixed hyperparameters close
to what maximum likelihood picks on generated fields (``C = 0.3², length_scale = 15`` cells,
white noise 1e-6 as the measurements are exact), as a fit with the optimizer costs 10-50x
more for little gain; ``optimize=True`` fits them (with scikit-learn). Fixed, the weights are
solved directly, with the arithmetic of scikit-learn's fit (the same bits, a third of the
time). The prior mean is 0 (the generator's wind is centred).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavmesh.plan.sim import Measurement

__all__ = ["fit_wind", "measurement_array", "warm_up", "wind_rmse"]

FloatArray = NDArray[np.float64]
SKLEARN_ALPHA = 1e-10
"""What scikit-learn's GP adds to its kernel's diagonal by default (``alpha``)."""


def measurement_array(measurements: Iterable[Measurement] | ArrayLike) -> FloatArray:
    """Measurements as an ``(n, 4)`` array of ``(cx, cy, u, v)``."""
    if isinstance(measurements, np.ndarray):
        arr = np.asarray(measurements, dtype=np.float64)
    else:
        items = list(measurements)  # type: ignore[arg-type]
        records = [m for m in items if isinstance(m, Measurement)]
        if records and len(records) == len(items):
            arr = np.array([(m.cx, m.cy, m.u, m.v) for m in records], dtype=np.float64)
        else:
            arr = np.asarray(items, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 4))
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"measurements must be (n, 4) rows of (x, y, u, v), got {arr.shape}")
    return arr


def _select(arr: FloatArray, max_points: int) -> FloatArray:
    # Last measurement per cell, in time order.
    _, last = np.unique(arr[::-1, :2], axis=0, return_index=True)
    keep = np.sort(arr.shape[0] - 1 - last)
    arr = arr[keep]
    if arr.shape[0] > max_points:
        idx = np.unique(np.linspace(0, arr.shape[0] - 1, max_points).round().astype(np.intp))
        arr = arr[idx]
    return arr


def fit_wind(
    measurements: Iterable[Measurement] | ArrayLike,
    shape: tuple[int, int],
    *,
    max_points: int = 150,
    length_scale: float = 15.0,
    amplitude: float = 0.3,
    noise: float = 1e-6,
    optimize: bool = False,
) -> FloatArray:
    """Estimate the wind ``(2, X, Y)`` on every cell from point measurements.

    With no measurements the estimate is 0 everywhere (the prior mean).
    """
    arr = measurement_array(measurements)
    est = np.zeros((2, *shape))
    if arr.shape[0] == 0:
        return est
    arr = _select(arr, max_points)
    if not optimize:
        # scikit-learn sets the kernel from its log-hyperparameters before fitting: the same
        # round trip gives the same bits.
        scale, length, white = (float(np.exp(t)) for t in np.log([amplitude**2, length_scale,
                                                                      noise]))
        points = arr[:, :2]
        alpha = _fixed_alpha(points, arr[:, 2:4], scale, length, white)
        return _grid_mean(scale, length, points, alpha, shape)
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    kernel = ConstantKernel(amplitude**2, (1e-4, 10.0)) * RBF(
        length_scale, (3.0, 200.0)
    ) + WhiteKernel(noise, (1e-10, 1e-1))
    gp = GaussianProcessRegressor(
        kernel=kernel, optimizer="fmin_l_bfgs_b", normalize_y=False, n_restarts_optimizer=0
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gp.fit(arr[:, :2], arr[:, 2:4])
    return grid_mean(gp, shape)


def _fixed_alpha(points: FloatArray, values: FloatArray, scale: float, length: float,
                 noise: float) -> FloatArray:
    """``K^-1 y`` of the GP with fixed hyperparameters, computed as scikit-learn's
    ``GaussianProcessRegressor.fit`` computes it (same kernel arithmetic, the same ``alpha``
    of 1e-10 on the diagonal, the same Cholesky solve: the same bits), without its estimator
    machinery and the log marginal likelihood it evaluates besides (a second Cholesky):
    ~3 ms instead of ~9 ms per mission round, on the planner thread."""
    from scipy.linalg import cho_solve, cholesky
    from scipy.spatial.distance import pdist, squareform

    n = points.shape[0]
    rbf = squareform(np.exp(-0.5 * pdist(points / length, metric="sqeuclidean")))
    np.fill_diagonal(rbf, 1)
    k = np.full((n, n), scale) * rbf + noise * np.eye(n)
    k[np.diag_indices_from(k)] += SKLEARN_ALPHA
    lower = cholesky(k, lower=True, check_finite=False)
    alpha: FloatArray = cho_solve((lower, True), values, check_finite=False)
    return alpha


def grid_mean(gp: Any, shape: tuple[int, int]) -> FloatArray:
    """The fitted GP's posterior mean on every cell, ``(2, X, Y)``: what ``gp.predict`` gives
    on the grid, computed through the RBF's separability (:func:`_grid_mean`)."""
    product = gp.kernel_.k1  # C * RBF (+ White, which is 0 between distinct inputs)
    return _grid_mean(float(product.k1.constant_value), float(product.k2.length_scale),
                      np.asarray(gp.X_train_, dtype=np.float64),
                      np.asarray(gp.alpha_, dtype=np.float64), shape)


def _grid_mean(scale: float, length: float, points: FloatArray, alpha: FloatArray,
               shape: tuple[int, int]) -> FloatArray:
    """The posterior mean on every cell of a GP with kernel ``scale * RBF(length)`` (+ white
    noise) and weights ``alpha`` (``(n, 2)``: one column per component) on ``points``.

    The kernel between a cell and a training point factors into an x and a y part, and the
    white noise adds nothing off the training inputs, so the mean on the grid is
    ``C * Ex @ diag(alpha) @ Ey.T``: 150 x (X + Y) exponentials and one small product instead
    of a kernel matrix of every cell (X * Y * 150 exponentials, ~100 ms of GIL per mission round
    on a 100 x 50 map).
    """
    ex = np.exp(-0.5 * ((np.arange(shape[0])[:, None] - points[None, :, 0]) / length) ** 2)
    ey = np.exp(-0.5 * ((np.arange(shape[1])[:, None] - points[None, :, 1]) / length) ** 2)
    est = np.empty((2, *shape))
    for c in range(2):
        est[c] = scale * (ex * alpha[None, :, c]) @ ey.T
    return est


def warm_up(shape: tuple[int, int]) -> None:
    """Fit once on two made-up points: the first fit imports SciPy's linear algebra
    (seconds on a loaded host, holding the GIL), which a real-time caller pays here,
    before its clock starts, instead of in its first round."""
    fit_wind(np.array([[1.0, 1.0, 0.1, 0.1], [5.0, 3.0, -0.1, 0.2]]), shape)


def wind_rmse(estimate: ArrayLike, truth: ArrayLike) -> float:
    """RMSE over cells and both components: ``sqrt(mean((est - true)^2))``."""
    e = np.asarray(estimate, dtype=np.float64)
    t = np.asarray(truth, dtype=np.float64)
    if e.shape != t.shape:
        raise ValueError(f"estimate {e.shape} and truth {t.shape} differ in shape")
    return float(np.sqrt(np.mean((e - t) ** 2)))
