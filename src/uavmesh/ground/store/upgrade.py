"""Schema versions of the SQL stores, and the upgrade of an older store on open.

- version 1: the tables of :mod:`.sql` without ``src`` (no ``schema_info`` table);
- version 2: every data table has ``src`` (the radio source address, ``''`` for rows stored
  before), and ``replay_marks`` keeps the newest accepted ``(t, seq)`` per (src, code).

Opening a version-1 store adds both, in one transaction (a metadata change: no row is
rewritten). A store that cannot be written (a read-only file) cannot be upgraded: that is a
:class:`StoreError` naming the store and what to do. A store newer than this uavmesh is
refused the same way.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

from uavmesh.ground.errors import StoreError
from uavmesh.ground.store.tables import quote

if TYPE_CHECKING:
    from uavmesh.ground.store.sql import SqlStore

SCHEMA_VERSION = 2


def meta_statements(text: str, real: str) -> list[str]:
    """``CREATE TABLE IF NOT EXISTS`` of the version-2 metadata tables."""
    return [
        f"CREATE TABLE IF NOT EXISTS schema_info (name {text} PRIMARY KEY, value {text} NOT"
        " NULL)",
        f"CREATE TABLE IF NOT EXISTS replay_marks (src {text} NOT NULL, code INTEGER NOT NULL,"
        f" t {real} NOT NULL, seq INTEGER NOT NULL, PRIMARY KEY (src, code))",
    ]


def upgrade(store: SqlStore) -> None:
    """Bring ``store`` to :data:`SCHEMA_VERSION` (see the module docstring)."""
    try:
        with store._transaction():
            for statement in meta_statements(store.text_type, store.float_type):
                store._execute(statement)
            version = _version(store)
            if version > SCHEMA_VERSION:
                raise StoreError(f"{store.url}: store schema version {version} is newer than"
                                 f" this uavmesh ({SCHEMA_VERSION}): upgrade uavmesh")
            if version < 2:
                _add_src_columns(store)
                p = store.placeholder
                store._execute(f"INSERT INTO schema_info (name, value) VALUES ({p}, {p})",
                               ("version", str(SCHEMA_VERSION)))
    except StoreError:
        raise
    except Exception as exc:
        raise StoreError(
            f"{store.url}: cannot upgrade the store to schema version {SCHEMA_VERSION}"
            f" (radio source addresses and replay marks): {exc}; open it once where it can"
            " be written (e.g. with `uavmesh ground`)"
        ) from exc


def _version(store: SqlStore) -> int:
    rows = store._execute("SELECT value FROM schema_info WHERE name = 'version'")
    return int(rows[0][0]) if rows else 1


def _add_src_columns(store: SqlStore) -> None:
    for table, columns in store._execute("SELECT table_name, columns FROM layouts"):
        if "src" in json.loads(columns):
            raise StoreError(f"{store.url}: table {table} has a message field named 'src';"
                             " it cannot get the radio source column: export and re-ingest it")
        store._execute(f"ALTER TABLE {quote(table)} ADD COLUMN src {store.text_type} NOT NULL"
                       " DEFAULT ''")
