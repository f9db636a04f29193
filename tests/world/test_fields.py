"""Wind and confidence field generators (docs/planning.md)."""

from __future__ import annotations

import numpy as np
import pytest

from uavmesh.world import (
    FieldShapeError,
    WindField,
    control_shape,
    cubic_interpolate,
    random_confidence,
    random_wind,
)


def test_control_shapes_match_design() -> None:
    assert control_shape((100, 50), 25) == (5, 3)
    assert control_shape((100, 50), 10) == (11, 6)
    assert control_shape((50, 100), 25) == (3, 5)  # thesis-2022 wind
    assert control_shape((50, 100), 10) == (6, 11)  # thesis-2022 prior confidence
    with pytest.raises(FieldShapeError):
        control_shape((10, 10), 0)
    with pytest.raises(FieldShapeError):
        control_shape((0, 10), 5)


def test_interpolation_is_exact_at_control_points_and_reproduces_constants() -> None:
    rng = np.random.default_rng(1)
    ctrl = rng.uniform(-0.5, 0.5, size=(2, 5, 3))
    wind = WindField.from_control(ctrl, (100, 50))
    xs = np.linspace(0, 99, 5)
    ys = np.linspace(0, 49, 3)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    np.testing.assert_allclose(wind.sample(gx, gy), ctrl, atol=1e-12)
    # Corners are cells, so the dense grid passes through them too.
    np.testing.assert_allclose(wind.grid()[:, 0, 0], ctrl[:, 0, 0], atol=1e-12)
    np.testing.assert_allclose(wind.grid()[:, 99, 49], ctrl[:, 4, 2], atol=1e-12)
    flat = cubic_interpolate(np.full((3, 5), 0.7), (50, 100))
    np.testing.assert_allclose(flat, 0.7, atol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_interpolation_handles_few_control_points(n: int) -> None:
    ctrl = np.linspace(0.0, 1.0, n)[:, None] * np.ones((n, 2))
    dense = cubic_interpolate(ctrl, (30, 7))
    assert dense.shape == (30, 7)
    if n >= 2:  # a linear ramp stays linear under not-a-knot cubic splines
        np.testing.assert_allclose(dense[:, 0], np.linspace(0.0, 1.0, 30), atol=1e-12)
    else:
        np.testing.assert_allclose(dense, 0.0)


def test_spline_sample_agrees_with_grid_on_cells() -> None:
    wind = WindField.random(np.random.default_rng(2), (100, 50))
    cx = np.array([0, 7, 33, 99])
    cy = np.array([0, 13, 49, 25])
    np.testing.assert_allclose(wind.sample(cx, cy), wind.grid()[:, cx, cy], atol=1e-12)
    assert wind.sample(3.5, 4.5).shape == (2,)
    assert wind.sample(np.zeros((4, 3)), np.zeros((4, 3))).shape == (2, 4, 3)
    # Off the map the nearest edge holds.
    np.testing.assert_allclose(wind.sample(-10.0, 60.0), wind.grid()[:, 0, 49], atol=1e-12)
    u, v = wind.at_cell(7, 13)
    assert (u, v) == (wind.grid()[0, 7, 13], wind.grid()[1, 7, 13])


def test_random_wind_is_seeded_and_in_range() -> None:
    a = random_wind(np.random.default_rng(5), (100, 50))
    b = random_wind(np.random.default_rng(5), (100, 50))
    assert a.shape == (1, 2, 5, 3)
    np.testing.assert_array_equal(a, b)
    assert np.all(np.abs(a) <= 0.5)
    w = WindField.random(np.random.default_rng(5), (100, 50))
    assert not w.time_varying
    assert np.abs(w.grid()).max() < 1.0  # spline overshoot stays small
    assert w.grid().flags.writeable is False


def test_random_confidence_scale_and_clip() -> None:
    c = random_confidence(np.random.default_rng(3), (100, 50))
    assert c.shape == (100, 50)
    assert c.min() == pytest.approx(0.5) and c.max() == pytest.approx(0.95)
    t = random_confidence(np.random.default_rng(3), (50, 100), low=0.0, high=1.0, mode="clip")
    assert t.shape == (50, 100)
    assert t.min() >= 0.0 and t.max() <= 1.0
    with pytest.raises(FieldShapeError):
        random_confidence(np.random.default_rng(3), (10, 10), low=0.9, high=0.1)
    with pytest.raises(FieldShapeError):
        random_confidence(np.random.default_rng(3), (10, 10), mode="bogus")  # type: ignore[arg-type]


def test_time_varying_wind_blends_key_frames() -> None:
    static = WindField.random(np.random.default_rng(9), (40, 30))
    wind = WindField.random(np.random.default_rng(9), (40, 30), period_s=10.0, duration_s=30.0)
    assert wind.time_varying and wind.frames.shape == (4, 2, 40, 30)
    np.testing.assert_array_equal(wind.grid(0.0), static.grid())
    mid = 0.5 * (wind.frames[1] + wind.frames[2])
    np.testing.assert_allclose(wind.grid(15.0), mid, atol=1e-12)
    np.testing.assert_array_equal(wind.grid(1000.0), wind.frames[3])
    u, v = wind.at_cell(3, 4, 15.0)
    assert u == pytest.approx(mid[0, 3, 4]) and v == pytest.approx(mid[1, 3, 4])
    np.testing.assert_allclose(wind.sample(3, 4, 15.0), mid[:, 3, 4], atol=1e-12)
    assert wind.mean(15.0) == pytest.approx((mid[0].mean(), mid[1].mean()))


def test_dense_grid_field_samples_bilinearly() -> None:
    grid = np.zeros((2, 4, 3))
    grid[0] = np.arange(4)[:, None]
    grid[1] = np.arange(3)[None, :] * 2.0
    wind = WindField.from_grid(grid)
    np.testing.assert_allclose(wind.sample(1.5, 0.5), [1.5, 1.0])
    np.testing.assert_allclose(wind.sample(3.0, 2.0), [3.0, 4.0])
    np.testing.assert_allclose(wind.sample(9.0, -3.0), [3.0, 0.0])


def test_bad_wind_arrays_are_rejected() -> None:
    with pytest.raises(FieldShapeError):
        WindField(np.zeros((3, 4, 4)))
    with pytest.raises(FieldShapeError):
        WindField(np.zeros((2, 2, 4, 4)))  # several frames need a period
    with pytest.raises(FieldShapeError):
        WindField(np.full((2, 4, 4), np.nan))
    with pytest.raises(FieldShapeError):
        WindField.random(np.random.default_rng(0), (10, 10), period_s=-1.0)
