"""The SQL machinery the SQLite and PostgreSQL backends share. Both keep

- one data table per (message type, layout digest): ``uav, topic, t, t_rx, delay, seq`` and one
  typed column per dotted field, with the primary key ``(uav, topic, t, seq)``: unique on
  (uav, topic, seq, t), so inserts are idempotent, and the index on (uav, topic, t);
- ``layouts`` (the field list and column names of each data table), ``streams`` (which
  (uav, topic) lives in which table), ``latest`` (the newest row per (uav, topic), kept by
  upsert) and ``link_events`` (duplicates, bad frames, unknown codes ... for ``link-stats``);
- ``replay_marks`` (the newest ``(t, seq)`` per radio source and code, for a restarted
  station) and ``schema_info`` (the schema version; older stores are upgraded on open, see
  :mod:`.upgrade`).

:meth:`SqlStore.write` commits one batch atomically: a crash loses at most the batch in
flight, never a committed one, and never leaves the store unreadable.
"""

from __future__ import annotations

import heapq
import json
import logging
import threading
from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator, Sequence
from typing import Any, ClassVar

from uavmesh.codec import Layout
from uavmesh.ground.errors import StoreError
from uavmesh.ground.feed import Feed
from uavmesh.ground.schema import LinkEvent, Row, Sample, StreamInfo
from uavmesh.ground.store.tables import FIXED_COLUMNS, TableSpec, quote
from uavmesh.ground.store.upgrade import upgrade
from uavmesh.ground.store.url import StoreUrl

log = logging.getLogger(__name__)

STREAM_CACHE = 65_536
"""Committed (uav, topic, table) streams remembered to skip their insert; past this the cache
starts over (the insert is idempotent), so a flood of new hostnames cannot grow memory."""
EVENT_COLUMNS = ("kind", "uav", "topic", "seq", "t", "t_rx", "detail", "count")
LATEST_COLUMNS = ("uav", "topic", "type", "digest", "t", "t_rx", "delay", "seq", "fields")


def _where(clauses: Iterable[tuple[str, Any]], placeholder: str) -> tuple[str, list[Any]]:
    parts, params = [], []
    for clause, value in clauses:
        if value is not None:
            parts.append(clause.replace("?", placeholder))
            params.append(value)
    return (" WHERE " + " AND ".join(parts)) if parts else "", params


def _row_sort_key(row: Row) -> tuple[float, str, str, int]:
    return (row.t, row.uav, row.topic, row.seq)


