"""The backend registry: schemes, a throw-away backend, options and local files."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from uavmesh.codec import Layout
from uavmesh.ground.errors import StoreUrlError
from uavmesh.ground.store import (
    Backend,
    OpenOptions,
    Store,
    StoreUrl,
    known_schemes,
    open_store,
    parse_url,
    register_backend,
    store_file,
    store_options,
    unregister_backend,
)

from ..helpers import pth_series

FAKE = "fakedb"


@pytest.fixture
def opened() -> Iterator[list[tuple[StoreUrl, OpenOptions]]]:
    """Register ``fakedb:///PATH``: a SQLite store under another scheme, recording each open."""
    calls: list[tuple[StoreUrl, OpenOptions]] = []

    def factory(url: StoreUrl, options: OpenOptions) -> Store:
        calls.append((url, options))
        return open_store(f"sqlite:///{url.target}", create=options.create)

    register_backend(FAKE, Backend(FAKE, factory, file_based=True, options=frozenset()))
    try:
        yield calls
    finally:
        unregister_backend(FAKE)


def test_a_registered_scheme_opens_its_backend(
    opened: list[tuple[StoreUrl, OpenOptions]], tmp_path: Path, pth: Layout
) -> None:
    url = f"{FAKE}:///{tmp_path}/x.db?colour=red"
    assert FAKE in known_schemes()
    with open_store(url) as store:
        assert store.write(pth_series(pth, 5)) == 5
        assert store.count() == 5
    [(parsed, options)] = opened
    assert parsed == StoreUrl(FAKE, f"{tmp_path}/x.db", {"colour": "red"})
    assert options.create and parsed.redacted == f"{FAKE}:///{tmp_path}/x.db"
    assert store_file(url) == tmp_path / "x.db"
    with pytest.raises(StoreUrlError, match="synchronous is not an option of fakedb"):
        open_store(url, synchronous="FULL")
    with pytest.raises(StoreUrlError, match="already registered"):
        register_backend(FAKE, Backend(FAKE, "nowhere:nothing", file_based=True))


def test_an_unknown_scheme_lists_the_known_ones() -> None:
    with pytest.raises(StoreUrlError, match=r"'fakedb'.*postgresql://.*sqlite://"):
        open_store(f"{FAKE}:///x.db")
    with pytest.raises(StoreUrlError, match="built in"):
        unregister_backend("sqlite")


def test_store_file_names_local_files_only() -> None:
    assert store_file(None) == Path("uavmesh.sqlite")
    assert store_file("sqlite:////abs/m.sqlite?synchronous=FULL") == Path("/abs/m.sqlite")
    assert store_file("flight.db") == Path("flight.db")
    assert store_file("postgresql://me@host/db") is None
    assert store_file("postgres://me@host/db") is None
    with pytest.raises(StoreUrlError):
        store_file("mysql://x")


def test_each_backend_declares_its_options() -> None:
    assert store_options("sqlite:///a.sqlite") == {"synchronous"}
    assert store_options("postgresql://me@host/db") == {"password"}


def test_a_password_in_a_server_url_is_seen_and_redacted() -> None:
    parsed = parse_url("postgres://me:secret@host/db")
    assert parsed.backend == "postgresql" and parsed.has_password
    assert parsed.redacted == "postgres://me:***@host/db"
    assert parse_url("postgresql://me@host/db?password=x").has_password
    assert not parse_url("postgresql://me@host/db").has_password
    assert not parse_url("sqlite:///a.sqlite").has_password


def test_an_unregistered_scheme_is_unknown_again(tmp_path: Path) -> None:
    register_backend(FAKE, Backend(FAKE, "nowhere:nothing", file_based=True))
    unregister_backend(FAKE)
    assert FAKE not in known_schemes()
    with pytest.raises(StoreUrlError, match="unknown store scheme"):
        open_store(f"{FAKE}:///{tmp_path}/x.db")
    unregister_backend(FAKE)  # forgetting an unknown scheme is no error


def test_the_known_schemes_are_listed_in_the_message() -> None:
    with pytest.raises(StoreUrlError) as error:
        open_store("mysql://x")
    assert str(error.value) == ("'mysql://x': unknown store scheme 'mysql' (known: postgres://,"
                                " postgresql://, sqlite://)")


def test_the_options_a_backend_declares_reach_its_factory(tmp_path: Path) -> None:
    seen: list[OpenOptions] = []

    def factory(url: StoreUrl, options: OpenOptions) -> Store:
        seen.append(options)
        return open_store(f"sqlite:///{url.target}")

    register_backend(FAKE, Backend(FAKE, factory, file_based=True,
                                   options=frozenset({"password", "synchronous"})))
    try:
        with open_store(f"{FAKE}:///{tmp_path}/x.db", create=False, synchronous="FULL",
                        password="pw"):
            pass
    finally:
        unregister_backend(FAKE)
    assert seen == [OpenOptions(create=False, synchronous="FULL", password="pw")]
