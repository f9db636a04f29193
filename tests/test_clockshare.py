"""A simulated clock shared by processes through a file: publisher and follower agree."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from uavmesh.clockshare import ClockFileError, ClockFollower, PublishedClock, read_clock


def test_a_follower_reads_the_publishers_time_and_rate(tmp_path: Path) -> None:
    path = tmp_path / "clock.json"
    clock = PublishedClock(10.0, start=1_000_000.0)
    clock.publish(path)
    assert read_clock(path) == clock.anchor
    follower = ClockFollower(path, poll_s=0.01)
    shared = follower.start()
    try:
        assert shared.rate == 10.0 and abs(shared.now() - clock.now()) < 0.01
        clock.set_rate(2.5)
        deadline = time.monotonic() + 5.0
        while shared.rate != 2.5 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert shared.rate == 2.5
        assert abs(shared.now() - clock.now()) < 10.0 * 0.05  # at most a late poll's step
    finally:
        follower.stop()


def test_a_late_slow_down_never_moves_the_follower_back(tmp_path: Path) -> None:
    path = tmp_path / "clock.json"
    clock = PublishedClock(100.0, start=0.0)
    clock.publish(path)
    follower = ClockFollower(path, poll_s=10.0)  # never polls: apply the change by hand
    time.sleep(0.05)
    clock.set_rate(1.0)
    time.sleep(0.05)  # the follower ran on at 100x since the change: ~5 s ahead
    before = follower.clock.now()
    assert before > clock.now() + 1.0
    follower._apply(*read_clock(path))
    assert follower.clock.now() >= before and follower.clock.rate == 1.0


def test_a_missing_clock_file_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ClockFileError, match="cannot read"):
        ClockFollower(tmp_path / "none.json")
