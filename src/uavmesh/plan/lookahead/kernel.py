"""The rollout's sequential part, compiled: measure every step's footprints in order.

A batch's footprints must be measured step by step (each step compares with what the earlier
ones wrote), which in numpy is one gather-compare-scatter per step over a box of values laid
out in advance -- most of a lookahead round's time went into building those boxes and into
the per-step calls. Compiled with Numba, one pass computes each value where it is needed
(``ex[a] * ey[b]``, plus the step's lift) and raises the patch cell in place: the same
products, comparisons and order as the numpy version, so the same cells are raised with the
same values (no ``fastmath``: no reassociation, no fused multiply-add).

Compiled once per machine (``cache=True``, beside this module); the first call of a fresh
install takes a few seconds, which the mission spends before its clock starts (the planner's
warm-up round).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["footprint_box", "raise_footprints"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


@njit(cache=True, nogil=True)
def _raise(ex: FloatArray, ey: FloatArray, lifts: FloatArray, add_lift: bool,
           along_x: BoolArray, along_y: BoolArray, todo: BoolArray, steps: IntArray,
           x_lo: int, x_hi: int, y_lo: int, y_hi: int, corner: IntArray, size: int,
           flat: FloatArray, ev_step: IntArray, ev_row: IntArray, ev_before: FloatArray,
           ev_after: FloatArray) -> int:
    n = todo.shape[1]
    count = 0
    for k in steps:
        lift = lifts[k]
        for row in range(n):
            if not todo[k, row]:
                continue
            base = corner[k, row]
            for a in range(x_lo, x_hi):
                if not along_x[k, a]:
                    continue
                fx = ex[k, row, a]
                cell = base + (a - x_lo) * size
                for b in range(y_lo, y_hi):
                    if not along_y[k, b]:
                        continue
                    value = fx * ey[k, row, b]
                    if add_lift:
                        value = value + lift
                    at = cell + (b - y_lo)
                    before = flat[at]
                    if value > before:
                        flat[at] = value
                        ev_step[count] = k
                        ev_row[count] = row
                        ev_before[count] = before
                        ev_after[count] = value
                        count += 1
    return count


@njit(cache=True, nogil=True)
def _box(factor: FloatArray, other: FloatArray, lifts: FloatArray, floor: FloatArray,
         todo: BoolArray, keep_all: BoolArray, reach: IntArray, out: BoolArray) -> None:
    steps, rows, width = factor.shape
    half = width // 2
    for k in range(steps):
        widest = -1
        for row in range(rows):
            if todo[k, row] and reach[k, row] > widest:
                widest = reach[k, row]
        for a in range(width):
            out[k, a] = False
        for row in range(rows):
            if not todo[k, row]:
                continue
            top = other[k, row, 0]
            for b in range(1, width):
                if other[k, row, b] > top:
                    top = other[k, row, b]
            for a in range(width):
                if out[k, a] or abs(a - half) > widest:
                    continue
                if keep_all[k] or factor[k, row, a] * top + lifts[k] > floor[row]:
                    out[k, a] = True


def footprint_box(factor: FloatArray, other: FloatArray, lifts: FloatArray, floor: FloatArray,
                  todo: BoolArray, keep_all: BoolArray, reach: IntArray) -> BoolArray:
    """``(K, 2h + 1)``: the offsets along ``factor``'s axis that each step's box keeps.

    An offset is kept where some row that measures (``todo`` ``(K, N)``) reaches it
    (``reach`` ``(K, N)``: its footprint's half-width on that axis) and could raise a cell
    there: ``factor[a] * max(other) + lift`` above the row's ``floor`` (``(N,)``), or every
    offset of a step in ``keep_all`` ``(K,)``. ``factor``, ``other``: ``(K, N, 2h + 1)``.
    """
    out = np.empty((factor.shape[0], factor.shape[2]), dtype=np.bool_)
    _box(factor, other, lifts, floor, todo, keep_all, reach, out)
    return out


def raise_footprints(
    ex: FloatArray,
    ey: FloatArray,
    lifts: FloatArray,
    add_lift: bool,
    boxes: tuple[BoolArray, BoolArray],
    todo: BoolArray,
    steps: IntArray,
    window: tuple[int, int, int, int],
    corner: IntArray,
    size: int,
    flat: FloatArray,
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """Measure ``steps`` in order into ``flat`` (the candidates' patches, ``(N * S * S,)``,
    raised in place); returns every raised cell as ``(step, candidate, before, after)``, in
    the order measured (step, then candidate, then box cell).

    ``ex``, ``ey`` ``(K, N, 2h + 1)``: each step's footprint factors per axis (decay already
    divided out); ``lifts`` ``(K,)``: added to each value where ``add_lift``; ``boxes``:
    ``(K, 2h + 1)`` offsets each step's box keeps along x and y; ``todo`` ``(K, N)``: rows
    that measure; ``window``: ``(x_lo, x_hi, y_lo, y_hi)`` offsets any step keeps;
    ``corner`` ``(K, N)``: the flat index of each box's ``(x_lo, y_lo)`` cell, in patches
    of side ``size``.
    """
    x_lo, x_hi, y_lo, y_hi = window
    room = steps.size * todo.shape[1] * (x_hi - x_lo) * (y_hi - y_lo)
    ev_step = np.empty(room, dtype=np.int64)
    ev_row = np.empty(room, dtype=np.int64)
    ev_before = np.empty(room)
    ev_after = np.empty(room)
    count = _raise(ex, ey, lifts, add_lift, boxes[0], boxes[1], todo, steps, x_lo, x_hi,
                   y_lo, y_hi, corner, size, flat, ev_step, ev_row, ev_before, ev_after)
    return ev_step[:count], ev_row[:count], ev_before[:count], ev_after[:count]
