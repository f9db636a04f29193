"""Store URL shapes: a server URL stays whole, a bare path is a file URL without options."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavmesh.ground.errors import StoreUrlError
from uavmesh.ground.store import StoreUrl, open_store, parse_url


def test_a_server_url_is_kept_whole_without_options() -> None:
    url = "postgresql://me@host/db?sslmode=require"
    assert parse_url(url) == StoreUrl("postgresql", url, {}, is_file=False)
    assert parse_url(url).is_file is False


def test_a_bare_path_is_a_file_url_without_options() -> None:
    assert parse_url("data/flight.sqlite") == StoreUrl("sqlite", "data/flight.sqlite", {})
    assert parse_url("data/flight.sqlite").redacted == "sqlite:///data/flight.sqlite"


def test_a_file_url_needs_three_slashes_and_a_path() -> None:
    assert parse_url("sqlite:///a").target == "a"
    message = r"^'sqlite://rel/x.sqlite': write sqlite:///relative/path or sqlite:////absolute/path$"
    with pytest.raises(StoreUrlError, match=message):
        parse_url("sqlite://rel/x.sqlite")


def test_only_the_first_separator_ends_the_scheme() -> None:
    assert parse_url("sqlite:///dir/a://b.sqlite").target == "dir/a://b.sqlite"
    server = parse_url("postgresql://me@host/db?application_name=a://b")
    assert server.backend == "postgresql" and server.target.endswith("a://b")


def test_a_blank_option_is_kept_and_judged(tmp_path: Path) -> None:
    assert parse_url("sqlite:///a.sqlite?flag=").options == {"flag": ""}
    with pytest.raises(StoreUrlError, match="synchronous=''"):
        open_store(f"sqlite:///{tmp_path}/a.sqlite?synchronous=")


def test_a_bare_path_needs_a_known_suffix() -> None:
    with pytest.raises(StoreUrlError) as error:
        parse_url("flight.txt")
    assert str(error.value) == (
        "'flight.txt': not a store URL (known schemes: postgres://, postgresql://, sqlite://;"
        " a bare path must end in one of .db, .sqlite, .sqlite3)")
