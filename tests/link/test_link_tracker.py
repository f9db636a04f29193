"""Sequence accounting: drops across wraps, duplicates, late frames, restarts, replay window."""

from __future__ import annotations

import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmesh.link.errors import SessionError
from uavmesh.link.tracker import SeqTracker, Verdict


def feed(tracker: SeqTracker, indices: list[int], period: float = 0.1) -> list[Verdict]:
    """Frames with unwrapped ``indices``: seq = index mod 256, GPS time = index * period."""
    return [tracker.check(i % 256, i * period) for i in indices]


def test_in_order_counts_nothing() -> None:
    tracker = SeqTracker()
    assert set(feed(tracker, list(range(1000)))) == {Verdict.FRESH}
    assert (tracker.drops, tracker.duplicates, tracker.late, tracker.resyncs) == (0, 0, 0, 0)


def test_gaps_count_across_wraps() -> None:
    tracker = SeqTracker()
    kept = [i for i in range(2001) if i % 7 != 1 and i % 100 != 50]  # keeps 0 and 2000
    feed(tracker, kept)
    assert kept[0] == 0 and kept[-1] == 2000
    assert tracker.drops == 2001 - len(kept)


def test_longest_exact_gap_is_126_lost() -> None:
    tracker = SeqTracker()
    feed(tracker, [250, 250 + 127])  # 126 lost across the wrap
    assert tracker.drops == 126
    longer = SeqTracker()
    feed(longer, [250, 250 + 128])  # seq alone cannot tell this from a restart
    assert (longer.drops, longer.resyncs) == (0, 1)


def test_duplicates_dropped_not_counted_as_drops() -> None:
    tracker = SeqTracker()
    verdicts = feed(tracker, [0, 1, 1, 2, 0, 3])
    assert verdicts.count(Verdict.DUPLICATE) == 2
    assert (tracker.drops, tracker.duplicates) == (0, 2)


def test_late_frame_fills_its_gap() -> None:
    tracker = SeqTracker()
    verdicts = feed(tracker, [0, 1, 3, 4, 2, 5])
    assert verdicts[4] is Verdict.LATE
    assert (tracker.drops, tracker.late) == (0, 1)


def test_late_frame_across_a_wrap() -> None:
    tracker = SeqTracker()
    feed(tracker, [253, 254, 256, 257, 255])
    assert (tracker.drops, tracker.late) == (0, 1)


def test_frame_before_the_first_extends_the_span() -> None:
    tracker = SeqTracker()
    feed(tracker, [5, 6, 2])  # 3 and 4 are now known missing
    assert (tracker.drops, tracker.late) == (2, 1)
    feed(tracker, [3])
    assert tracker.drops == 1


def test_sender_restart_resyncs_without_drops() -> None:
    tracker = SeqTracker()
    feed(tracker, list(range(100)))  # seq 99 at t 9.9
    assert tracker.check(0, 20.0) is Verdict.FRESH  # seq back, time on: restarted
    assert tracker.check(1, 20.1) is Verdict.FRESH
    assert (tracker.drops, tracker.resyncs) == (0, 1)


def test_expected_restart_rebases_even_when_seq_looks_ahead() -> None:
    tracker = SeqTracker()
    feed(tracker, list(range(200)))  # seq 199; a restart at seq 0 looks 57 ahead
    tracker.expect_restart()
    tracker.check(0, 100.0)
    assert (tracker.drops, tracker.resyncs) == (0, 1)
    tracker.check(2, 100.2)
    assert tracker.drops == 1


def test_strict_mode_refuses_frames_older_than_the_window() -> None:
    tracker = SeqTracker(replay_window=5.0, strict=True)
    feed(tracker, list(range(100)))  # up to t = 9.9
    assert tracker.check(10, 1.0) is Verdict.REPLAYED  # recorded long ago
    assert tracker.check(99, 99 * 0.1) is Verdict.DUPLICATE  # replayed at once: a duplicate
    assert tracker.check(100, 10.0) is Verdict.FRESH
    lax = SeqTracker(replay_window=5.0)
    feed(lax, list(range(100)))
    assert lax.check(10, 1.0) is Verdict.LATE  # unsigned: accepted, nothing to tell it by


def test_strict_mode_refuses_what_memory_forgot() -> None:
    tracker = SeqTracker(replay_window=1e9, strict=True, memory=16)
    feed(tracker, list(range(40)))
    assert tracker.check(5, 0.5) is Verdict.REPLAYED  # forgotten: cannot prove it fresh
    assert tracker.check(38, 38 * 0.1) is Verdict.DUPLICATE


@settings(max_examples=300, deadline=None)
@given(
    st.integers(0, 2**32), st.floats(0, 0.5), st.floats(0, 0.3), st.integers(0, 6),
    st.integers(1, 600),
)
def test_counts_equal_what_a_random_channel_did(
    seed: int, loss: float, dup: float, depth: int, n: int
) -> None:
    """Loss, duplication and reordering (by up to ``depth`` places): drops are exactly the
    lost frames between the lowest and highest delivered, duplicates exactly the extra copies."""
    rng = random.Random(seed)
    arrivals: list[tuple[float, int]] = []
    lost = set()
    dups = 0
    for i in range(n):
        if rng.random() < loss:
            lost.add(i)
            continue
        copies = 2 if rng.random() < dup else 1
        dups += copies - 1
        arrivals += [(i + rng.uniform(0, depth), i) for _ in range(copies)]
    arrivals.sort()
    tracker = SeqTracker()
    verdicts = feed(tracker, [i for _t, i in arrivals])
    delivered = {i for _t, i in arrivals}
    if delivered:
        lo, hi = min(delivered), max(delivered)
        assert tracker.drops == sum(1 for i in lost if lo < i < hi)
    assert tracker.duplicates == dups
    assert verdicts.count(Verdict.DUPLICATE) == dups
    assert len(verdicts) - dups == len(delivered)
    assert tracker.resyncs == 0


