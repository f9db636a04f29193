"""Batch rollout of roll sequences on the belief: poses, loiter safety and exact rewards.

Each candidate gets a local patch of the belief (the cells its footprints can reach within
the horizon) around its start pose -- one patch copied for all when they share the pose, as
one UAV's search does; the fleet's fallback plans are scored in one batch from their own
poses. Every step's footprint box (as wide along each axis as they reach, less the tails
that lie below everything in the patch) is worked out for the whole batch at once; then one
compiled pass (:mod:`~uavmesh.plan.lookahead.kernel`) measures the steps in order -- the
only part that must run in order -- raising patch cells in place, and the gains of all
raised cells are evaluated in one pass at the end. No simulator copies.

The reward is the environment's: step ``k`` flies (yaw first, then position, the same
arithmetic as :meth:`~uavmesh.plan.sim.ExplorationSim.step`), decays the map, then measures
with the footprint of :meth:`~uavmesh.plan.belief.BeliefMap.footprint_at` (same box, same
values). Decay is handled without touching the patch: cells are stored as ``c - 0.5``
scaled to the plan's start, ``c_k = 0.5 + z * k_d**k``, so a measurement at step ``k``
writes ``max(z, (f - 0.5) / k_d**k)``. Values agree with the simulator's to rounding.

**Loiter safety.** A constant max-bank turn from a pose flies a regular polygon: side
``d = v dt``, exterior angle ``w = g / v tan(phi_max) dt``, so every later position lies on
the circle of radius ``d / (2 sin(|w| / 2))`` around a centre fixed by the pose. A pose is
loiter-safe (in one direction) when that circle stays inside the map's cells with a margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavmesh.plan.lookahead.kernel import footprint_box, raise_footprints
from uavmesh.plan.presets import Preset

__all__ = ["BatchRollout", "FootprintTable", "Trajectories", "fly", "loiter_direction"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
TWO_PI = 2.0 * math.pi
EDGE_MARGIN = 1e-6
"""Cells of slack kept from a cell boundary at the map's edge (predicted vs flown rounding)."""


@dataclass
class Trajectories:
    """Poses after each step, ``(N, T)`` each, of ``N`` candidates over ``T`` steps."""

    x: FloatArray
    y: FloatArray
    psi: FloatArray

    @property
    def cells(self) -> tuple[IntArray, IntArray]:
        return np.rint(self.x).astype(np.int64), np.rint(self.y).astype(np.int64)


Footprints = tuple[FloatArray, FloatArray, FloatArray, bool,
                   tuple[NDArray[np.bool_], NDArray[np.bool_]], NDArray[np.bool_], IntArray,
                   tuple[int, int, int, int], IntArray, int]
"""A batch's footprints, the arguments of :func:`raise_footprints` but the patches."""

Poses = tuple[float, float, float] | FloatArray
"""One start pose ``(x, y, psi)`` for every candidate, or an ``(N, 3)`` array: one each."""


def fly(pose: Poses, actions: FloatArray, preset: Preset) -> Trajectories:
    """Fly every row of ``actions`` (``(N, T)`` rolls in [-1, 1]) from ``pose`` (one for all,
    or one per row)."""
    n, t = actions.shape
    starts = np.broadcast_to(np.asarray(pose, dtype=np.float64), (n, 3))
    turn = preset.gravity / preset.speed * preset.dt
    dist = preset.speed * preset.dt
    rates = turn * np.tan(np.clip(actions, -1.0, 1.0) * preset.max_roll)
    ps = np.empty((n, t))
    psi = starts[:, 2].copy()
    for k in range(t):  # the heading wraps every step, as the simulator's does
        psi = (psi + rates[:, k] + math.pi) % TWO_PI - math.pi
        ps[:, k] = psi
    # Positions: running sums from the start, added step by step as the simulator adds them.
    xs = np.cumsum(np.concatenate([starts[:, :1], dist * np.cos(ps)], axis=1), axis=1)[:, 1:]
    ys = np.cumsum(np.concatenate([starts[:, 1:2], dist * np.sin(ps)], axis=1), axis=1)[:, 1:]
    return Trajectories(xs, ys, ps)


def _inside(x: FloatArray, y: FloatArray, shape: tuple[int, int], pad: float) -> NDArray[np.bool_]:
    lo = -0.5 + EDGE_MARGIN + pad
    return (x > lo) & (x < shape[0] - 0.5 - EDGE_MARGIN - pad) & (y > lo) & (
        y < shape[1] - 0.5 - EDGE_MARGIN - pad
    )


