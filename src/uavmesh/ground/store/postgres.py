"""PostgreSQL backend (psycopg 3): the same tables, written by ``COPY`` into a staging table.

Each batch is copied into a per-connection temporary table and moved with one
``INSERT ... SELECT ... ON CONFLICT DO NOTHING``, inside the batch's transaction. Credentials
come from the URL's environment: libpq reads ``PGPASSWORD`` / ``PGPASSFILE`` itself.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator, Sequence
from typing import Any, ClassVar

import psycopg

from uavmesh.ground.errors import StoreError, StoreMissingError
from uavmesh.ground.store.registry import OpenOptions
from uavmesh.ground.store.sql import SqlStore
from uavmesh.ground.store.tables import FIXED_COLUMNS, TableSpec, quote
from uavmesh.ground.store.url import StoreUrl

log = logging.getLogger(__name__)

CONNECT_TIMEOUT_S = 10


def open_postgres(url: StoreUrl, options: OpenOptions) -> PostgresStore:
    """The registry's factory."""
    return PostgresStore(url, create=options.create, password=options.password)


class PostgresStore(SqlStore):
    """A store in a PostgreSQL database."""

    placeholder: ClassVar[str] = "%s"
    column_types: ClassVar[dict[str, str]] = {
        "?": "BOOLEAN NOT NULL", "B": "SMALLINT NOT NULL", "b": "SMALLINT NOT NULL",
        "h": "SMALLINT NOT NULL", "H": "INTEGER NOT NULL", "i": "INTEGER NOT NULL",
        "I": "BIGINT NOT NULL", "q": "BIGINT NOT NULL", "Q": "NUMERIC(20, 0) NOT NULL",
        "f": "REAL NOT NULL", "d": "DOUBLE PRECISION NOT NULL",
    }
    float_type: ClassVar[str] = "DOUBLE PRECISION"

    def __init__(self, url: StoreUrl, *, create: bool = True, password: str | None = None) -> None:
        super().__init__(url)
        self._target = url.target
        self._password = password
        self._staged: set[str] = set()
        self._copy_sql: dict[str, tuple[str, str]] = {}
        self._closed = False
        self._conn = self._connect()
        try:
            self._setup(create)
        except psycopg.Error as exc:
            self._conn.close()
            raise StoreError(f"{self.url}: cannot open: {exc}") from exc

    def _connect(self) -> psycopg.Connection[tuple[Any, ...]]:
        extra: dict[str, Any] = {"password": self._password} if self._password is not None else {}
        try:
            conn = psycopg.connect(
                self._target, autocommit=True, connect_timeout=CONNECT_TIMEOUT_S,
                application_name="uavmesh-ground", **extra,
            )
        except psycopg.Error as exc:
            raise StoreError(f"{self.url}: cannot connect: {exc}".strip()) from exc
        self._staged.clear()  # temporary staging tables live and die with a connection
        return conn

    def _ensure_open(self) -> None:
        if self._closed:
            raise StoreError(f"{self.url}: the store is closed")
        if self._conn.closed or self._conn.broken:
            log.warning("%s: connection lost; reconnecting", self.url)
            self._conn = self._connect()

    def _setup(self, create: bool) -> None:
        if create:
            self._create_meta()
        elif not self._execute("SELECT to_regclass('layouts')")[0][0]:
            raise StoreMissingError(f"{self.url}: not a uavmesh store (no layouts table)")
        self._upgrade()
        self._load_meta()

    def _execute(self, sql: str, params: Sequence[Any] = ()) -> list[tuple[Any, ...]]:
        with self._conn.cursor() as cursor:
            cursor.execute(sql, params or None)
            return cursor.fetchall() if cursor.description is not None else []

    def _executemany(self, sql: str, params: Sequence[Sequence[Any]]) -> None:
        with self._conn.cursor() as cursor:
            cursor.executemany(sql, params)

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[None]:
        with self._conn.transaction():
            yield

    def _statements(self, spec: TableSpec) -> tuple[str, str]:
        found = self._copy_sql.get(spec.table)
        if found is None:
            stage = quote("stage_" + spec.table)
            columns = ", ".join([*FIXED_COLUMNS, *map(quote, spec.columns)])
            found = self._copy_sql[spec.table] = (
                f"COPY {stage} ({columns}) FROM STDIN",
                f"INSERT INTO {quote(spec.table)} ({columns}) SELECT {columns} FROM {stage}"
                " ON CONFLICT DO NOTHING",
            )
        return found

    def _insert_rows(self, spec: TableSpec, rows: list[tuple[Any, ...]]) -> int:
        if spec.table not in self._staged:
            self._execute(
                f"CREATE TEMPORARY TABLE IF NOT EXISTS {quote('stage_' + spec.table)}"
                f" (LIKE {quote(spec.table)}) ON COMMIT DELETE ROWS"
            )
            self._staged.add(spec.table)
        copy_sql, move_sql = self._statements(spec)
        with self._conn.cursor() as cursor:
            with cursor.copy(copy_sql) as copy:
                for row in rows:
                    copy.write_row(row)
            cursor.execute(move_sql)
            return max(cursor.rowcount, 0)

    def write(self, samples: Sequence[Any], events: Sequence[Any] = ()) -> int:
        try:
            return super().write(samples, events)
        except StoreError:
            # A temp table created inside a rolled-back transaction is gone again.
            self._staged.clear()
            raise

    def integrity_check(self) -> list[str]:
        """PostgreSQL guards its own pages; check every table is readable and counted."""
        problems = []
        for table in ("layouts", "streams", "latest", "link_events", *sorted(self._specs)):
            try:
                self._read(f"SELECT COUNT(*) FROM {quote(table)}")
            except StoreError as exc:
                problems.append(f"{table}: {exc}")
        return problems or ["ok"]

    def close(self) -> None:
        with self._lock, contextlib.suppress(psycopg.Error):
            self._closed = True
            self._conn.close()
