"""Signed data the ground must not accept even from a fresh session: too old, too far ahead,
or not newer than what the store already accepted from the same (address, code).

The store keeps the newest accepted ``(GPS time, seq)`` per (address, code) (its *mark*); a
restarted station restores them (:meth:`ReplayGuard.restore`), so a recorded signed flight
replayed into it is refused, while a genuine UAV that restarts sends newer GPS times and gets
through. The age check needs GPS time and receive time on one timebase: the station passes
receive times converted to GPS time (a simulation's scaled clock included).
"""

from __future__ import annotations

from collections.abc import Mapping

from uavmesh.link.frames import BadFrame, DataFrame, Reason
from uavmesh.link.limits import SessionLimits


class ReplayGuard:
    """The age checks and the restored marks of one receiver session (signing on)."""

    def __init__(self, limits: SessionLimits) -> None:
        self.limits = limits
        self.restored = 0
        self._marks: dict[tuple[int, int], tuple[float, int]] = {}

    def restore(self, marks: Mapping[tuple[int, int], tuple[float, int]]) -> None:
        for key, mark in marks.items():
            held = self._marks.get(key)
            if held is None or mark > held:
                self._marks[key] = mark
        self.restored += len(marks)
        excess = len(self._marks) - self.limits.max_sources * self.limits.max_codes
        for key in list(self._marks)[:max(excess, 0)]:  # the oldest restored first
            del self._marks[key]

    def check(self, address: int, frame: DataFrame, rx_time: float) -> BadFrame | None:
        """Why ``frame`` is refused, or None."""
        t, limits = frame.gps_time, self.limits
        if limits.max_age is not None and t < rx_time - limits.max_age:
            return BadFrame(Reason.STALE, f"code {frame.code} GPS time {t} is more than"
                            f" {limits.max_age:g} s older than the receive time {rx_time}")
        if limits.max_ahead is not None and t > rx_time + limits.max_ahead:
            return BadFrame(Reason.AHEAD, f"code {frame.code} GPS time {t} is more than"
                            f" {limits.max_ahead:g} s ahead of the receive time {rx_time}")
        if self._marks:
            mark = self._marks.get((address, frame.code))
            if mark is not None and (t, frame.seq) <= mark:
                return BadFrame(Reason.REPLAYED, f"code {frame.code} seq {frame.seq} GPS time"
                                f" {t} is not newer than the stored mark {mark[0]} (seq"
                                f" {mark[1]})")
        return None
