"""The belief (confidence) map and its measurement model (docs/planning.md).

``c[x, y]`` is the confidence that cell ``(x, y)``'s wind is known. A measurement in cell
``(cx, cy)`` with true wind ``(u, v)`` there lays a Gaussian footprint over the map::

    var_x = max(cov_scale * |u|, var_floor)      var_y = max(cov_scale * |v|, var_floor)
    f     = base + amp * exp(-((x - cx)² / var_x + (y - cy)² / var_y) / 2)
    c    <- max(c, f)

and its **gain** is ``sum(H(c_before) - H(c_after))`` (``gain="entropy"``, H the binary
entropy in nats) or ``sum(c_after - c_before)`` (``gain="confidence"``). Decay pulls every
cell towards 0.5: ``c <- 0.5 + (c - 0.5) * decay_factor`` (computed as
``c * k + 0.5 * (1 - k)``, the same arithmetic in :meth:`BeliefMap.decay` and
:meth:`BeliefMap.preview`).

Speed:

* The footprint is separable: the outer product of two 1-D Gaussians over a box of
  ``cutoff_sigmas`` standard deviations per axis, clipped to the map (beyond it ``f`` is
  within 1e-7 of ``base``, see :mod:`uavmesh.plan.presets`). Boxes are cached per
  ``(cell, wind)``, so with a static wind each cell's footprint is computed once.
* Gains are evaluated on the box only. With the entropy gain and ``base >= 0.5`` every value
  is >= 0.5, where H falls strictly, so ``H(c) - H(max(c, f)) = max(H(c) - H(f), 0)``: one
  entropy evaluation of the box, ``H(f)`` cached with the footprint.
* The map is stored with its complement, ``s = [c, 1 - c]`` (``(2, X, Y)``), so a decay
  (``s <- s * k + 0.5 (1 - k)`` holds for both rows) and the whole map's entropy
  (``-sum(s * log(s))``) are two array operations each, and a box's entropies need no
  ``1 - c`` pass. The complement is re-derived exactly (``1 - c``) wherever a measurement
  raises ``c``; between measurements it follows the decay's rounding, within 1e-15.
* The map's total entropy is cached: updated by each measurement's entropy change, and
  recomputed over the whole map after a decay, when next asked for.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavmesh.plan.errors import StateError
from uavmesh.plan.presets import GainKind, Preset

__all__ = ["BeliefMap", "Footprint", "binary_entropy", "footprint_variances"]

FloatArray = NDArray[np.float64]
_TINY = 1e-300
_FP_CACHE_SIZE = 8192


def binary_entropy(c: ArrayLike) -> FloatArray:
    """Elementwise binary entropy in nats, ``-c ln c - (1-c) ln(1-c)``; 0 at c = 0 and 1."""
    a = np.asarray(c, dtype=np.float64)
    q = 1.0 - a
    out: FloatArray = -(a * np.log(np.maximum(a, _TINY)) + q * np.log(np.maximum(q, _TINY)))
    return out


def _neg_entropy(a: FloatArray, *, safe: bool) -> FloatArray:
    """``c ln c + (1 - c) ln(1 - c)`` (= -H) of a small array, as a new array."""
    q = 1.0 - a
    if safe:  # 0 ln 0 = 0: clip only inside the logs
        h = np.log(np.maximum(a, _TINY))
        lq = np.log(np.maximum(q, _TINY))
    else:
        h = np.log(a)
        lq = np.log(q)
    h *= a
    lq *= q
    h += lq
    return h


def footprint_variances(
    u: float, v: float, cov_scale: float = 20.0, var_floor: float = 0.5
) -> tuple[float, float]:
    """The footprint's variances ``(max(cov_scale |u|, floor), max(cov_scale |v|, floor))``."""
    return max(cov_scale * abs(u), var_floor), max(cov_scale * abs(v), var_floor)


class Footprint:
    """One measurement's footprint where it can change anything: ``f`` on ``map[xs, ys]``."""

    __slots__ = ("f", "neg_entropy", "xs", "ys")

    def __init__(self, xs: slice, ys: slice, f: FloatArray) -> None:
        self.xs = xs
        self.ys = ys
        self.f = f
        self.neg_entropy: FloatArray | None = None  # -H(f), filled on first use


