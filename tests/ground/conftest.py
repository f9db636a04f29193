"""Fixtures of the ground tests: the same store suite on SQLite and on a real PostgreSQL."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from uavmesh.codec import Layout, compile_layout
from uavmesh.ground.store import Store, open_store
from uavmesh.ground.testing import TempPostgres, find_bindir
from uavmesh.msgs import load_typestore


@pytest.fixture(scope="session")
def typestore() -> Any:
    return load_typestore()


@pytest.fixture(scope="session")
def pth(typestore: Any) -> Layout:
    return compile_layout(typestore, "environ_msgs/msg/Pth")


@pytest.fixture(scope="session")
def pg_server() -> Iterator[TempPostgres]:
    """One temporary PostgreSQL server for the session (initdb + pg_ctl on a unix socket)."""
    if find_bindir() is None:
        pytest.skip("no PostgreSQL server binaries (initdb, pg_ctl) on this machine")
    with TempPostgres() as server:
        yield server


@pytest.fixture(params=["sqlite", "postgresql"])
def store_url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """A fresh store URL: a SQLite file, or a new database on the temporary PostgreSQL."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'store.sqlite'}"
    server: TempPostgres = request.getfixturevalue("pg_server")
    return server.create_database()


@pytest.fixture
def store(store_url: str) -> Iterator[Store]:
    with open_store(store_url) as opened:
        yield opened