def loiter_direction(
    x: FloatArray, y: FloatArray, psi: FloatArray, preset: Preset
) -> NDArray[np.int64]:
    """Per pose: +1 if a left max-bank loiter stays on the map, else -1 if a right one does,
    else 0 (neither)."""
    dist = preset.speed * preset.dt
    out = np.zeros(np.shape(x), dtype=np.int64)
    for sign in (-1, 1):  # left last, so it wins when both are safe
        w = sign * preset.gravity / preset.speed * preset.dt * math.tan(preset.max_roll)
        radius = dist / (2.0 * math.sin(abs(w) / 2.0))
        apothem = sign * radius * math.cos(w / 2.0)
        nxt = psi + w
        cx = x + 0.5 * dist * np.cos(nxt) - apothem * np.sin(nxt)
        cy = y + 0.5 * dist * np.sin(nxt) + apothem * np.cos(nxt)
        out[_inside(cx, cy, preset.shape, radius)] = sign
    return out


class FootprintTable:
    """Per map cell, the footprint's two 1-D factors over a common box, for one wind grid.

    ``ex[cx, cy, half + d] = amp * exp(-d² / (2 var_x))`` (the simulator's arithmetic) where
    the simulator's box and the map reach, 0 elsewhere; ``ey`` likewise without ``amp``. So a
    footprint is ``base + ex ⊗ ey`` over ``(2 half + 1)²`` cells around its cell. A cell's
    factors are computed the first time :meth:`factors` asks for them (a round's candidates
    visit a few hundred of a map's thousands of cells, and each round has a new wind).
    """

    def __init__(self, preset: Preset, wind: FloatArray) -> None:
        self.wind = wind
        self.shape = preset.shape
        self.amp = preset.footprint_amp
        self.var = np.maximum(preset.cov_scale * np.abs(wind), preset.var_floor)
        hx = (preset.cutoff_sigmas * np.sqrt(self.var[0])).astype(np.int64)
        hy = (preset.cutoff_sigmas * np.sqrt(self.var[1])).astype(np.int64)
        self.half = half = int(max(hx.max(), hy.max()))
        self.reach_x = hx
        """Per cell, the footprint's half-width along x (``ex`` is 0 beyond it); ``reach_y``
        likewise."""
        self.reach_y = hy
        self._ex = np.empty((*self.shape, 2 * half + 1))
        self._ey = np.empty((*self.shape, 2 * half + 1))
        self._done = np.zeros(self.shape, dtype=bool)

    def factors(self, cx: IntArray, cy: IntArray) -> tuple[FloatArray, FloatArray]:
        """``(ex[cx, cy], ey[cx, cy])`` for cells on the map (any index shape)."""
        todo = ~self._done[cx, cy]
        if todo.any():
            self._fill(np.unique(np.ravel_multi_index((cx[todo], cy[todo]), self.shape)))
        return self._ex[cx, cy], self._ey[cx, cy]

    @property
    def ex(self) -> FloatArray:
        """The whole map's ``ex`` ``(X, Y, 2 half + 1)``."""
        self._fill_all()
        return self._ex

    @property
    def ey(self) -> FloatArray:
        """The whole map's ``ey``."""
        self._fill_all()
        return self._ey

    def _fill_all(self) -> None:
        if not self._done.all():
            self._fill(np.flatnonzero(~self._done.reshape(-1)))

    def _fill(self, flat: IntArray) -> None:
        """Compute the factors of the cells with flat indices ``flat``."""
        nx, ny = self.shape
        cx, cy = np.unravel_index(flat, self.shape)
        half = self.half
        off = np.arange(-half, half + 1, dtype=np.int64)
        ex = _mirrored_gaussian(self.var[0][cx, cy], half)
        ex *= self.amp
        ey = _mirrored_gaussian(self.var[1][cx, cy], half)
        gx = cx[:, None] + off
        gy = cy[:, None] + off
        ex[(np.abs(off) > self.reach_x[cx, cy][:, None]) | (gx < 0) | (gx >= nx)] = 0.0
        ey[(np.abs(off) > self.reach_y[cx, cy][:, None]) | (gy < 0) | (gy >= ny)] = 0.0
        self._ex[cx, cy] = ex
        self._ey[cx, cy] = ey
        self._done[cx, cy] = True


def _mirrored_gaussian(var: FloatArray, half: int) -> FloatArray:
    """``exp(-d² / (2 var))`` per variance (any shape) for ``d`` in ``-half..half``:
    computed for ``d >= 0`` and mirrored (the same values as computing every ``d``, for half
    the exponentials)."""
    d = np.arange(half + 1, dtype=np.float64)
    side = np.exp((d * d) * (-0.5 / var)[..., None])
    return np.concatenate([side[..., :0:-1], side], axis=-1)


