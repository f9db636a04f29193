"""Restored replay marks (DESIGN §2, "replay memory survives restarts"): the newest mark per
(address, code) wins, restores add up, and the table stays within the session's bounds."""

from __future__ import annotations

from uavmesh.link import DataFrame, SessionLimits
from uavmesh.link.frames import Reason
from uavmesh.link.marks import ReplayGuard

UAV = 0x0013A20040000001


def refused(guard: ReplayGuard, code: int, gps_time: float, seq: int = 0) -> Reason | None:
    bad = guard.check(UAV, DataFrame(code, seq, gps_time, b""), rx_time=gps_time)
    return None if bad is None else bad.reason


def test_an_older_mark_restored_later_does_not_lower_the_newer_one() -> None:
    guard = ReplayGuard(SessionLimits())
    guard.restore({(UAV, 4): (100.0, 5)})
    guard.restore({(UAV, 4): (50.0, 1)})
    assert refused(guard, 4, 80.0) is Reason.REPLAYED
    assert refused(guard, 4, 100.0, seq=6) is None
    assert guard.restored == 2


def test_restored_marks_are_bounded_oldest_dropped() -> None:
    guard = ReplayGuard(SessionLimits(max_sources=2, max_codes=2))  # room for 4 marks
    guard.restore({(UAV, code): (100.0, 0) for code in range(4, 9)})
    assert refused(guard, 4, 50.0) is None  # the first restored mark was dropped
    assert [refused(guard, code, 50.0) for code in range(5, 9)] == [Reason.REPLAYED] * 4
