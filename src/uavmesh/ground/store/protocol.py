"""What every store offers, whatever its backend: the only interface its users see."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Protocol, runtime_checkable

from uavmesh.ground.feed import Feed
from uavmesh.ground.schema import LinkEvent, Row, Sample, StreamInfo
from uavmesh.ground.store.tables import TableSpec


@runtime_checkable
class Store(Protocol):
    """A durable time-series store. Open one with :func:`open_store`; close it (or use
    ``with``) when done.

    ``url`` is the store's URL without a password; ``feed`` publishes committed rows.
    """

    url: str
    feed: Feed

    def write(self, samples: Sequence[Sample], events: Sequence[LinkEvent] = ()) -> int:
        """Commit ``samples`` and ``events`` as one batch; return how many rows are new."""
        ...

    def query(
        self, *, uav: str | None = None, topic: str | None = None, since: float | None = None,
        until: float | None = None, type: str | None = None, limit: int | None = None,
    ) -> list[Row]:
        """Rows of ``uav`` / ``topic`` / ``type`` with ``since <= t <= until``, by time."""
        ...

    def iter_query(
        self, *, uav: str | None = None, topic: str | None = None, since: float | None = None,
        until: float | None = None, type: str | None = None, limit: int | None = None,
    ) -> Iterator[Row]:
        """Like :meth:`query`, lazily."""
        ...

    def latest(self, *, uav: str | None = None, topic: str | None = None) -> list[Row]:
        """The newest row (by sample time) of each matching (uav, topic)."""
        ...

    def streams(self) -> list[StreamInfo]:
        """Every (uav, topic) stream and its table, sorted."""
        ...

    def stream_rows(self, stream: StreamInfo) -> list[Row]:
        """Every row of one stream, by time."""
        ...

    def table_spec(self, table: str) -> TableSpec:
        """The layout (type, digest, fields, codes) of one stream's table."""
        ...

    def series(self, uav: str, topic: str) -> list[tuple[float, int, float]]:
        """``(t, seq, delay)`` of every row of one stream, by sample time."""
        ...

    def all_series(self) -> dict[tuple[str, str], list[tuple[float, int, float]]]:
        """``{(uav, topic): series}`` of every stream at once (as :meth:`series` gives one)."""
        ...

    def events(self, *, uav: str | None = None, kind: str | None = None) -> list[LinkEvent]:
        """Stored link events, by receive time."""
        ...

    def event_totals(self) -> dict[tuple[str, str, str], int]:
        """``{(uav, topic, kind): summed count}`` over all link events."""
        ...

    def replay_marks(self, since: float | None = None) -> dict[tuple[str, int], tuple[float, int]]:
        """``{(src, code): (t, seq)}``: the newest stored sample per radio source address and
        sensor code, those with ``t >= since`` (a restarted station's replay memory)."""
        ...

    def count(self) -> int:
        """Rows in the whole store."""
        ...

    def refresh(self) -> None:
        """See the streams that another process added meanwhile."""
        ...

    def integrity_check(self) -> list[str]:
        """``["ok"]`` when the store is sound, else the problems found."""
        ...

    def close(self) -> None: ...

    def __enter__(self) -> Store: ...

    def __exit__(self, *_exc: object) -> None: ...