class SqlStore(ABC):
    """The backend-independent part of a SQL store (a :class:`Store`); subclasses speak one
    SQL dialect."""

    placeholder: ClassVar[str] = "?"
    column_types: ClassVar[dict[str, str]] = {}
    text_type: ClassVar[str] = "TEXT"
    float_type: ClassVar[str] = "DOUBLE PRECISION"
    table_options: ClassVar[str] = ""

    def __init__(self, url: StoreUrl) -> None:
        self.url = url.redacted
        self.feed = Feed()
        self._lock = threading.RLock()
        self._specs: dict[str, TableSpec] = {}  # table name -> spec, committed
        self._by_layout: dict[Layout, TableSpec] = {}
        self._streams: set[tuple[str, str, str]] = set()  # (uav, topic, table), committed

    # ------------------------------------------------------------------ backend hooks
    @abstractmethod
    def _execute(self, sql: str, params: Sequence[Any] = ()) -> list[tuple[Any, ...]]:
        """Run one statement; return its rows (empty for statements without)."""

    @abstractmethod
    def _executemany(self, sql: str, params: Sequence[Sequence[Any]]) -> None: ...

    @abstractmethod
    def _transaction(self) -> Any:
        """A context manager: commit on success, roll back on error."""

    @abstractmethod
    def _insert_rows(self, spec: TableSpec, rows: list[tuple[Any, ...]]) -> int:
        """Insert data rows (fixed columns then fields), ignoring conflicts; return new rows."""

    @abstractmethod
    def integrity_check(self) -> list[str]:
        """``["ok"]`` when the store is sound, else the problems found."""

    @abstractmethod
    def close(self) -> None: ...

    def _convert_in(self, spec: TableSpec, rows: list[tuple[Any, ...]]) -> list[tuple[Any, ...]]:
        """Backend-specific value conversion before insert (default: none)."""
        return rows

    def _ensure_open(self) -> None:  # noqa: B027 - optional hook, a no-op by default
        """Reconnect if the backend lost its connection (default: nothing to do)."""

    # ------------------------------------------------------------------ schema
    def _create_meta(self) -> None:
        text, real = self.text_type, self.float_type
        statements = [
            f"CREATE TABLE IF NOT EXISTS layouts (table_name {text} PRIMARY KEY, type {text} NOT"
            f" NULL, digest {text} NOT NULL, fields {text} NOT NULL, codes {text} NOT NULL,"
            f" columns {text} NOT NULL)",
            f"CREATE TABLE IF NOT EXISTS streams (uav {text} NOT NULL, topic {text} NOT NULL,"
            f" table_name {text} NOT NULL, type {text} NOT NULL, digest {text} NOT NULL,"
            " PRIMARY KEY (uav, topic, table_name))",
            f"CREATE TABLE IF NOT EXISTS latest (uav {text} NOT NULL, topic {text} NOT NULL,"
            f" type {text} NOT NULL, digest {text} NOT NULL, t {real} NOT NULL, t_rx {real} NOT"
            f" NULL, delay {real} NOT NULL, seq INTEGER NOT NULL, fields {text} NOT NULL,"
            " PRIMARY KEY (uav, topic))",
            f"CREATE TABLE IF NOT EXISTS link_events (kind {text} NOT NULL, uav {text} NOT NULL,"
            f" topic {text} NOT NULL, seq INTEGER NOT NULL, t {real} NOT NULL, t_rx {real} NOT"
            f" NULL, detail {text} NOT NULL, count INTEGER NOT NULL)",
            "CREATE UNIQUE INDEX IF NOT EXISTS link_events_key ON link_events"
            " (kind, uav, topic, seq, t, t_rx, detail)",
        ]
        with self._transaction():
            for statement in statements:
                self._execute(statement)

    def _upgrade(self) -> None:
        """Bring an older store to this schema version (:mod:`.upgrade`)."""
        upgrade(self)

    def _load_meta(self) -> None:
        for table, type_name, digest, fields, codes, columns in self._execute(
            "SELECT table_name, type, digest, fields, codes, columns FROM layouts"
        ):
            spec = TableSpec.build(
                type_name, digest, json.loads(fields), json.loads(codes), json.loads(columns)
            )
            if spec.table != table:
                raise StoreError(f"{self.url}: layouts row {table!r} does not match its type")
            self._specs[table] = spec
        self._streams = {(u, tp, tb) for u, tp, tb in self._execute(
            "SELECT uav, topic, table_name FROM streams")}

    def _create_table(self, spec: TableSpec) -> None:
        columns = [
            f"uav {self.text_type} NOT NULL", f"topic {self.text_type} NOT NULL",
            f"t {self.float_type} NOT NULL", f"t_rx {self.float_type} NOT NULL",
            f"delay {self.float_type} NOT NULL", "seq INTEGER NOT NULL",
            f"src {self.text_type} NOT NULL DEFAULT ''",
        ]
        columns += [f"{quote(c)} {self.column_types[code]}" for c, code in zip(
            spec.columns, spec.codes, strict=True)]
        # One key serves both needs: unique on (uav, topic, seq, t) -- the idempotency rule --
        # and, with t before seq, the (uav, topic, t) index of every query.
        columns.append("PRIMARY KEY (uav, topic, t, seq)")
        self._execute(f"CREATE TABLE IF NOT EXISTS {quote(spec.table)} ({', '.join(columns)})"
                      f"{self.table_options}")
        p = self.placeholder
        self._execute(
            f"INSERT INTO layouts (table_name, type, digest, fields, codes, columns) VALUES"
            f" ({p}, {p}, {p}, {p}, {p}, {p}) ON CONFLICT DO NOTHING",
            (spec.table, spec.type, spec.digest, json.dumps(spec.fields), json.dumps(spec.codes),
             json.dumps(spec.columns)),
        )

    def _spec_for(self, layout: Layout, new_specs: dict[str, TableSpec]) -> TableSpec:
        spec = self._by_layout.get(layout)
        if spec is not None and (spec.table in self._specs or spec.table in new_specs):
            return spec
        fresh = TableSpec.for_layout(layout)
        known = self._specs.get(fresh.table) or new_specs.get(fresh.table)
        if known is None:
            self._create_table(fresh)
            new_specs[fresh.table] = known = fresh
        elif known.fields != fresh.fields or known.codes != fresh.codes:
            raise StoreError(
                f"table {fresh.table} holds other fields than layout {layout!r}"
                " (a 4-byte digest collision?)"
            )
        self._by_layout[layout] = known
        return known

    # ------------------------------------------------------------------ writing
    def write(self, samples: Sequence[Sample], events: Sequence[LinkEvent] = ()) -> int:
        """Commit ``samples`` and ``events`` as one transaction; return how many rows are new.

        Duplicates of stored rows (same uav, topic, seq, t) are ignored. Once this returns the
        batch is durable; committed rows are then published on :attr:`feed`.
        """
        if not samples and not events:
            return 0
        with self._lock:
            self._ensure_open()
            new_specs: dict[str, TableSpec] = {}
            new_streams: set[tuple[str, str, str]] = set()
            try:
                with self._transaction():
                    inserted = self._write_samples(samples, new_specs, new_streams)
                    self._upsert_latest(samples)
                    self._upsert_marks(samples)
                    self._insert_events(events)
            except StoreError:
                self._forget(new_specs)
                raise
            except Exception as exc:
                self._forget(new_specs)
                raise StoreError(f"{self.url}: write failed: {exc}") from exc
            self._specs.update(new_specs)
            if len(self._streams) + len(new_streams) > STREAM_CACHE:
                self._streams = set()
            self._streams |= new_streams
        self.feed.publish_samples(samples)
        return inserted

    def _forget(self, new_specs: dict[str, TableSpec]) -> None:
        for layout, spec in list(self._by_layout.items()):
            if spec.table in new_specs:
                del self._by_layout[layout]

    def _write_samples(
        self, samples: Sequence[Sample], new_specs: dict[str, TableSpec],
        new_streams: set[tuple[str, str, str]],
    ) -> int:
        groups: dict[Layout, list[tuple[Any, ...]]] = {}
        keys: set[tuple[str, str, Layout]] = set()
        for s in samples:
            rows = groups.get(s.layout)
            if rows is None:
                rows = groups[s.layout] = []
            rows.append((s.uav, s.topic, s.t, s.t_rx, s.t_rx - s.t, s.seq, s.src, *s.values))
            keys.add((s.uav, s.topic, s.layout))
        inserted = 0
        for layout, rows in groups.items():
            spec = self._spec_for(layout, new_specs)
            inserted += self._insert_rows(spec, self._convert_in(spec, rows))
        self._register_streams(keys, new_specs, new_streams)
        return inserted

    def _register_streams(
        self, keys: set[tuple[str, str, Layout]], new_specs: dict[str, TableSpec],
        new_streams: set[tuple[str, str, str]],
    ) -> None:
        fresh = []
        for uav, topic, layout in keys:
            spec = self._spec_for(layout, new_specs)
            key = (uav, topic, spec.table)
            if key not in self._streams:
                fresh.append((uav, topic, spec.table, spec.type, spec.digest))
                new_streams.add(key)
        if fresh:
            p = self.placeholder
            self._executemany(
                f"INSERT INTO streams (uav, topic, table_name, type, digest) VALUES ({p}, {p},"
                f" {p}, {p}, {p}) ON CONFLICT DO NOTHING", fresh,
            )

    def _upsert_latest(self, samples: Sequence[Sample]) -> None:
        newest: dict[tuple[str, str], Sample] = {}
        for s in samples:
            key = (s.uav, s.topic)
            held = newest.get(key)
            if held is None or s.t >= held.t:
                newest[key] = s
        if not newest:
            return
        p = self.placeholder
        updates = ", ".join(f"{c} = excluded.{c}" for c in LATEST_COLUMNS[2:])
        sql = (
            f"INSERT INTO latest ({', '.join(LATEST_COLUMNS)}) VALUES"
            f" ({', '.join([p] * len(LATEST_COLUMNS))}) ON CONFLICT (uav, topic) DO UPDATE SET"
            f" {updates} WHERE excluded.t >= latest.t"
        )
        self._executemany(sql, [
            (s.uav, s.topic, s.layout.type, s.layout.digest_hex, s.t, s.t_rx, s.delay, s.seq,
             json.dumps(dict(zip(s.layout.fields, s.values, strict=True))))
            for s in newest.values()
        ])

    def _upsert_marks(self, samples: Sequence[Sample]) -> None:
        newest: dict[tuple[str, int], tuple[float, int]] = {}
        for s in samples:
            if s.src:
                key, mark = (s.src, s.code), (s.t, s.seq)
                held = newest.get(key)
                if held is None or mark > held:
                    newest[key] = mark
        if not newest:
            return
        p = self.placeholder
        self._executemany(
            f"INSERT INTO replay_marks (src, code, t, seq) VALUES ({p}, {p}, {p}, {p}) ON"
            " CONFLICT (src, code) DO UPDATE SET t = excluded.t, seq = excluded.seq WHERE"
            " excluded.t > replay_marks.t OR (excluded.t = replay_marks.t AND"
            " excluded.seq > replay_marks.seq)",
            [(src, code, t, seq) for (src, code), (t, seq) in newest.items()],
        )

    def replay_marks(self, since: float | None = None) -> dict[tuple[str, int], tuple[float, int]]:
        """``{(src, code): (t, seq)}``: the newest stored sample per radio source and code
        (those with ``t >= since``)."""
        where, params = _where([("t >= ?", since)], self.placeholder)
        rows = self._read(f"SELECT src, code, t, seq FROM replay_marks{where}", params)
        return {(src, int(code)): (float(t), int(seq)) for src, code, t, seq in rows}

    def _insert_events(self, events: Sequence[LinkEvent]) -> None:
        if not events:
            return
        p = self.placeholder
        self._executemany(
            f"INSERT INTO link_events ({', '.join(EVENT_COLUMNS)}) VALUES"
            f" ({', '.join([p] * len(EVENT_COLUMNS))}) ON CONFLICT DO NOTHING",
            [(e.kind, e.uav, e.topic, e.seq, e.t, e.t_rx, e.detail, e.count) for e in events],
        )

    # ------------------------------------------------------------------ reading
    def _read(self, sql: str, params: Sequence[Any] = ()) -> list[tuple[Any, ...]]:
        with self._lock:
            self._ensure_open()
            try:
                return self._execute(sql, params)
            except StoreError:
                raise
            except Exception as exc:
                raise StoreError(f"{self.url}: read failed: {exc}") from exc

    def refresh(self) -> None:
        """Re-read ``layouts`` and ``streams`` (tables another process created meanwhile)."""
        with self._lock:
            self._load_meta()

    def streams(self) -> list[StreamInfo]:
        """Every (uav, topic) stream and its table, sorted."""
        rows = self._read("SELECT uav, topic, type, digest, table_name FROM streams")
        return sorted(StreamInfo(*row) for row in rows)

    def query(
        self, *, uav: str | None = None, topic: str | None = None, since: float | None = None,
        until: float | None = None, type: str | None = None, limit: int | None = None,
    ) -> list[Row]:
        """Rows of ``uav`` / ``topic`` / ``type`` with ``since <= t <= until``, by time."""
        return list(self.iter_query(uav=uav, topic=topic, since=since, until=until, type=type,
                                    limit=limit))

    def iter_query(
        self, *, uav: str | None = None, topic: str | None = None, since: float | None = None,
        until: float | None = None, type: str | None = None, limit: int | None = None,
    ) -> Iterator[Row]:
        """Like :meth:`query`, merging the tables' rows lazily."""
        tables = sorted({
            s.table for s in self.streams()
            if (uav is None or s.uav == uav) and (topic is None or s.topic == topic)
            and (type is None or s.type == type)
        })
        self._ensure_specs(tables)
        parts = [self._query_table(self._specs[t], uav, topic, since, until, limit) for t in tables]
        merged = heapq.merge(*parts, key=_row_sort_key)
        for count, row in enumerate(merged):
            if limit is not None and count >= limit:
                return
            yield row

    def table_spec(self, table: str) -> TableSpec:
        """The layout of data table ``table``."""
        self._ensure_specs([table])
        spec = self._specs.get(table)
        if spec is None:
            raise StoreError(f"{self.url}: no data table {table!r}")
        return spec

    def stream_rows(self, stream: StreamInfo) -> list[Row]:
        """Every row of one stream (one table), by time."""
        return self._query_table(self.table_spec(stream.table), stream.uav, stream.topic,
                                 None, None, None)

    def _ensure_specs(self, tables: Iterable[str]) -> None:
        if any(table not in self._specs for table in tables):
            self.refresh()

    def _query_table(
        self, spec: TableSpec, uav: str | None, topic: str | None, since: float | None,
        until: float | None, limit: int | None,
    ) -> list[Row]:
        where, params = _where(
            [("uav = ?", uav), ("topic = ?", topic), ("t >= ?", since), ("t <= ?", until)],
            self.placeholder,
        )
        columns = ", ".join([*FIXED_COLUMNS, *map(quote, spec.columns)])
        sql = f"SELECT {columns} FROM {quote(spec.table)}{where} ORDER BY t, uav, topic, seq"
        if limit is not None:
            sql += f" LIMIT {int(limit)}"
        return [
            Row(r[0], r[1], spec.type, r[2], r[3], r[4], r[5], spec.convert_out(r[7:]), r[6])
            for r in self._read(sql, params)
        ]

    def latest(self, *, uav: str | None = None, topic: str | None = None) -> list[Row]:
        """The newest row (by sample time) of each matching (uav, topic)."""
        where, params = _where([("uav = ?", uav), ("topic = ?", topic)], self.placeholder)
        rows = self._read(
            f"SELECT uav, topic, type, t, t_rx, delay, seq, fields FROM latest{where}"
            " ORDER BY uav, topic", params,
        )
        return [Row(u, tp, ty, t, t_rx, d, seq, json.loads(f)) for u, tp, ty, t, t_rx, d, seq, f
                in rows]

    def series(self, uav: str, topic: str) -> list[tuple[float, int, float]]:
        """``(t, seq, delay)`` of every row of one stream, by sample time (for link stats)."""
        tables = sorted({s.table for s in self.streams() if s.uav == uav and s.topic == topic})
        p = self.placeholder
        out: list[tuple[float, int, float]] = []
        for table in tables:
            out.extend(self._read(
                f"SELECT t, seq, delay FROM {quote(table)} WHERE uav = {p} AND topic = {p}",
                (uav, topic),
            ))
        out.sort()
        return out

    def all_series(self) -> dict[tuple[str, str], list[tuple[float, int, float]]]:
        """``{(uav, topic): [(t, seq, delay), ...]}`` of every stream, each by sample time.

        One query per data table (not per stream), so reading every stream stays linear.
        """
        tables = sorted({s.table for s in self.streams()})
        out: dict[tuple[str, str], list[tuple[float, int, float]]] = {}
        for table in tables:
            for uav, topic, t, seq, delay in self._read(
                f"SELECT uav, topic, t, seq, delay FROM {quote(table)}"
            ):
                out.setdefault((uav, topic), []).append((t, seq, delay))
        for series in out.values():
            series.sort()
        return out

    def events(self, *, uav: str | None = None, kind: str | None = None) -> list[LinkEvent]:
        """Stored link events, by receive time."""
        where, params = _where([("uav = ?", uav), ("kind = ?", kind)], self.placeholder)
        rows = self._read(
            f"SELECT {', '.join(EVENT_COLUMNS)} FROM link_events{where} ORDER BY t_rx, kind",
            params,
        )
        return [LinkEvent(kind=k, uav=u, topic=tp, seq=sq, t=t, t_rx=rx, detail=d, count=c)
                for k, u, tp, sq, t, rx, d, c in rows]

    def event_totals(self) -> dict[tuple[str, str, str], int]:
        """``{(uav, topic, kind): summed count}`` over all link events."""
        rows = self._read(
            "SELECT uav, topic, kind, SUM(count) FROM link_events GROUP BY uav, topic, kind"
        )
        return {(u, tp, k): int(n) for u, tp, k, n in rows}

    def count(self) -> int:
        """Rows in all data tables."""
        self.refresh()
        return sum(
            int(self._read(f"SELECT COUNT(*) FROM {quote(t)}")[0][0]) for t in self._specs
        )

    def __enter__(self) -> SqlStore:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
