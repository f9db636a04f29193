"""The SQLite backend: opening (missing files, memory, bad options, unusable paths) and stores
whose layouts rows say more than the default naming does."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest

from uavmesh.codec import Layout
from uavmesh.ground import open_store
from uavmesh.ground.errors import StoreError, StoreMissingError, StoreUrlError
from uavmesh.ground.store.tables import TableSpec

from ..helpers import pth_sample, pth_series


def test_a_missing_store_is_not_created_when_only_read(tmp_path: Path) -> None:
    path = tmp_path / "missing.sqlite"
    with pytest.raises(StoreMissingError, match=r"missing.sqlite: no such store$"):
        open_store(f"sqlite:///{path}", create=False)
    assert not path.exists()


def test_a_memory_store_opens_and_an_empty_one_is_not_a_store(pth: Layout) -> None:
    with open_store("sqlite:///:memory:") as store:
        assert store.write(pth_series(pth, 3)) == 3
    with pytest.raises(StoreMissingError, match="not a uavmesh store"):
        open_store("sqlite:///:memory:", create=False)


def test_bad_options_are_named(tmp_path: Path) -> None:
    with pytest.raises(StoreUrlError, match=r"^unknown SQLite URL option\(s\): colour, size$"):
        open_store(f"sqlite:///{tmp_path}/a.sqlite?colour=red&size=2")
    with pytest.raises(StoreUrlError, match=r"^synchronous='OFF': expected NORMAL or FULL$"):
        open_store(f"sqlite:///{tmp_path}/a.sqlite", synchronous="off")


def test_a_path_sqlite_cannot_open_is_a_store_error(tmp_path: Path) -> None:
    with pytest.raises(StoreError, match=rf"^sqlite:///{tmp_path}: cannot open: "):
        open_store(f"sqlite:///{tmp_path}")  # a directory


def test_columns_are_read_by_the_names_layouts_records(tmp_path: Path, pth: Layout) -> None:
    path = tmp_path / "renamed.sqlite"
    with open_store(f"sqlite:///{path}") as store:
        store.write([pth_sample(pth, 0, 1.0, pressure=990.0)])
    spec = TableSpec.for_layout(pth)
    columns = ["c_" + name for name in spec.columns]
    with sqlite3.connect(path) as conn:
        for old, new in zip(spec.columns, columns, strict=True):
            conn.execute(f'ALTER TABLE "{spec.table}" RENAME COLUMN "{old}" TO "{new}"')
        conn.execute("UPDATE layouts SET columns = ?", (json.dumps(columns),))
    with open_store(f"sqlite:///{path}") as store:
        (row,) = store.query()
        assert row.fields["pressure"] == 990.0


def test_a_layouts_row_that_does_not_match_its_type_is_refused(tmp_path: Path,
                                                              pth: Layout) -> None:
    path = tmp_path / "forged.sqlite"
    with open_store(f"sqlite:///{path}") as store:
        store.write([pth_sample(pth, 0, 1.0)])
    with sqlite3.connect(path) as conn:
        conn.execute("UPDATE layouts SET table_name = 'elsewhere'")
    with pytest.raises(StoreError, match=r"layouts row 'elsewhere' does not match its type$"):
        open_store(f"sqlite:///{path}")
