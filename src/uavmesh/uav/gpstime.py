"""GPS time from PPS time references (docs/uav.md).

A GPS receiver's pulse-per-second gives *time references*: the system time at the PPS edge and
the GPS time of that pulse. Any system time converts to GPS time by linear interpolation
between the two references around it; past the newest reference (and before the oldest) it is
extrapolated along a least-squares clock-rate fit over the last ``window`` pulses. Duplicate
or non-monotonic pulses are ignored (never divided by).

GPS time is seconds since the GPS epoch (1980-01-06T00:00:00 UTC), without leap seconds.
"""

from __future__ import annotations

import bisect
import logging
import threading
from collections import deque
from dataclasses import dataclass

# The time scale itself is shared with the ground station; re-exported for sensor authors.
from uavmesh.timescale import (  # noqa: F401
    GPS_EPOCH_UNIX,
    GPS_LEAP_SECONDS,
    gps_to_unix,
    unix_to_gps,
)
from uavmesh.uav.errors import NoGpsFixError

log = logging.getLogger(__name__)

@dataclass(frozen=True)
class TimeReference:
    """One PPS pulse: the system time at its edge and its GPS time (both seconds)."""

    system: float
    gps: float


@dataclass(frozen=True)
class _Fit:
    """``gps = gps0 + rate * (system - system0)``, fitted by least squares."""

    system0: float
    gps0: float
    rate: float

    def at(self, system_time: float) -> float:
        return self.gps0 + self.rate * (system_time - self.system0)


def _fit(refs: list[TimeReference]) -> _Fit:
    """Least-squares line through ``refs`` (centred, so large epochs keep their precision)."""
    n = len(refs)
    s0 = sum(r.system for r in refs) / n
    g0 = sum(r.gps for r in refs) / n
    sxx = sum((r.system - s0) ** 2 for r in refs)
    if n < 2 or sxx <= 0.0:
        return _Fit(refs[-1].system, refs[-1].gps, 1.0)
    sxy = sum((r.system - s0) * (r.gps - g0) for r in refs)
    return _Fit(s0, g0, sxy / sxx)


class GpsTime:
    """Converts system times to GPS time from a stream of PPS time references. Thread-safe.

    ``window``: pulses in the clock-rate fit; ``history``: references kept for interpolation
    (older samples are extrapolated); ``max_rate_error``: a pulse implying a clock rate further
    than this from 1 relative to the previous one is rejected; after ``reset_after``
    consecutive rejected pulses the clock is assumed to have been stepped and the references
    start afresh.
    """

    def __init__(
        self,
        window: int = 16,
        history: int = 3600,
        max_rate_error: float = 0.01,
        reset_after: int = 5,
    ) -> None:
        if window < 2:
            raise ValueError("the clock-rate fit needs a window of at least 2 pulses")
        self.window = window
        self.max_rate_error = max_rate_error
        self.reset_after = reset_after
        self._refs: deque[TimeReference] = deque(maxlen=max(history, window))
        self._systems: deque[float] = deque(maxlen=max(history, window))
        self._lock = threading.Lock()
        self._head_fit: _Fit | None = None
        self._tail_fit: _Fit | None = None
        self._rejected_run = 0
        self.accepted = 0
        self.rejected = 0
        self.resets = 0

    # -- feeding -----------------------------------------------------------------------------

    def add_reference(self, system_time: float, gps_time: float) -> bool:
        """Add one pulse; returns False when it is ignored (duplicate, non-monotonic, outlier)."""
        with self._lock:
            reason = self._reject_reason(system_time, gps_time)
            if reason is not None:
                return self._reject(system_time, gps_time, reason)
            self._append(TimeReference(system_time, gps_time))
            return True

    def _reject_reason(self, system_time: float, gps_time: float) -> str | None:
        if not self._refs:
            return None
        last = self._refs[-1]
        if system_time <= last.system or gps_time <= last.gps:
            return "duplicate or non-monotonic"
        rate = (gps_time - last.gps) / (system_time - last.system)
        if abs(rate - 1.0) > self.max_rate_error:
            return f"implies clock rate {rate:.6f}"
        return None

    def _reject(self, system_time: float, gps_time: float, reason: str) -> bool:
        self.rejected += 1
        self._rejected_run += 1
        log.debug("ignored PPS reference (%r, %r): %s", system_time, gps_time, reason)
        if self._rejected_run >= self.reset_after:
            log.warning(
                "%d PPS references in a row disagree with the history: assuming the clock was"
                " stepped and starting afresh",
                self._rejected_run,
            )
            self.resets += 1
            self._refs.clear()
            self._systems.clear()
            self._append(TimeReference(system_time, gps_time))
            return True
        return False

    def _append(self, ref: TimeReference) -> None:
        self._refs.append(ref)
        self._systems.append(ref.system)
        self._rejected_run = 0
        self.accepted += 1
        refs = list(self._refs)
        self._tail_fit = _fit(refs[-self.window :])
        self._head_fit = _fit(refs[: self.window])

    # -- converting --------------------------------------------------------------------------

    @property
    def has_fix(self) -> bool:
        """Whether at least one time reference has been accepted."""
        with self._lock:
            return bool(self._refs)

    @property
    def rate(self) -> float | None:
        """The fitted GPS seconds per system second over the last ``window`` pulses."""
        with self._lock:
            return None if self._tail_fit is None else self._tail_fit.rate

    def references(self) -> list[TimeReference]:
        """The references kept, oldest first."""
        with self._lock:
            return list(self._refs)

    def to_gps(self, system_time: float) -> float:
        """GPS time of ``system_time``; raises :class:`NoGpsFixError` before the first pulse."""
        with self._lock:
            if not self._refs or self._tail_fit is None or self._head_fit is None:
                raise NoGpsFixError("no GPS time reference yet")
            index = bisect.bisect_right(self._systems, system_time)
            if index == 0:
                return self._head_fit.at(system_time)
            if index == len(self._refs):
                return self._tail_fit.at(system_time)
            before, after = self._refs[index - 1], self._refs[index]
            fraction = (system_time - before.system) / (after.system - before.system)
            return before.gps + fraction * (after.gps - before.gps)

    def to_gps_or_nominal(self, system_time: float) -> float:
        """:meth:`to_gps`, or before any pulse the nominal UTC->GPS conversion of the clock."""
        try:
            return self.to_gps(system_time)
        except NoGpsFixError:
            return unix_to_gps(system_time)