def test_a_frame_exactly_one_window_old_is_not_a_replay() -> None:
    tracker = SeqTracker(replay_window=60.0, strict=True)
    assert tracker.check(0, 100.0) is Verdict.FRESH
    assert tracker.check(2, 160.0) is Verdict.FRESH
    assert tracker.check(1, 100.0) is Verdict.LATE  # 60 s behind the newest: inside
    assert tracker.check(3, 160.5) is Verdict.FRESH
    assert tracker.check(255, 100.0) is Verdict.REPLAYED  # now 60.5 s behind


def test_a_frame_as_old_as_the_newest_forgotten_one_is_a_replay() -> None:
    tracker = SeqTracker(replay_window=60.0, strict=True, memory=1)
    tracker.check(0, 100.0)
    tracker.check(1, 101.0)  # the memory holds one frame: (0, 100.0) is forgotten
    assert tracker.forgotten == 1
    assert tracker.check(0, 100.0) is Verdict.REPLAYED


# -- bounds, defaults and the edges of each rule ------------------------------------------


def test_window_and_memory_must_be_positive() -> None:
    for bad in ({"replay_window": 0.0}, {"replay_window": -1.0}, {"replay_window": math.nan},
                {"memory": 0}):
        with pytest.raises(SessionError, match=r"^replay_window and memory must be positive$"):
            SeqTracker(**bad)  # type: ignore[arg-type]
    assert SeqTracker(replay_window=0.5, memory=1).replay_window == 0.5


def test_default_window_is_60_s() -> None:
    tracker = SeqTracker(strict=True)
    tracker.check(0, 100.0)
    tracker.check(2, 160.5)
    assert tracker.check(1, 100.0) is Verdict.REPLAYED  # 60.5 s behind the newest


def test_default_memory_holds_1024_frames() -> None:
    tracker = SeqTracker()
    feed(tracker, list(range(1024)), period=0.01)
    assert tracker.forgotten == 0
    feed(tracker, [1024], period=0.01)
    assert tracker.forgotten == 1


def test_a_frame_forgotten_at_the_window_edge_counts_as_forgotten() -> None:
    tracker = SeqTracker(replay_window=1.0, strict=True, memory=1)
    tracker.check(0, 100.0)
    tracker.check(1, 101.0)  # (0, 100.0) leaves the full memory exactly one window old
    assert tracker.forgotten == 1
    assert tracker.check(0, 100.0) is Verdict.REPLAYED


def test_every_resync_and_late_frame_is_counted() -> None:
    tracker = SeqTracker()
    feed(tracker, [10, 11])
    tracker.check(0, 5.0)  # seq back, time on: restart 1
    tracker.check(0, 6.0)  # same seq as the newest, later time: restart 2
    assert (tracker.resyncs, tracker.drops) == (2, 0)
    tracker.expect_restart()
    tracker.check(100, 7.0)  # restart 3, expected
    assert tracker.resyncs == 3
    feed(tracker, [103, 104, 101, 102], period=0.0)  # placed by seq: times are equal (0.0)
    assert (tracker.late, tracker.drops) == (2, 0)


def test_seq_back_at_the_same_time_is_late_not_a_restart() -> None:
    tracker = SeqTracker()
    tracker.check(5, 1.0)
    assert tracker.check(3, 1.0) is Verdict.LATE  # two samples may share a stamp
    assert (tracker.resyncs, tracker.drops, tracker.late) == (0, 1, 1)


def test_an_old_seq_seen_again_at_another_time_changes_no_count() -> None:
    tracker = SeqTracker()
    feed(tracker, [0, 3, 1])  # 1 fills its gap: 2 is missing
    assert tracker.drops == 1
    assert tracker.check(1, 0.05) is Verdict.LATE  # a new (seq, time), gap already filled
    assert tracker.check(0, 0.05) is Verdict.LATE  # the lowest seq again
    assert (tracker.drops, tracker.late) == (1, 3)


def test_a_gap_128_behind_the_newest_is_still_filled() -> None:
    tracker = SeqTracker()
    feed(tracker, [0, 100, 200])  # 1-99 and 101-199 missing
    assert tracker.drops == 198
    assert tracker.check(72, 7.2) is Verdict.LATE  # 72 = 200 - 128: the oldest gap kept open
    assert tracker.drops == 197


def test_a_frame_128_before_the_first_extends_the_span() -> None:
    tracker = SeqTracker()
    tracker.check(200, 20.0)
    assert tracker.check(72, 7.2) is Verdict.LATE
    assert tracker.drops == 127  # 73-199


def test_pruned_gaps_keep_the_one_128_behind() -> None:
    tracker = SeqTracker()
    feed(tracker, [0, 127, 254, 381])  # 378 missing: only those >= 381 - 128 are kept open
    assert tracker.drops == 378
    assert tracker.check(253, 25.3) is Verdict.LATE
    assert tracker.drops == 377
