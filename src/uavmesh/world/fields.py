"""Wind and confidence fields on the planner's cell grid (docs/planning.md).

Maps are arrays indexed ``[x, y]`` of shape ``(X, Y)``; cell ``(i, j)`` is centred on the
integer coordinates ``(i, j)``, so the map covers ``[-0.5, X - 0.5) x [-0.5, Y - 0.5)``.
A vector field has a leading component axis: wind is ``(2, X, Y)`` holding ``(u, v)`` in
cells per second (one cell is 10 m where metres matter, so 0.5 cells/s is 5 m/s).

Both generators draw random values on a sparse, regular grid of control points spanning the
map (``n // spacing + 1`` points along an axis of ``n`` cells, the first on cell 0 and the
last on cell ``n - 1``) and interpolate them with a tensor-product cubic spline (scipy's
:class:`~scipy.interpolate.CubicSpline`, not-a-knot; with three control points that is a
parabola, with two a line, with one a constant). Interpolation is linear in the control
values, so it is done with cached weight matrices: ``dense = Wx @ control @ Wy.T``.

* :func:`random_wind` / :meth:`WindField.random` -- control values uniform in
  ``[-amplitude, amplitude]`` (default 0.5, spacing 25), optionally several key frames
  ``period_s`` apart, blended linearly in time (time-varying wind).
* :func:`random_confidence` -- control values uniform in ``[0, 1]`` (spacing 10),
  interpolated, then either scaled min-max into ``[low, high]`` (``mode="scale"``, the
  ``uavmesh`` preset: ``[0.5, 0.95]``) or clipped to it (``mode="clip"``, ``thesis-2022``:
  ``[0, 1]``).
"""

from __future__ import annotations

import functools
import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavmesh.world.errors import FieldShapeError

__all__ = [
    "ConfidenceMode",
    "WindField",
    "control_shape",
    "cubic_interpolate",
    "interpolation_weights",
    "random_confidence",
    "random_wind",
]

FloatArray = NDArray[np.float64]
ConfidenceMode = Literal["scale", "clip"]


