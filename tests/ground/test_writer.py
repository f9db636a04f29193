"""Batched commits: size and time limits, ordering, back-pressure, failures and retries."""

from __future__ import annotations

import threading
from collections.abc import Sequence

import pytest

from uavmesh.codec import Layout
from uavmesh.ground import LinkEvent, Sample, StoreError
from uavmesh.ground.store import Store
from uavmesh.ground.writer import BatchWriter, Commit

from .helpers import pth_series


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class FakeStore:
    """Records batches; fails the first ``failures`` writes; can be held with ``gate``."""

    def __init__(self, failures: int = 0) -> None:
        self.failures = failures
        self.batches: list[tuple[int, int]] = []
        self.firsts: list[float] = []
        self.gate = threading.Event()
        self.gate.set()

    def write(self, samples: Sequence[Sample], events: Sequence[LinkEvent] = ()) -> int:
        self.gate.wait()
        if self.failures:
            self.failures -= 1
            raise StoreError("database went away")
        self.batches.append((len(samples), len(events)))
        if samples:
            self.firsts.append(samples[0].t)
        return len(samples)


def test_commits_every_500_rows_in_order(pth: Layout) -> None:
    store = FakeStore()
    commits: list[Commit] = []
    writer = BatchWriter(store, on_commit=commits.append, clock=Clock())  # type: ignore[arg-type]
    samples = pth_series(pth, 1234)
    for sample in samples:
        writer.add(sample)
    assert writer.pending == 234
    writer.close()
    assert store.batches == [(500, 0), (500, 0), (234, 0)]
    assert store.firsts == [samples[0].t, samples[500].t, samples[1000].t]
    assert [c.total_samples for c in commits] == [500, 1000, 1234]


def test_hands_off_50_ms_after_the_first_pending_row(pth: Layout) -> None:
    clock, store = Clock(), FakeStore()
    writer = BatchWriter(store, clock=clock)  # type: ignore[arg-type]
    assert writer.timeout() is None
    samples = pth_series(pth, 3)
    writer.add(samples[0])
    clock.now = 0.030
    writer.add(samples[1])
    writer.add_event(LinkEvent("duplicate", 0.03, "uav1", "pth"))
    assert writer.timeout() == pytest.approx(0.020)
    writer.poll()
    assert writer.pending == 3
    clock.now = 0.050
    writer.poll()
    assert writer.pending == 0 and writer.timeout() is None
    writer.add(samples[2])
    assert writer.timeout() == pytest.approx(0.050)
    writer.close()
    assert store.batches == [(2, 1), (1, 0)]


def test_back_pressure_when_not_live(pth: Layout) -> None:
    store = FakeStore()
    store.gate.clear()
    writer = BatchWriter(store, max_rows=10, clock=Clock())  # type: ignore[arg-type]
    samples = pth_series(pth, 30)
    for sample in samples[:20]:  # batch 1 is being written, batch 2 waits in the queue
        writer.add(sample)
    blocked = threading.Thread(target=lambda: [writer.add(s) for s in samples[20:]])
    blocked.start()
    blocked.join(0.2)
    assert blocked.is_alive()  # the third hand-off waits for the committer
    store.gate.set()
    blocked.join(5)
    writer.close()
    assert store.batches == [(10, 0)] * 3


def test_a_failed_commit_is_raised_when_not_live(pth: Layout) -> None:
    store = FakeStore(failures=1)
    writer = BatchWriter(store, max_rows=10, clock=Clock())  # type: ignore[arg-type]
    for sample in pth_series(pth, 10):
        writer.add(sample)
    with pytest.raises(StoreError, match="went away"):
        writer.wait()
    assert writer.lost == 10 and writer.failures == 1
    writer.close()


def test_live_writer_retries_and_never_blocks(pth: Layout) -> None:
    store = FakeStore(failures=2)
    writer = BatchWriter(store, max_rows=10, live=True, retry_delay=0.01,  # type: ignore[arg-type]
                         clock=Clock())
    for sample in pth_series(pth, 100):  # never waits, however the store fares
        writer.add(sample)
    assert writer.wait(timeout=10)
    writer.close()
    assert writer.failures == 2 and writer.lost == 0
    assert sum(n for n, _ in store.batches) == 100


def test_live_pending_is_bounded_when_the_store_is_stuck(pth: Layout) -> None:
    store = FakeStore()
    store.gate.clear()
    clock = Clock()
    writer = BatchWriter(store, max_rows=5, max_pending=20, live=True,  # type: ignore[arg-type]
                         clock=clock)
    for index, sample in enumerate(pth_series(pth, 200)):
        clock.now = index * 1.0
        writer.add(sample)
    # Held: one batch in the committer, one in its queue (each <= 20), 20 pending.
    assert writer.pending <= 20 and writer.lost >= 200 - 3 * 20
    store.gate.set()
    writer.close()
    assert writer.committed_samples + writer.lost == 200


def test_writer_on_a_real_store(store: Store, pth: Layout) -> None:
    writer = BatchWriter(store, max_rows=100)
    for sample in pth_series(pth, 250):
        writer.add(sample)
    assert writer.pending == 50
    writer.close()
    assert store.count() == 250 and writer.commits == 3