class BeliefMap:
    """A confidence map ``(X, Y)`` with footprint update, decay, entropy and gain.

    Build it from a preset (``BeliefMap.from_preset(UAVMESH, confidence)``) or with explicit
    parameters. Values must lie in ``[footprint_base, 1]`` (``[0.5, 1)`` for the entropy
    gain: 0.5 means "knows nothing", so every measurement's gain is >= 0).

    >>> import numpy as np
    >>> b = BeliefMap(np.full((20, 10), 0.5))
    >>> g = b.measure(5, 5, 0.1, 0.0)        # gain in nats; b.confidence[5, 5] is now 0.95
    >>> round(float(b.confidence[5, 5]), 2), g > 0
    (0.95, True)
    """

    def __init__(
        self,
        confidence: ArrayLike,
        *,
        footprint_base: float = 0.5,
        footprint_amp: float = 0.45,
        cov_scale: float = 20.0,
        var_floor: float = 0.5,
        cutoff_sigmas: float = 5.5,
        gain: GainKind = "entropy",
        decay_factor: float = 1.0,
    ) -> None:
        if gain not in ("entropy", "confidence"):
            raise StateError(f"unknown gain kind {gain!r}")
        if not var_floor > 0:
            raise StateError("var_floor must be > 0")
        if not cutoff_sigmas > 0:
            raise StateError("cutoff_sigmas must be > 0")
        peak = footprint_base + footprint_amp
        if not (0.0 <= footprint_base <= peak <= 1.0):
            raise StateError("the footprint needs 0 <= base <= base + amp <= 1")
        if gain == "entropy" and peak >= 1.0:
            raise StateError("the entropy gain needs a footprint peak < 1")
        if not 0.0 < decay_factor <= 1.0:
            raise StateError("decay_factor must be in (0, 1]")
        self.footprint_base = float(footprint_base)
        self.footprint_amp = float(footprint_amp)
        self.cov_scale = float(cov_scale)
        self.var_floor = float(var_floor)
        self.cutoff_sigmas = float(cutoff_sigmas)
        self.gain_kind: GainKind = gain
        self.decay_factor = float(decay_factor)
        self._decay_offset = 0.5 * (1.0 - self.decay_factor)
        self._peak_below_one = peak < 1.0
        # Entropy gain on values >= 0.5 only: H is monotone there (see module docstring).
        self._monotone = gain == "entropy" and self.footprint_base >= 0.5
        self._s: FloatArray = np.empty((2, 0, 0))
        self._c: FloatArray = self._s[0]
        self._q: FloatArray = self._s[1]
        self.set_confidence(confidence)

    @classmethod
    def from_preset(cls, preset: Preset, confidence: ArrayLike) -> BeliefMap:
        """A map with the preset's footprint, gain and per-step decay."""
        return cls(
            confidence,
            footprint_base=preset.footprint_base,
            footprint_amp=preset.footprint_amp,
            cov_scale=preset.cov_scale,
            var_floor=preset.var_floor,
            cutoff_sigmas=preset.cutoff_sigmas,
            gain=preset.gain,
            decay_factor=preset.decay_factor,
        )

    # -- state ----------------------------------------------------------------------------

    def set_confidence(self, confidence: ArrayLike) -> None:
        """Replace the whole map (validated; copied)."""
        c = np.array(confidence, dtype=np.float64, order="C")
        if c.ndim != 2 or c.shape[0] < 1 or c.shape[1] < 1:
            raise StateError(f"confidence must be a 2-D (X, Y) array, got shape {c.shape}")
        if not np.all(np.isfinite(c)):
            raise StateError("confidence contains NaN or infinite values")
        lo, hi = float(c.min()), float(c.max())
        if lo < self.footprint_base or hi > 1.0:
            raise StateError(
                f"confidence must lie in [{self.footprint_base}, 1], got [{lo:.6g}, {hi:.6g}]"
            )
        if self.gain_kind == "entropy" and hi >= 1.0:
            raise StateError("the entropy gain needs confidence < 1")
        if self._c.shape != c.shape:
            self._buf = np.empty((2, *c.shape))
            m = max(c.shape)
            self._sq = np.arange(-m, m + 1, dtype=np.float64) ** 2
            self._m = m
        self._set_stack(np.stack((c, 1.0 - c)))
        # No value at exactly 0 or 1 (and none can appear): logs need no clipping.
        self._interior = lo > 0.0 and hi < 1.0 and self._peak_below_one
        self._entropy: float | None = None
        self._fp_cache: dict[tuple[int, int, float, float], Footprint] = {}

    def _set_stack(self, s: FloatArray) -> None:
        self._s = s
        self._c = s[0]
        self._q = s[1]
        view = s[0].view()
        view.flags.writeable = False
        self._view = view

    @property
    def confidence(self) -> FloatArray:
        """The map ``(X, Y)`` (a read-only view; use :meth:`set_confidence` to replace it)."""
        return self._view

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self._c.shape[0]), int(self._c.shape[1]))

    def copy(self) -> BeliefMap:
        """An independent copy (same parameters, copied values and entropy cache).

        The footprint cache is shared: its entries depend only on cell, wind and parameters.
        """
        new = BeliefMap.__new__(BeliefMap)
        new.__dict__.update(self.__dict__)
        new._set_stack(self._s.copy())
        new._buf = np.empty_like(self._buf)
        return new

    def __getstate__(self) -> dict[str, object]:
        """Pickle and deepcopy state without the stack's views: a copied view would not share
        the copied stack's memory, and measurements would then update one and read the other."""
        state = self.__dict__.copy()
        for view in ("_c", "_q", "_view"):
            del state[view]
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._set_stack(self._s)

    # -- entropy --------------------------------------------------------------------------

    def entropy(self) -> float:
        """Total binary entropy of the map in nats (cached; whole map only after a decay)."""
        if self._entropy is None:
            self._entropy = self._whole_entropy()
        return self._entropy

    def _whole_entropy(self) -> float:
        s, buf = self._s, self._buf
        if self._interior:
            np.log(s, out=buf)
        else:  # 0 ln 0 = 0
            np.maximum(s, _TINY, out=buf)
            np.log(buf, out=buf)
        return -float(np.vdot(s, buf))

    # -- footprint ------------------------------------------------------------------------

    def variances(self, u: float, v: float) -> tuple[float, float]:
        """Footprint variances for wind ``(u, v)`` in the measured cell."""
        return footprint_variances(u, v, self.cov_scale, self.var_floor)

    def footprint_at(self, cx: int, cy: int, u: float, v: float) -> Footprint:
        """The (cached, read-only) :class:`Footprint` of a measurement in ``(cx, cy)``."""
        key = (cx, cy, u, v)
        hit = self._fp_cache.get(key)
        if hit is not None:
            return hit
        vx = self.cov_scale * abs(u)
        if vx < self.var_floor:
            vx = self.var_floor
        vy = self.cov_scale * abs(v)
        if vy < self.var_floor:
            vy = self.var_floor
        nx, ny = self._c.shape
        hx = int(self.cutoff_sigmas * math.sqrt(vx))
        hy = int(self.cutoff_sigmas * math.sqrt(vy))
        x0 = max(cx - hx, 0)
        x1 = min(cx + hx + 1, nx)
        y0 = max(cy - hy, 0)
        y1 = min(cy + hy + 1, ny)
        m = self._m
        ex = np.exp(self._sq[x0 - cx + m : x1 - cx + m] * (-0.5 / vx))
        ex *= self.footprint_amp
        ey = np.exp(self._sq[y0 - cy + m : y1 - cy + m] * (-0.5 / vy))
        f = np.multiply.outer(ex, ey)
        if self.footprint_base:
            f += self.footprint_base
        f.setflags(write=False)
        fp = Footprint(slice(x0, x1), slice(y0, y1), f)
        if len(self._fp_cache) >= _FP_CACHE_SIZE:
            self._fp_cache.clear()
        self._fp_cache[key] = fp
        return fp

    def footprint_box(
        self, cx: int, cy: int, u: float, v: float
    ) -> tuple[slice, slice, FloatArray]:
        """``(xs, ys, f)``: the footprint ``f`` on ``confidence[xs, ys]`` (read-only)."""
        fp = self.footprint_at(cx, cy, u, v)
        return fp.xs, fp.ys, fp.f

    def footprint(self, cx: int, cy: int, u: float, v: float) -> FloatArray:
        """The footprint over the whole map (``footprint_base`` outside the box)."""
        full = np.full(self._c.shape, self.footprint_base)
        fp = self.footprint_at(cx, cy, u, v)
        full[fp.xs, fp.ys] = fp.f
        return full

    # -- measurement ----------------------------------------------------------------------

    def _check_cell(self, cx: int, cy: int) -> None:
        if not (0 <= cx < self._c.shape[0] and 0 <= cy < self._c.shape[1]):
            raise StateError(f"cell ({cx}, {cy}) is off the {self.shape} map")

    def _monotone_gain(self, fp: Footprint, sbox: FloatArray) -> float:
        """Entropy gain on values >= 0.5: ``sum(max(H(c) - H(f), 0))`` for ``sbox = [c, 1-c]``."""
        hf = fp.neg_entropy
        if hf is None:
            hf = _neg_entropy(fp.f, safe=False)
            hf.setflags(write=False)
            fp.neg_entropy = hf
        lg = np.log(sbox)
        lg *= sbox
        d = np.add(lg[0], lg[1])  # same operations as hf's, so f == c gives exactly 0
        np.subtract(hf, d, out=d)
        np.maximum(d, 0.0, out=d)
        return float(d.sum())

    def _entropy_change(self, old: FloatArray, new: FloatArray) -> float:
        """``sum(H(old) - H(new))`` for any values in [0, 1]."""
        safe = not self._interior
        d = _neg_entropy(new, safe=safe)
        d -= _neg_entropy(old, safe=safe)
        return float(d.sum())

    def measure(self, cx: int, cy: int, u: float, v: float) -> float:
        """Apply a measurement in cell ``(cx, cy)`` with wind ``(u, v)`` there; return its gain."""
        self._check_cell(cx, cy)
        fp = self.footprint_at(cx, cy, u, v)
        xs, ys = fp.xs, fp.ys
        box = self._c[xs, ys]
        if self._monotone:
            g = self._monotone_gain(fp, self._s[:, xs, ys])
            np.maximum(box, fp.f, out=box)
            np.subtract(1.0, box, out=self._q[xs, ys])
            if self._entropy is not None:
                self._entropy -= g
            return g
        new = np.maximum(box, fp.f)
        if self.gain_kind == "entropy":
            g = self._entropy_change(box, new)
            dh = g
        else:
            g = float(np.subtract(new, box).sum())
            dh = self._entropy_change(box, new) if self._entropy is not None else 0.0
        box[...] = new
        np.subtract(1.0, new, out=self._q[xs, ys])
        if self._entropy is not None:
            self._entropy -= dh
        return g

    def raise_to_footprints(self, cells: Iterable[tuple[int, int]], wind: FloatArray) -> None:
        """Apply a measurement in each of ``cells`` with the wind ``(2, X, Y)`` there, without
        their gains: the same map as :meth:`measure` one by one (each raises cells to its
        footprint where that is higher, and raising commutes). The entropy cache is dropped
        (recomputed when asked for). For predicted maps, whose gains nobody reads."""
        c, q = self._c, self._q
        boxes = []
        for cx, cy in cells:
            self._check_cell(cx, cy)
            fp = self.footprint_at(cx, cy, float(wind[0, cx, cy]), float(wind[1, cx, cy]))
            box = c[fp.xs, fp.ys]
            np.maximum(box, fp.f, out=box)
            boxes.append((fp.xs, fp.ys))
        for xs, ys in boxes:  # 1 - c of the final values, as the last measure of a cell set it
            np.subtract(1.0, c[xs, ys], out=q[xs, ys])
        if boxes:
            self._entropy = None

    def preview(self, cx: int, cy: int, u: float, v: float, *, decayed: bool = False) -> float:
        """The gain :meth:`measure` would return, without changing the map.

        With ``decayed=True``, as if :meth:`decay` ran first (one step), which is what an
        environment step does between moving and measuring (same arithmetic, same result).
        """
        self._check_cell(cx, cy)
        fp = self.footprint_at(cx, cy, u, v)
        sbox = self._s[:, fp.xs, fp.ys]
        if decayed and self.decay_factor != 1.0:
            sbox = sbox * self.decay_factor
            sbox += self._decay_offset
        if self._monotone:
            return self._monotone_gain(fp, sbox)
        box = sbox[0]
        new = np.maximum(box, fp.f)
        if self.gain_kind == "entropy":
            return self._entropy_change(box, new)
        return float(np.subtract(new, box).sum())

    def decay(self) -> None:
        """One step of decay towards 0.5 (no-op when ``decay_factor`` is 1)."""
        if self.decay_factor == 1.0:
            return
        s = self._s
        s *= self.decay_factor
        s += self._decay_offset  # 1 - c decays with the same offset: 1 - k - off = off
        self._entropy = None
        if not self._interior:
            c = self._c
            self._interior = bool(c.min() > 0.0 and c.max() < 1.0 and self._peak_below_one)

    def __repr__(self) -> str:
        return (
            f"BeliefMap(shape={self.shape}, gain={self.gain_kind!r}, "
            f"decay_factor={self.decay_factor})"
        )
