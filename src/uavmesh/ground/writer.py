"""Batched commits: the ingest process's single writer.

Samples and link events collect in memory on the ingest thread and are handed, as one
batch, to a committer thread when ``max_rows`` are pending or ``max_delay`` seconds have
passed since the first pending one (defaults 500 rows, 50 ms). The committer writes each
batch in one transaction, in order, while the ingest thread goes on decoding: the database's
commit latency (an fsync) overlaps with the work on the next batch.

Two policies for a database that is slow or fails:

- ``live=False`` (replay, tools): a hand-off waits while the committer still has a batch
  queued (back-pressure, nothing is dropped); a failed commit is raised, as
  :class:`StoreError`, by the next call on the ingest thread.
- ``live=True`` (the station): the ingest thread never waits. While the committer is busy
  the batch keeps growing; a failed commit is retried every ``retry_delay`` seconds until
  the database is back, and past ``max_pending`` the oldest pending items are dropped (and
  counted in :attr:`BatchWriter.lost`), so a dead database never exhausts memory.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from uavmesh.ground.errors import StoreError
from uavmesh.ground.schema import LinkEvent, Sample
from uavmesh.ground.store import Store

log = logging.getLogger(__name__)

MAX_ROWS = 500
MAX_DELAY_S = 0.050
MAX_PENDING = 1_000_000
RETRY_DELAY_S = 1.0

_Batch = tuple[list[Sample], list[LinkEvent]]
_STOP = None


@dataclass(frozen=True)
class Commit:
    """What one committed batch held (for progress reports and tests)."""

    number: int
    samples: int
    events: int
    new_rows: int
    total_samples: int
    seconds: float


class BatchWriter:
    """Collect samples/events on one ingest thread; commit them in batches on another."""

    def __init__(
        self, store: Store, *, max_rows: int = MAX_ROWS, max_delay: float = MAX_DELAY_S,
        live: bool = False, on_commit: Callable[[Commit], None] | None = None,
        on_handoff: Callable[[], None] | None = None, max_pending: int = MAX_PENDING,
        retry_delay: float = RETRY_DELAY_S, clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if max_rows < 1 or max_delay < 0:
            raise ValueError("max_rows must be >= 1 and max_delay >= 0")
        self.store = store
        self.max_rows = max_rows
        self.max_delay = max_delay
        self.live = live
        self.max_pending = max_pending
        self.retry_delay = retry_delay
        self.on_commit = on_commit
        self.on_handoff = on_handoff
        self._clock = clock
        self._samples: list[Sample] = []
        self._events: list[LinkEvent] = []
        self._deadline: float | None = None
        self._queue: queue.Queue[_Batch | None] = queue.Queue(maxsize=1)
        self._error: StoreError | None = None
        self._closing = threading.Event()
        self.commits = 0
        self.committed_samples = 0
        self.committed_events = 0
        self.failures = 0
        self.lost = 0
        self._lost_logged = 0
        self._thread = threading.Thread(target=self._commit_loop, name="ground-commit",
                                        daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ ingest thread
    @property
    def pending(self) -> int:
        """Items not yet handed to the committer."""
        return len(self._samples) + len(self._events)

    def add(self, sample: Sample) -> None:
        samples = self._samples
        samples.append(sample)
        if self._deadline is None:
            self._deadline = self._clock() + self.max_delay
        if len(samples) + len(self._events) >= self.max_rows or self._clock() >= self._deadline:
            self.flush()

    def add_event(self, event: LinkEvent) -> None:
        self._events.append(event)
        if self._deadline is None:
            self._deadline = self._clock() + self.max_delay
        self.poll()

    def timeout(self) -> float | None:
        """Seconds until the pending batch is due (0: now), None when nothing is pending."""
        if self._deadline is None:
            return None
        return max(0.0, self._deadline - self._clock())

    def poll(self) -> None:
        """Hand the pending batch over if it is due (by size or by time)."""
        if self._deadline is not None and (
            self.pending >= self.max_rows or self._clock() >= self._deadline
        ):
            self.flush()

    def flush(self) -> bool:
        """Hand everything pending to the committer now; False if it had to stay pending."""
        self._raise_error()
        if not self._samples and not self._events:
            self._deadline = None
            return True
        batch = (self._samples, self._events)
        if self.live:
            try:
                self._queue.put_nowait(batch)
            except queue.Full:  # the committer is behind: let the batch grow, bounded
                self._deadline = self._clock() + self.max_delay
                self._bound_pending()
                return False
        else:
            self._queue.put(batch)
        self._samples, self._events, self._deadline = [], [], None
        if self.on_handoff is not None:
            self.on_handoff()
        return True

    def _bound_pending(self) -> None:
        excess = self.pending - self.max_pending
        if excess > 0:
            cut = min(excess, len(self._samples))
            del self._samples[:cut]
            del self._events[: excess - cut]
            self.lost += excess
            if self.lost >= 2 * self._lost_logged:  # log at 1, 2, 4, 8, ... lost
                self._lost_logged = self.lost
                log.error("store unavailable: %d pending items dropped so far", self.lost)

    def wait(self, timeout: float | None = None) -> bool:
        """Hand over what is pending and wait until the committer has written everything."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self.flush():
            if deadline is not None and time.monotonic() >= deadline:
                return False
            time.sleep(0.002)
        with self._queue.all_tasks_done:
            while self._queue.unfinished_tasks:
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return False
                self._queue.all_tasks_done.wait(remaining)
        self._raise_error()
        return True

    def close(self, timeout: float = 30.0) -> None:
        """Commit what is pending (a failing store gets one last attempt) and stop."""
        if not self._thread.is_alive():
            return
        try:
            self.wait(timeout)
        finally:
            self._closing.set()
            if self.pending:
                self.lost += self.pending
                log.error("closing with %d uncommitted items lost", self.pending)
                self._samples, self._events, self._deadline = [], [], None
            self._queue.put(_STOP)
            self._thread.join(timeout)

    def _raise_error(self) -> None:
        error, self._error = self._error, None
        if error is not None:
            raise error

    # ------------------------------------------------------------------ committer thread
    def _commit_loop(self) -> None:
        while True:
            batch = self._queue.get()
            try:
                if batch is _STOP:
                    return
                self._commit(*batch)
            finally:
                self._queue.task_done()

    def _commit(self, samples: list[Sample], events: list[LinkEvent]) -> None:
        while True:
            started = time.perf_counter()
            try:
                new_rows = self.store.write(samples, events)
                break
            except StoreError as exc:
                self.failures += 1
                if not self.live or self._closing.is_set():
                    log.error("commit of %d samples and %d events failed: %s", len(samples),
                              len(events), exc)
                    self.lost += len(samples) + len(events)
                    self._error = exc
                    return
                log.error("commit of %d samples and %d events failed (retrying in %.1f s): %s",
                          len(samples), len(events), self.retry_delay, exc)
                if self._closing.wait(self.retry_delay):
                    continue  # one last attempt, then the branch above gives up
        self.commits += 1
        self.committed_samples += len(samples)
        self.committed_events += len(events)
        if self.on_commit is not None:
            self.on_commit(Commit(self.commits, len(samples), len(events), new_rows,
                                  self.committed_samples, time.perf_counter() - started))
