"""Live subscription to committed rows, in process: callbacks and async iterators.

The ingest process is the only writer; after each committed batch it publishes the batch's
rows here. Subscribers filter by UAV and topic. Callbacks run on the committing thread right
after the commit (the writer's commit thread in the station), so they must be quick (hand work
to a queue); an exception in one is logged and never reaches the writer. Async iterators get
rows through their event loop's queue; a consumer that falls ``maxsize`` rows behind loses the
oldest and is told how many in :attr:`LiveRows.overflowed`.
"""

from __future__ import annotations

import asyncio
import collections
import logging
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from uavmesh.ground.schema import Row, Sample

log = logging.getLogger(__name__)

RowCallback = Callable[[Row], None]


@dataclass(frozen=True)
class _Filter:
    uav: str | None
    topic: str | None

    def matches(self, row: Row) -> bool:
        return (self.uav is None or row.uav == self.uav) and (
            self.topic is None or row.topic == self.topic
        )


class Subscription:
    """A registered callback; :meth:`close` (or ``with``) unregisters it."""

    def __init__(self, feed: Feed, callback: RowCallback, where: _Filter) -> None:
        self._feed = feed
        self.callback = callback
        self.where = where
        self.closed = False

    def deliver(self, rows: Sequence[Row]) -> None:
        for row in rows:
            if self.where.matches(row):
                try:
                    self.callback(row)
                except Exception:
                    log.exception("live-feed callback %r failed on a row of %s/%s",
                                  self.callback, row.uav, row.topic)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._feed._remove(self)

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


class LiveRows:
    """Async iterator over committed rows: ``async for row in store.feed.rows(uav="uav1")``.

    Create it inside the event loop that consumes it. ``aclose()`` (or ``async with``)
    unregisters it; the iterator then ends once the rows already queued are read.
    """

    def __init__(self, feed: Feed, where: _Filter, maxsize: int) -> None:
        self._loop = asyncio.get_running_loop()
        self._feed = feed
        self._where = where
        self._maxsize = maxsize
        self._buffer: collections.deque[Row] = collections.deque()
        self._wakeup = asyncio.Event()
        self._closed = False
        self.overflowed = 0
        feed._add(self)

    # -- writer thread side
    def deliver(self, rows: Sequence[Row]) -> None:
        matched = [row for row in rows if self._where.matches(row)]
        if matched and not self._loop.is_closed():
            try:
                self._loop.call_soon_threadsafe(self._push, matched)
            except RuntimeError:  # the loop closed between the check and the call
                self._feed._remove(self)

    # -- event loop side
    def _push(self, rows: list[Row]) -> None:
        self._buffer.extend(rows)
        excess = len(self._buffer) - self._maxsize
        if excess > 0:
            for _ in range(excess):
                self._buffer.popleft()
            if self.overflowed == 0:
                log.warning("live-feed consumer is %d rows behind; dropping the oldest", excess)
            self.overflowed += excess
        self._wakeup.set()

    def __aiter__(self) -> LiveRows:
        return self

    async def __anext__(self) -> Row:
        while not self._buffer:
            if self._closed:
                raise StopAsyncIteration
            self._wakeup.clear()
            await self._wakeup.wait()
        return self._buffer.popleft()

    async def get(self, timeout: float | None = None) -> Row:
        """The next row, waiting at most ``timeout`` seconds (``TimeoutError`` after)."""
        return await asyncio.wait_for(self.__anext__(), timeout)

    async def aclose(self) -> None:
        self.close()

    def close(self) -> None:
        """Unregister; safe to call from the loop's thread only."""
        self._closed = True
        self._feed._remove(self)
        self._wakeup.set()

    async def __aenter__(self) -> LiveRows:
        return self

    async def __aexit__(self, *_exc: object) -> None:
        self.close()


class Feed:
    """The in-process publisher of committed rows."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._subscribers: tuple[Any, ...] = ()  # Subscription | LiveRows

    @property
    def active(self) -> bool:
        """Whether anyone listens (the writer builds rows for publishing only then)."""
        return bool(self._subscribers)

    def subscribe(
        self, callback: RowCallback, *, uav: str | None = None, topic: str | None = None
    ) -> Subscription:
        """Call ``callback(row)`` for every committed row of ``uav`` / ``topic`` (None: all)."""
        subscription = Subscription(self, callback, _Filter(uav, topic))
        self._add(subscription)
        return subscription

    def rows(
        self, *, uav: str | None = None, topic: str | None = None, maxsize: int = 100_000
    ) -> LiveRows:
        """An async iterator of committed rows; call it from inside the consuming event loop."""
        return LiveRows(self, _Filter(uav, topic), maxsize)

    def publish(self, rows: Sequence[Row]) -> None:
        for subscriber in self._subscribers:
            subscriber.deliver(rows)

    def publish_samples(self, samples: Sequence[Sample]) -> None:
        """Publish ``samples`` as rows, building the rows only when someone listens."""
        if self._subscribers and samples:
            self.publish([Row.from_sample(sample) for sample in samples])

    def _add(self, subscriber: Any) -> None:
        with self._lock:
            self._subscribers = (*self._subscribers, subscriber)

    def _remove(self, subscriber: Any) -> None:
        with self._lock:
            self._subscribers = tuple(s for s in self._subscribers if s is not subscriber)
