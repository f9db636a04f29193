"""The rollout's compiled passes raise the same cells, with the same values and in the same
order, as measuring step by step with numpy (the rollout's earlier form, kept here as the
reference)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmesh.plan.lookahead.kernel import footprint_box, raise_footprints


def _numpy_reference(ex, ey, lifts, add_lift, boxes, todo, steps, window, corner, size, flat):
    """Every step's values laid out first (``-inf`` outside its box), then gathered,
    compared and scattered one step at a time."""
    x_lo, x_hi, y_lo, y_hi = window
    k = todo.shape[0]
    wx, wy = x_hi - x_lo, y_hi - y_lo
    fz = ex[:, :, x_lo:x_hi, None] * ey[:, :, None, y_lo:y_hi]
    if add_lift:
        fz += lifts[:, None, None, None]
    inside = (boxes[0][:, None, x_lo:x_hi, None] & todo[:, :, None, None]) & boxes[1][
        :, None, None, y_lo:y_hi
    ]
    fz[~inside] = -np.inf
    box = np.add.outer(np.arange(wx) * size, np.arange(wy)).reshape(-1)
    cells = (corner[:, :, None] + box[None, None, :]).reshape(k, -1)
    fz = fz.reshape(k, -1)
    out: list[list[float]] = [[], [], [], []]
    for step in steps.tolist():
        z = flat.take(cells[step])
        raised = np.flatnonzero(fz[step] > z)
        flat[cells[step][raised]] = fz[step][raised]
        out[0] += [step] * raised.size
        out[1] += (raised // (wx * wy)).tolist()
        out[2] += z[raised].tolist()
        out[3] += fz[step][raised].tolist()
    return out


@st.composite
def batches(draw: st.DrawFn) -> tuple:
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    k, n, h = draw(st.integers(1, 6)), draw(st.integers(1, 4)), draw(st.integers(0, 3))
    width = 2 * h + 1
    x_lo = draw(st.integers(0, width - 1))
    x_hi = draw(st.integers(x_lo + 1, width))
    y_lo = draw(st.integers(0, width - 1))
    y_hi = draw(st.integers(y_lo + 1, width))
    size = max(x_hi - x_lo, y_hi - y_lo) + draw(st.integers(0, 3))
    ox = rng.integers(0, size - (x_hi - x_lo) + 1, (k, n))
    oy = rng.integers(0, size - (y_hi - y_lo) + 1, (k, n))
    corner = (np.arange(n)[None, :] * size + ox) * size + oy  # inside each row's own patch
    ex, ey = rng.random((k, n, width)), rng.random((k, n, width))
    lifts = rng.normal(-0.3, 0.2, k)
    flat = rng.normal(-0.2, 0.3, n * size * size)
    if draw(st.booleans()):  # a few values only: ties between a value and its cell
        ex, ey = (rng.choice([0.0, 0.5, 1.0], (k, n, width)) for _ in range(2))
        lifts = rng.choice([0.0, -0.25], k)
        flat = rng.choice([-0.25, 0.0, 0.25, 0.5], n * size * size)
    boxes = (rng.random((k, width)) < 0.8, rng.random((k, width)) < 0.8)
    todo = rng.random((k, n)) < 0.8
    steps = np.flatnonzero(rng.random(k) < 0.8)
    return (ex, ey, lifts, draw(st.booleans()), boxes, todo, steps, (x_lo, x_hi, y_lo, y_hi),
            corner, size, flat)


@settings(max_examples=200, deadline=None)
@given(batches())
def test_the_compiled_pass_raises_what_measuring_step_by_step_raises(batch: tuple) -> None:
    *args, flat = batch
    compiled_flat, reference_flat = flat.copy(), flat.copy()
    raised = raise_footprints(*args, compiled_flat)
    expected = _numpy_reference(*args, reference_flat)
    np.testing.assert_array_equal(compiled_flat, reference_flat)  # the same bits
    for got, want in zip(raised, expected, strict=True):
        np.testing.assert_array_equal(got, np.asarray(want, dtype=got.dtype))


def test_nothing_measured_raises_nothing() -> None:
    ex = ey = np.ones((2, 1, 3))
    flat = np.zeros(9)
    raised = raise_footprints(ex, ey, np.zeros(2), False, (np.ones((2, 3), bool),) * 2,
                              np.zeros((2, 1), bool), np.arange(2), (0, 3, 0, 3),
                              np.zeros((2, 1), np.int64), 3, flat)
    assert all(r.size == 0 for r in raised) and (flat == 0).all()


def _numpy_box(factor, other, lifts, floor, todo, keep_all, reach):
    """The offsets each step's box keeps, as the rollout worked them out with numpy."""
    half = factor.shape[2] // 2
    offsets = np.abs(np.arange(-half, half + 1))
    top = factor * other.max(axis=2)[:, :, None]
    top += lifts[:, None, None]
    need = top > floor[None, :, None]
    need[keep_all] = True
    need &= todo[:, :, None]
    widest = np.where(todo, reach, -1).max(axis=1)
    return need.any(axis=1) & (offsets[None, :] <= widest[:, None])


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6), st.integers(1, 4), st.integers(0, 4),
       st.booleans())
def test_the_compiled_box_keeps_the_offsets_numpy_kept(seed: int, k: int, n: int, h: int,
                                                       few: bool) -> None:
    rng = np.random.default_rng(seed)
    width = 2 * h + 1
    factor, other = rng.random((k, n, width)), rng.random((k, n, width))
    lifts, floor = rng.normal(-0.3, 0.2, k), rng.normal(0.0, 0.3, n)
    if few:  # ties between a value and its floor, and unreachable floors
        factor, other = (rng.choice([0.0, 0.5, 1.0], (k, n, width)) for _ in range(2))
        lifts = rng.choice([0.0, -0.25], k)
        floor = rng.choice([-0.25, 0.0, 0.25, np.inf], n)
    todo, keep_all = rng.random((k, n)) < 0.7, rng.random(k) < 0.2
    reach = rng.integers(0, h + 1, (k, n))
    args = (factor, other, lifts, floor, todo, keep_all, reach)
    np.testing.assert_array_equal(footprint_box(*args), _numpy_box(*args))