class BatchRollout:
    """Exact predicted rewards of a batch of roll sequences on one belief and wind.

    Build one per planning call (``table`` may be reused while the wind stays the same);
    :meth:`evaluate` scores ``(N, T)`` action arrays from ``pose`` at mission step ``step``
    (one pose for all, or one per candidate: several UAVs' candidates in one batch).
    """

    def __init__(
        self,
        preset: Preset,
        confidence: FloatArray,
        wind: FloatArray,
        step: int,
        table: FootprintTable | None = None,
    ) -> None:
        self.preset = preset
        self.confidence = confidence
        self.step = step
        self.entropy = preset.gain == "entropy"
        self.decay = preset.decay_factor
        self.centre = 0.5 if preset.decays else 0.0
        if table is None or table.wind is not wind:
            table = FootprintTable(preset, wind)
        self.table = table
        self.half = table.half

    def evaluate(
        self, pose: Poses, actions: FloatArray
    ) -> tuple[FloatArray, Trajectories, NDArray[np.bool_]]:
        """``(gains (N, T), trajectories, on_map (N,))`` for every candidate.

        ``gains[n, k]`` is step ``k``'s reward as the environment would give it (0 past the
        episode's end, and from the first step that leaves the map on; ``on_map`` is False
        for such a candidate).
        """
        traj = fly(pose, actions, self.preset)
        on_map: NDArray[np.bool_] = np.asarray(
            _inside(traj.x, traj.y, self.preset.shape, 0.0).all(axis=1)
        )
        n, t = actions.shape
        live = min(t, self.preset.n_steps - self.step)
        gains = np.zeros((n, t))
        if live > 0:
            self._gains(pose, traj, live, gains)
        return gains, traj, on_map

    def _patch(
        self, pose: Poses, steps: int, n: int
    ) -> tuple[FloatArray, IntArray, IntArray, FloatArray]:
        """``(patches (N, S, S), x0 (N,), y0 (N,), floor (N,))``: the belief around each
        candidate's start (one patch copied for all where they share it), minus the centre,
        and each patch's lowest value on the map (no later write goes below it)."""
        reach = math.ceil(steps * self.preset.speed * self.preset.dt) + 1
        p = reach + self.half
        s = 2 * p + 1
        starts = np.asarray(pose, dtype=np.float64)
        if starts.ndim == 1:
            local, x0, y0, floor = self._local(starts, p, s)
            patches = np.broadcast_to(local, (n, s, s)).copy()
            return patches, np.full(n, x0), np.full(n, y0), np.full(n, floor)
        patches = np.empty((n, s, s))
        x0s = np.empty(n, dtype=np.int64)
        y0s = np.empty(n, dtype=np.int64)
        floors = np.empty(n)
        for row in range(n):
            patches[row], x0s[row], y0s[row], floors[row] = self._local(starts[row], p, s)
        return patches, x0s, y0s, floors

    def _local(self, pose: FloatArray, p: int, s: int) -> tuple[FloatArray, int, int, float]:
        """The ``(S, S)`` belief around ``pose``'s cell (footprint base off the map), its
        corner cell and its lowest value on the map."""
        x0, y0 = round(float(pose[0])) - p, round(float(pose[1])) - p
        nx, ny = self.confidence.shape
        local = np.full((s, s), self.preset.footprint_base - self.centre)
        ax0, ax1 = max(x0, 0), min(x0 + s, nx)
        ay0, ay1 = max(y0, 0), min(y0 + s, ny)
        on_map = local[ax0 - x0 : ax1 - x0, ay0 - y0 : ay1 - y0]
        on_map[...] = self.confidence[ax0:ax1, ay0:ay1] - self.centre
        return local, x0, y0, float(on_map.min()) if on_map.size else math.inf

    def _gains(
        self,
        pose: Poses,
        traj: Trajectories,
        live: int,
        gains: FloatArray,
    ) -> None:
        """Fill ``gains[:, :live]``: the footprints of every step are worked out first
        (:meth:`_footprints`, no belief needed), then measured step by step in one compiled
        pass -- the only part that must run in order, as each step compares with what the
        earlier ones wrote -- and the gains of every raised cell are evaluated at the end."""
        p = self.preset
        n = traj.x.shape[0]
        patches, x0, y0, floor = self._patch(pose, live, n)
        cx_all, cy_all = traj.cells
        nx, ny = p.shape
        on = (cx_all >= 0) & (cx_all < nx) & (cy_all >= 0) & (cy_all < ny)
        alive = np.cumprod(on, axis=1).astype(bool)
        todo = alive[:, :live].copy()
        if self.decay == 1.0:
            # Without decay, measuring again in the same cell changes nothing: skip it.
            todo[:, 1:] &= (cx_all[:, 1:live] != cx_all[:, : live - 1]) | (
                cy_all[:, 1:live] != cy_all[:, : live - 1]
            )
        # Each step's decay factor, multiplied up step by step as the simulator decays.
        scales = np.cumprod(np.full(live, self.decay))
        prints = self._footprints(
            cx_all[:, :live], cy_all[:, :live], todo, scales, floor,
            (x0, y0), patches.shape[2],
        )
        if prints is None:
            return
        raised = raise_footprints(*prints, patches.reshape(-1))
        if raised[0].size:
            gains[:, :live] = self._evaluate_raised(*raised, scales, n, live)

    def _footprints(
        self,
        cx: IntArray,
        cy: IntArray,
        todo: NDArray[np.bool_],
        scales: FloatArray,
        floor: FloatArray,
        origin: tuple[IntArray, IntArray],
        size: int,
    ) -> Footprints | None:
        """Every step's footprints in the patches' frame, as :func:`raise_footprints` measures
        them (all but the patches); None: no step can raise a cell.

        A value is ``(base - centre) / scale + (amp / scale) ex ey`` (the simulator's values,
        computed as the step-by-step rollout computed them) inside each step's box; nothing
        outside it is raised. A step's box is as wide along each
        axis as its footprints reach, less the offsets that cannot raise any cell: a value
        ``ex[a] ey[b] + lift`` is at most ``ex[a] max(ey) + lift`` (float products are
        monotonic too) and a cell on the map is never below its patch's ``floor``; off the
        map ``ex`` or ``ey`` is 0, so the value there is ``lift``, which raises nothing while
        it does not exceed the base the patch holds off the map. Leaving those offsets out
        raises the same cells, in the same order (on the mission's map it leaves ~80 % of
        the footprints' box out: their tails lie far below the belief).
        """
        table = self.table
        h = self.half
        n = cx.shape[0]
        lifts = (self.preset.footprint_base - self.centre) / scales
        nx, ny = self.preset.shape
        # Step-major from here on: (K, N, ...). Off the map a row is not todo (clipped).
        at_x, at_y = np.clip(cx.T, 0, nx - 1), np.clip(cy.T, 0, ny - 1)
        todo = todo.T
        ex, ey = table.factors(at_x, at_y)  # (K, N, 2h + 1) each
        if self.decay != 1.0:
            ex /= scales[:, None, None]
        no_trim = lifts > self.preset.footprint_base - self.centre
        todo = np.ascontiguousarray(todo)
        along_x, along_y = (  # (K, 2h + 1): each step's box
            footprint_box(factor, other, lifts, floor, todo, no_trim, reach[at_x, at_y])
            for factor, other, reach in ((ex, ey, table.reach_x), (ey, ex, table.reach_y))
        )
        steps = np.flatnonzero(along_x.any(axis=1) & along_y.any(axis=1))
        if not steps.size:
            return None
        used_x = np.flatnonzero(along_x[steps].any(axis=0))
        used_y = np.flatnonzero(along_y[steps].any(axis=0))
        x_lo, x_hi = int(used_x[0]), int(used_x[-1]) + 1
        y_lo, y_hi = int(used_y[0]), int(used_y[-1]) + 1
        rows = np.arange(n)[None, :]
        corner = (rows * size + (cx.T - origin[0][None, :] + x_lo - h)) * size + (
            cy.T - origin[1][None, :] + y_lo - h
        )  # (K, N): the flat index of each box's first cell
        add_lift = bool(self.centre != self.preset.footprint_base)
        return (ex, ey, lifts, add_lift, (along_x, along_y), todo, steps,
                (x_lo, x_hi, y_lo, y_hi), np.ascontiguousarray(corner), size)

    def _evaluate_raised(
        self,
        steps: IntArray,
        rows: IntArray,
        zr: FloatArray,
        fr: FloatArray,
        scales: FloatArray,
        n: int,
        live: int,
    ) -> FloatArray:
        """``(N, live)`` gains from the raised cells ``(step, candidate, z before, z
        after)``: summed per candidate and step in the order measured, as measuring step by
        step sums them."""
        owner = rows * live + steps
        centre = self.centre
        if self.decay != 1.0:
            scale = scales[steps]
            before = zr * scale + centre
            after = fr * scale + centre
        else:
            before = zr + centre if centre else zr
            after = fr + centre if centre else fr
        if self.entropy:
            d = _neg_entropy(after)
            d -= _neg_entropy(before)
        else:
            d = after - before
        out: FloatArray = np.bincount(owner, weights=d, minlength=n * live).astype(np.float64)
        return out.reshape(n, live)


def _neg_entropy(c: FloatArray) -> FloatArray:
    """``c ln c + (1 - c) ln(1 - c)`` for values in (0, 1)."""
    q = 1.0 - c
    return c * np.log(c) + q * np.log(q)
