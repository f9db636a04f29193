"""SQLite backend: one file, WAL journal, ``synchronous=NORMAL`` (or ``FULL``).

In WAL mode a committed transaction survives any crash of the writing process (``NORMAL``)
and, with ``FULL``, power loss as well; readers in other processes never block the writer.
"""

from __future__ import annotations

import contextlib
import logging
import sqlite3
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, ClassVar

from uavmesh.ground.errors import StoreError, StoreMissingError, StoreUrlError
from uavmesh.ground.store.registry import OpenOptions
from uavmesh.ground.store.sql import SqlStore
from uavmesh.ground.store.tables import FIXED_COLUMNS, TableSpec, quote, wrap_u64
from uavmesh.ground.store.url import StoreUrl

log = logging.getLogger(__name__)

BUSY_TIMEOUT_S = 5.0
SYNCHRONOUS_MODES = ("NORMAL", "FULL")

_INTEGER = "INTEGER NOT NULL"
_REAL = "REAL"  # nullable: SQLite stores NaN as NULL


def open_sqlite(url: StoreUrl, options: OpenOptions) -> SqliteStore:
    """The registry's factory: ``synchronous`` from the options, else the URL, else NORMAL."""
    url_options = dict(url.options)
    mode = (options.synchronous or url_options.pop("synchronous", "NORMAL")).upper()
    if url_options:
        raise StoreUrlError(f"unknown SQLite URL option(s): {', '.join(url_options)}")
    if mode not in SYNCHRONOUS_MODES:
        raise StoreUrlError(f"synchronous={mode!r}: expected NORMAL or FULL")
    return SqliteStore(url, create=options.create, synchronous=mode)


class SqliteStore(SqlStore):
    """The default store: a SQLite file in WAL mode."""

    placeholder: ClassVar[str] = "?"
    column_types: ClassVar[dict[str, str]] = (
        dict.fromkeys("?BbhHiIqQ", _INTEGER) | {"f": _REAL, "d": _REAL}
    )
    float_type: ClassVar[str] = "REAL"
    table_options: ClassVar[str] = " WITHOUT ROWID"  # the key is the table: one b-tree

    def __init__(self, url: StoreUrl, *, create: bool = True, synchronous: str = "NORMAL") -> None:
        super().__init__(url)
        self.path = url.target
        self.synchronous = synchronous
        if not create and self.path != ":memory:" and not Path(self.path).is_file():
            raise StoreMissingError(f"{self.url}: no such store")
        try:
            self._conn = sqlite3.connect(
                self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None, check_same_thread=False
            )
            self._setup(create)
        except sqlite3.Error as exc:
            raise StoreError(f"{self.url}: cannot open: {exc}") from exc
        self._insert_sql: dict[str, str] = {}

    def _setup(self, create: bool) -> None:
        mode = self._conn.execute("PRAGMA journal_mode=WAL").fetchone()[0]
        if mode.lower() != "wal" and self.path != ":memory:":
            raise StoreError(f"{self.url}: cannot switch to WAL (journal_mode is {mode})")
        self._conn.execute(f"PRAGMA synchronous={self.synchronous}")
        if create:
            self._create_meta()
        elif not self._execute(
            "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'layouts'"
        ):
            raise StoreMissingError(f"{self.url}: not a uavmesh store (no layouts table)")
        self._upgrade()
        self._load_meta()

    def _execute(self, sql: str, params: Sequence[Any] = ()) -> list[tuple[Any, ...]]:
        return self._conn.execute(sql, params).fetchall()

    def _executemany(self, sql: str, params: Sequence[Sequence[Any]]) -> None:
        self._conn.executemany(sql, params)

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[None]:
        self._conn.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self._conn.execute("ROLLBACK")
            raise
        self._conn.execute("COMMIT")

    def _convert_in(self, spec: TableSpec, rows: list[tuple[Any, ...]]) -> list[tuple[Any, ...]]:
        wide = [len(FIXED_COLUMNS) + i for i, code in enumerate(spec.codes) if code == "Q"]
        if not wide:
            return rows
        out = []
        for row in rows:
            values = list(row)
            for index in wide:
                values[index] = wrap_u64(values[index])
            out.append(tuple(values))
        return out

    def _insert_rows(self, spec: TableSpec, rows: list[tuple[Any, ...]]) -> int:
        sql = self._insert_sql.get(spec.table)
        if sql is None:
            columns = [*FIXED_COLUMNS, *map(quote, spec.columns)]
            sql = self._insert_sql[spec.table] = (
                f"INSERT INTO {quote(spec.table)} ({', '.join(columns)}) VALUES"
                f" ({', '.join('?' * len(columns))}) ON CONFLICT DO NOTHING"
            )
        cursor = self._conn.executemany(sql, rows)
        return max(cursor.rowcount, 0)

    def integrity_check(self) -> list[str]:
        with self._lock:
            return [str(row[0]) for row in self._execute("PRAGMA integrity_check")]

    def close(self) -> None:
        with self._lock, contextlib.suppress(sqlite3.Error):
            self._conn.close()
