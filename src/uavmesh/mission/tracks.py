"""Where each aircraft was, from the NavSatFix rows the ground station received.

:class:`GeoFrame` turns latitude / longitude back into map cells (the inverse of what the
simulated GPS does, :class:`uavmesh.world.sensors.GeoOrigin`). :class:`UavTrack` keeps one
aircraft's fixes in time order and answers "where was it at time t" (interpolated between
the fixes around ``t``, extrapolated a little past the ends) and "which way was it heading"
(the chord between two fixes about a second apart, which for a steady turn is the heading
at the chord's middle time, corrected by the turn flown since).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass

from uavmesh.world.sensors import CELL_M, GeoOrigin

__all__ = ["Fix", "GeoFrame", "UavTrack"]

TurnFn = Callable[[float, float], float]
"""``turn(t0, t1)``: radians of heading change flown between two GPS times."""

HEADING_BASE_S = 1.0
"""Preferred time between the two fixes of a heading estimate."""
MIN_HEADING_BASE_S = 0.3


@dataclass(frozen=True)
class GeoFrame:
    """Map cells <-> WGS-84 around the map origin (cell (0, 0))."""

    origin: GeoOrigin
    cell_m: float = CELL_M

    def to_cells(self, latitude: float, longitude: float) -> tuple[float, float]:
        east, north, _up = self.origin.to_local(latitude, longitude)
        return east / self.cell_m, north / self.cell_m

    def to_geodetic(self, x: float, y: float) -> tuple[float, float]:
        lat, lon, _alt = self.origin.cell_to_geodetic(x, y, cell_m=self.cell_m)
        return lat, lon


@dataclass(frozen=True, order=True)
class Fix:
    """One received position: GPS time, cells."""

    t: float
    x: float
    y: float


class UavTrack:
    """The received fixes of one aircraft, sorted by time (rows may arrive out of order)."""

    def __init__(self, max_extrapolation_s: float = 1.0) -> None:
        self.max_extrapolation_s = max_extrapolation_s
        self._fixes: list[Fix] = []
        self._times: list[float] = []

    def __len__(self) -> int:
        return len(self._fixes)

    @property
    def fixes(self) -> list[Fix]:
        return list(self._fixes)

    @property
    def latest(self) -> Fix | None:
        return self._fixes[-1] if self._fixes else None

    def add(self, t: float, x: float, y: float) -> None:
        """Add a fix (a second fix at the same time is ignored)."""
        if not (math.isfinite(t) and math.isfinite(x) and math.isfinite(y)):
            return
        k = bisect.bisect_left(self._times, t)
        if k < len(self._times) and self._times[k] == t:
            return
        self._times.insert(k, t)
        self._fixes.insert(k, Fix(t, x, y))

    def covers(self, t: float) -> bool:
        """Whether a fix at or after ``t`` has arrived (so ``t`` can be interpolated)."""
        return bool(self._times) and self._times[-1] >= t

    def position_at(self, t: float) -> tuple[float, float] | None:
        """Cells at GPS time ``t``: interpolated, or extrapolated up to the limit; else None."""
        n = len(self._fixes)
        if n == 0:
            return None
        k = bisect.bisect_left(self._times, t)
        if k < n and self._times[k] == t:
            f = self._fixes[k]
            return f.x, f.y
        if 0 < k < n:
            return _lerp(self._fixes[k - 1], self._fixes[k], t)
        end = self._fixes[0] if k == 0 else self._fixes[-1]
        if abs(t - end.t) > self.max_extrapolation_s:
            return None
        if n == 1:
            return end.x, end.y
        a, b = (self._fixes[0], self._fixes[1]) if k == 0 else (self._fixes[-2], self._fixes[-1])
        return _lerp(a, b, t)

    def heading(self, turn: TurnFn | None = None) -> float | None:
        """Heading (radians) at the latest fix; None with fewer than two fixes."""
        if len(self._fixes) < 2:
            return None
        last = self._fixes[-1]
        base = self._base_fix(last.t)
        if base is None:
            return None
        psi = math.atan2(last.y - base.y, last.x - base.x)
        if turn is not None:
            psi += turn(0.5 * (base.t + last.t), last.t)
        return (psi + math.pi) % (2.0 * math.pi) - math.pi

    def _base_fix(self, t_last: float) -> Fix | None:
        """The earlier fix closest to ``HEADING_BASE_S`` before the latest, at least
        ``MIN_HEADING_BASE_S`` before it (else the one just before)."""
        start = bisect.bisect_left(self._times, t_last - 3.0 * HEADING_BASE_S)
        candidates = self._fixes[min(start, len(self._fixes) - 2):-1]
        older = [f for f in candidates if t_last - f.t >= MIN_HEADING_BASE_S]
        if not older:
            return candidates[-1] if candidates else None
        return min(older, key=lambda f: abs(t_last - f.t - HEADING_BASE_S))


def _lerp(a: Fix, b: Fix, t: float) -> tuple[float, float]:
    span = b.t - a.t
    w = (t - a.t) / span if span > 0 else 0.0
    return a.x + w * (b.x - a.x), a.y + w * (b.y - a.y)
