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


def test_the_age_bounds_are_inclusive_and_refusals_say_why() -> None:
    guard = ReplayGuard(SessionLimits(max_age=600.0, max_ahead=5.0))
    on_time = [DataFrame(4, 0, t, b"") for t in (400.0, 1005.0)]  # 600 s old, 5 s ahead
    assert [guard.check(UAV, frame, rx_time=1000.0) for frame in on_time] == [None, None]
    stale = guard.check(UAV, DataFrame(4, 0, 399.5, b""), rx_time=1000.0)
    ahead = guard.check(UAV, DataFrame(4, 0, 1005.5, b""), rx_time=1000.0)
    assert stale is not None and (stale.reason, stale.detail) == (
        Reason.STALE, "code 4 GPS time 399.5 is more than 600 s older than the receive time 1000.0")
    assert ahead is not None and (ahead.reason, ahead.detail) == (
        Reason.AHEAD, "code 4 GPS time 1005.5 is more than 5 s ahead of the receive time 1000.0")
    guard.restore({(UAV, 4): (900.0, 7)})
    replayed = guard.check(UAV, DataFrame(4, 7, 900.0, b""), rx_time=1000.0)
    assert replayed is not None and (replayed.reason, replayed.detail) == (
        Reason.REPLAYED, "code 4 seq 7 GPS time 900.0 is not newer than the stored mark 900.0"
        " (seq 7)")
