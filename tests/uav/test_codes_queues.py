from pathlib import Path

import pytest

from uavmesh.uav import CodeTableError
from uavmesh.uav.codes import SENSOR_CODES, CodeTable
from uavmesh.uav.queues import TopicQueue


def test_codes_are_stable_across_restarts(tmp_path: Path) -> None:
    path = tmp_path / "plane1" / "codes.json"
    table = CodeTable(path)
    assert table.code_for("pth", "environ_msgs/msg/Pth") == 4
    assert table.code_for("wind", "environ_msgs/msg/Wind") == 5
    assert table.code_for("pth") == 4
    again = CodeTable(path)
    assert again.code_for("gas", "environ_msgs/msg/Gas") == 6
    assert again.code_for("wind") == 5
    assert again.as_dict() == {"pth": 4, "wind": 5, "gas": 6}


def test_codes_skip_the_control_range_and_run_out() -> None:
    table = CodeTable()
    codes = [table.code_for(f"t{i}") for i in range(len(SENSOR_CODES))]
    assert 48 not in codes and 51 not in codes and codes[44] == 52
    assert sorted(codes) == list(SENSOR_CODES)
    with pytest.raises(CodeTableError, match="in use"):
        table.code_for("one-too-many")


def test_a_corrupt_table_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "codes.json"
    path.write_text('{"codes": {"pth": {"code": 48}}}')
    with pytest.raises(CodeTableError, match="bad or repeated code 48"):
        CodeTable(path)
    path.write_text("not json")
    with pytest.raises(CodeTableError):
        CodeTable(path)


def test_queue_drops_oldest_and_counts() -> None:
    queue: TopicQueue[int] = TopicQueue(3)
    for k in range(10):
        queue.offer(k, float(k))
    assert len(queue) == 3
    assert [queue.take(), queue.take(), queue.take(), queue.take()] == [7, 8, 9, None]
    assert (queue.stats.dropped, queue.stats.enqueued, queue.stats.taken) == (7, 10, 3)
    assert queue.stats.high_water == 3


def test_queue_rate_limit() -> None:
    queue: TopicQueue[int] = TopicQueue(100, rate_hz=2.0)
    accepted = [queue.offer(k, k * 0.1) for k in range(21)]  # 10 Hz samples for 2 s
    assert sum(accepted) == 5  # t = 0, 0.5, 1.0, 1.5, 2.0
    assert queue.stats.rate_limited == 16
    assert queue.clear() == 5


def test_queue_of_one_counts_depth_peek_and_clear() -> None:
    with pytest.raises(ValueError, match=r"^a topic queue holds at least one sample$"):
        TopicQueue(0)
    queue: TopicQueue[int] = TopicQueue(1)
    assert queue.peek() is None
    for k in range(3):
        queue.offer(k, float(k))
    assert queue.peek() == 2 and len(queue) == 1  # peek leaves it queued
    assert (queue.stats.offered, queue.stats.dropped, queue.stats.depth) == (3, 2, 1)
    assert queue.take() == 2 and queue.stats.depth == 0
    queue.offer(5, 5.0)
    assert queue.clear() == 1 and queue.clear() == 0
    assert (queue.stats.dropped, queue.stats.depth) == (3, 0)


def test_rate_limit_bounds() -> None:
    queue: TopicQueue[int] = TopicQueue(10, rate_hz=2.0)
    assert queue.offer(0, 0.0)
    assert not queue.offer(1, 0.0)  # the same time again is not a new period
    assert queue.offer(2, 0.49)  # exactly 2 % early passes: timer jitter
    assert queue.offer(3, -1.0)  # a clock stepped back starts afresh