def control_shape(shape: tuple[int, int], spacing: int) -> tuple[int, int]:
    """Number of control points along each axis: one per ``spacing`` cells, plus one."""
    if spacing < 1:
        raise FieldShapeError(f"control-point spacing must be >= 1, got {spacing}")
    _check_shape(shape)
    return (shape[0] // spacing + 1, shape[1] // spacing + 1)


def _check_shape(shape: tuple[int, int]) -> None:
    if len(shape) != 2 or shape[0] < 1 or shape[1] < 1:
        raise FieldShapeError(f"a map shape is two positive sizes (X, Y), got {shape!r}")


def _spline_weights(n_control: int, length: int, points: FloatArray) -> FloatArray:
    """Weights ``W`` (len(points), n_control) with ``spline(points) = W @ control``.

    Control points sit at ``linspace(0, length - 1, n_control)``.
    """
    if n_control == 1 or length == 1:
        return np.ones((points.size, n_control)) / n_control
    from scipy.interpolate import CubicSpline

    knots = np.linspace(0.0, length - 1.0, n_control)
    spline = CubicSpline(knots, np.eye(n_control), axis=0, bc_type="not-a-knot")
    weights: FloatArray = np.asarray(spline(points), dtype=np.float64)
    return weights


@functools.lru_cache(maxsize=64)
def interpolation_weights(n_control: int, length: int) -> FloatArray:
    """Cached, read-only weights (length, n_control) that interpolate onto cells 0..length-1."""
    weights = _spline_weights(n_control, length, np.arange(length, dtype=np.float64))
    weights.setflags(write=False)
    return weights


def cubic_interpolate(control: ArrayLike, shape: tuple[int, int]) -> FloatArray:
    """Interpolate control values ``(..., nx, ny)`` onto the cells of an ``(X, Y)`` map.

    Returns a new array ``(..., X, Y)``; the spline passes exactly through the control values
    at the control points (``linspace(0, X - 1, nx)`` by ``linspace(0, Y - 1, ny)``).
    """
    _check_shape(shape)
    values = np.asarray(control, dtype=np.float64)
    if values.ndim < 2:
        raise FieldShapeError(f"control values need at least 2 axes, got shape {values.shape}")
    nx, ny = values.shape[-2:]
    wx = interpolation_weights(nx, shape[0])
    wy = interpolation_weights(ny, shape[1])
    dense: FloatArray = np.matmul(np.matmul(wx, values), wy.T)
    return dense


def random_wind(
    rng: np.random.Generator,
    shape: tuple[int, int],
    *,
    spacing: int = 25,
    amplitude: float = 0.5,
    frames: int = 1,
) -> FloatArray:
    """Draw wind control values: ``(frames, 2, nx, ny)`` uniform in ``[-amplitude, amplitude]``."""
    nx, ny = control_shape(shape, spacing)
    if frames < 1:
        raise FieldShapeError(f"a wind field needs at least one frame, got {frames}")
    values: FloatArray = rng.uniform(-amplitude, amplitude, size=(frames, 2, nx, ny))
    return values


def random_confidence(
    rng: np.random.Generator,
    shape: tuple[int, int],
    *,
    spacing: int = 10,
    low: float = 0.5,
    high: float = 0.95,
    mode: ConfidenceMode = "scale",
) -> FloatArray:
    """A prior confidence map ``(X, Y)``: sparse uniform [0, 1] control values, cubic spline.

    ``mode="scale"`` maps the interpolated field's min..max affinely onto ``[low, high]`` (a
    flat field becomes ``(low + high) / 2``); ``mode="clip"`` clips it to ``[low, high]``.
    """
    if not low <= high:
        raise FieldShapeError(f"confidence range needs low <= high, got [{low}, {high}]")
    control = rng.uniform(0.0, 1.0, size=control_shape(shape, spacing))
    dense = cubic_interpolate(control, shape)
    if mode == "scale":
        lo = float(dense.min())
        hi = float(dense.max())
        if hi - lo <= 1e-12:
            dense.fill(0.5 * (low + high))
        else:
            dense -= lo
            dense *= (high - low) / (hi - lo)
            dense += low
            np.clip(dense, low, high, out=dense)  # rounding only
    elif mode == "clip":
        np.clip(dense, low, high, out=dense)
    else:
        raise FieldShapeError(f"unknown confidence mode {mode!r} (use 'scale' or 'clip')")
    return dense


class WindField:
    """A wind field ``(u, v)`` over an ``(X, Y)`` map, static or time-varying.

    The field is held as dense key frames ``(K, 2, X, Y)``; with ``K > 1`` frame ``k`` is the
    wind at time ``k * period_s`` and the wind in between is blended linearly (after the last
    frame the last one holds). When the field was built from control points
    (:meth:`random`, :meth:`from_control`) :meth:`sample` evaluates the same cubic spline at
    any point; a field built from a dense grid (:meth:`from_grid`) samples bilinearly.

    Build one::

        rng = np.random.default_rng(0)
        wind = WindField.random(rng, (100, 50))           # docs/planning.md defaults
        u, v = wind.at_cell(10, 20)                       # wind in cell (10, 20)
        uv = wind.sample(12.3, 20.7)                      # array([u, v]) at a point
        grid = wind.grid()                                # (2, 100, 50)
    """

    def __init__(
        self,
        frames: ArrayLike,
        *,
        period_s: float | None = None,
        control: ArrayLike | None = None,
    ) -> None:
        arr = np.array(frames, dtype=np.float64)
        if arr.ndim == 3:
            arr = arr[np.newaxis]
        if arr.ndim != 4 or arr.shape[1] != 2 or arr.shape[2] < 1 or arr.shape[3] < 1:
            raise FieldShapeError(
                f"wind frames must be (2, X, Y) or (K, 2, X, Y), got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise FieldShapeError("wind field contains NaN or infinite values")
        if arr.shape[0] > 1 and (period_s is None or not period_s > 0):
            raise FieldShapeError("a time-varying wind field needs period_s > 0")
        arr.setflags(write=False)
        self._frames = arr
        self._period = float(period_s) if period_s is not None else None
        self._control: FloatArray | None = None
        if control is not None:
            ctrl = np.array(control, dtype=np.float64)
            if ctrl.ndim == 3:
                ctrl = ctrl[np.newaxis]
            if ctrl.ndim != 4 or ctrl.shape[:2] != arr.shape[:2]:
                raise FieldShapeError(
                    f"control shape {ctrl.shape} does not match frames {arr.shape}"
                )
            ctrl.setflags(write=False)
            self._control = ctrl

    # -- constructors ---------------------------------------------------------------------

    @classmethod
    def from_grid(cls, grid: ArrayLike) -> WindField:
        """A static field from a dense ``(2, X, Y)`` array (sampled bilinearly off-cell)."""
        return cls(grid)

    @classmethod
    def from_control(
        cls, control: ArrayLike, shape: tuple[int, int], *, period_s: float | None = None
    ) -> WindField:
        """A field from control values ``(2, nx, ny)`` or key frames ``(K, 2, nx, ny)``."""
        ctrl = np.asarray(control, dtype=np.float64)
        if ctrl.ndim == 3:
            ctrl = ctrl[np.newaxis]
        return cls(cubic_interpolate(ctrl, shape), period_s=period_s, control=ctrl)

    @classmethod
    def random(
        cls,
        rng: np.random.Generator,
        shape: tuple[int, int],
        *,
        spacing: int = 25,
        amplitude: float = 0.5,
        period_s: float | None = None,
        duration_s: float = 100.0,
    ) -> WindField:
        """A random field per docs/planning.md; time-varying with key frames every ``period_s``.

        A time-varying field gets ``ceil(duration_s / period_s) + 1`` key frames; its first
        frame equals the static field drawn from the same generator state.
        """
        frames = 1
        if period_s is not None:
            if not period_s > 0:
                raise FieldShapeError(f"period_s must be > 0, got {period_s}")
            frames = math.ceil(duration_s / period_s) + 1
        ctrl = random_wind(rng, shape, spacing=spacing, amplitude=amplitude, frames=frames)
        return cls.from_control(ctrl, shape, period_s=period_s if frames > 1 else None)

    # -- properties -----------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        """Map size ``(X, Y)``."""
        return (int(self._frames.shape[2]), int(self._frames.shape[3]))

    @property
    def time_varying(self) -> bool:
        return self._frames.shape[0] > 1

    @property
    def period_s(self) -> float | None:
        return self._period

    @property
    def frames(self) -> FloatArray:
        """The key frames ``(K, 2, X, Y)`` (read-only)."""
        return self._frames

    @property
    def control(self) -> FloatArray | None:
        """Control values ``(K, 2, nx, ny)`` when built from control points (read-only)."""
        return self._control

    # -- evaluation -----------------------------------------------------------------------

    def _blend(self, t: float) -> tuple[int, int, float]:
        """Frame indices and weight of the second for time ``t``."""
        k = self._frames.shape[0]
        if k == 1 or self._period is None or t <= 0.0:
            return 0, 0, 0.0
        pos = t / self._period
        i = math.floor(pos)
        if i >= k - 1:
            return k - 1, k - 1, 0.0
        return i, i + 1, pos - i

    def grid(self, t: float = 0.0) -> FloatArray:
        """The dense wind ``(2, X, Y)`` at time ``t`` (a read-only view when static)."""
        i, j, a = self._blend(t)
        if a == 0.0:
            return self._frames[i]
        out: FloatArray = (1.0 - a) * self._frames[i] + a * self._frames[j]
        return out

    def at_cell(self, cx: int, cy: int, t: float = 0.0) -> tuple[float, float]:
        """Wind ``(u, v)`` in cell ``(cx, cy)`` at time ``t`` (cell must be on the map)."""
        i, j, a = self._blend(t)
        fi = self._frames[i]
        if a == 0.0:
            return float(fi[0, cx, cy]), float(fi[1, cx, cy])
        fj = self._frames[j]
        return (
            float((1.0 - a) * fi[0, cx, cy] + a * fj[0, cx, cy]),
            float((1.0 - a) * fi[1, cx, cy] + a * fj[1, cx, cy]),
        )

    def mean(self, t: float = 0.0) -> tuple[float, float]:
        """Mean wind ``(u, v)`` over the map at time ``t``."""
        g = self.grid(t)
        return float(g[0].mean()), float(g[1].mean())

    def sample(self, x: ArrayLike, y: ArrayLike, t: float = 0.0) -> FloatArray:
        """Wind at continuous coordinates: array ``(2,) + broadcast(x, y).shape``.

        Coordinates are clamped to the map (``[0, X-1] x [0, Y-1]``): off the map the wind
        of the nearest edge holds. Fields with control points evaluate their cubic spline
        (equal to :meth:`grid` on cell centres); dense-grid fields interpolate bilinearly.
        """
        xs, ys = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, np.float64))
        out_shape = xs.shape
        nx_map, ny_map = self.shape
        px = np.clip(xs.ravel(), 0.0, nx_map - 1.0)
        py = np.clip(ys.ravel(), 0.0, ny_map - 1.0)
        i, j, a = self._blend(t)
        if self._control is not None:
            ctrl = (
                self._control[i] if a == 0.0 else (1 - a) * self._control[i] + a * self._control[j]
            )
            wx = _spline_weights(ctrl.shape[1], nx_map, px)  # (n, nx)
            wy = _spline_weights(ctrl.shape[2], ny_map, py)  # (n, ny)
            vals = np.einsum("pa,cab,pb->cp", wx, ctrl, wy)
        else:
            vals = self._bilinear(self.grid(t), px, py)
        result: FloatArray = vals.reshape((2, *out_shape))
        return result

    @staticmethod
    def _bilinear(grid: FloatArray, px: FloatArray, py: FloatArray) -> FloatArray:
        nx_map, ny_map = grid.shape[1:]
        x0 = np.minimum(np.floor(px).astype(np.intp), max(nx_map - 2, 0))
        y0 = np.minimum(np.floor(py).astype(np.intp), max(ny_map - 2, 0))
        x1 = np.minimum(x0 + 1, nx_map - 1)
        y1 = np.minimum(y0 + 1, ny_map - 1)
        fx = px - x0
        fy = py - y0
        out: FloatArray = (
            grid[:, x0, y0] * (1 - fx) * (1 - fy)
            + grid[:, x1, y0] * fx * (1 - fy)
            + grid[:, x0, y1] * (1 - fx) * fy
            + grid[:, x1, y1] * fx * fy
        )
        return out

    def __repr__(self) -> str:
        kind = (
            f"{self._frames.shape[0]} frames every {self._period} s"
            if self.time_varying
            else "static"
        )
        return f"WindField(shape={self.shape}, {kind})"
