"""Store URL shapes: a server URL stays whole, a bare path is a file URL without options."""

from __future__ import annotations

from uavmesh.ground.store import StoreUrl, parse_url


def test_a_server_url_is_kept_whole_without_options() -> None:
    url = "postgresql://me@host/db?sslmode=require"
    assert parse_url(url) == StoreUrl("postgresql", url, {}, is_file=False)
    assert parse_url(url).is_file is False


def test_a_bare_path_is_a_file_url_without_options() -> None:
    assert parse_url("data/flight.sqlite") == StoreUrl("sqlite", "data/flight.sqlite", {})
    assert parse_url("data/flight.sqlite").redacted == "sqlite:///data/flight.sqlite"
