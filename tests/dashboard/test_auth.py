"""Beyond loopback the dashboard needs a token; without it every request gets 401."""

from __future__ import annotations

import asyncio
from collections.abc import Iterator

import pytest
import websockets

from uavmesh.dashboard import Dashboard, ListenAddressError, parse_listen
from uavmesh.dashboard.address import ListenAddress, check_token, is_loopback
from uavmesh.ground.store import Store

from .test_api import get

TOKEN = "s3cret-token"


@pytest.fixture
def guarded(store: Store) -> Iterator[Dashboard]:
    with Dashboard(parse_listen("127.0.0.1:0"), store=store, token=TOKEN) as board:
        yield board


@pytest.mark.parametrize(("text", "host", "port"), [
    ("8080", "127.0.0.1", 8080), (":9000", "127.0.0.1", 9000),
    ("0.0.0.0:80", "0.0.0.0", 80), ("[::1]:8080", "::1", 8080),
])
def test_listen_addresses_parse(text: str, host: str, port: int) -> None:
    assert parse_listen(text) == ListenAddress(host, port)


@pytest.mark.parametrize("text", ["", "host:", "x:99999", "8080:", "abc"])
def test_bad_listen_addresses_are_refused(text: str) -> None:
    with pytest.raises(ListenAddressError):
        parse_listen(text)


def test_only_loopback_goes_without_a_token() -> None:
    assert is_loopback("localhost") and is_loopback("127.0.0.2") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5")
    assert not is_loopback("myhost")
    check_token(ListenAddress("127.0.0.1", 1), None)
    check_token(ListenAddress("0.0.0.0", 1), "t")
    with pytest.raises(ListenAddressError, match="token"):
        check_token(ListenAddress("0.0.0.0", 1), None)
    with pytest.raises(ListenAddressError, match="token"):
        Dashboard(ListenAddress("0.0.0.0", 0), db_url="sqlite:///nowhere.sqlite")


@pytest.mark.parametrize("path", ["", "api/fleet", "api/link-stats", "assets/app.js"])
def test_a_request_without_the_token_gets_401(guarded: Dashboard, path: str) -> None:
    assert get(guarded.url + path)[0] == 401
    assert get(guarded.url + path + "?token=wrong")[0] == 401
    assert get(guarded.url + path, {"X-Uavmesh-Token": "wrong"})[0] == 401


def test_the_token_opens_by_header_query_or_cookie(guarded: Dashboard) -> None:
    import urllib.request

    assert get(guarded.url + "api/fleet", {"Authorization": f"Bearer {TOKEN}"})[0] == 200
    assert get(guarded.url + "api/fleet", {"X-Uavmesh-Token": TOKEN})[0] == 200
    with urllib.request.urlopen(guarded.url + f"?token={TOKEN}", timeout=10) as response:
        cookie = response.headers["set-cookie"].split(";")[0]
    assert cookie == f"uavmesh_token={TOKEN}"
    assert get(guarded.url + "api/fleet", {"Cookie": cookie})[0] == 200


def test_the_websocket_needs_the_token_too(guarded: Dashboard) -> None:
    ws_url = guarded.url.replace("http", "ws") + "ws"

    async def connect(url: str) -> str:
        async with websockets.connect(url, open_timeout=10) as ws:
            return str(await asyncio.wait_for(ws.recv(), 10))

    with pytest.raises(websockets.exceptions.WebSocketException):
        asyncio.run(connect(ws_url))
    assert '"snapshot"' in asyncio.run(connect(ws_url + f"?token={TOKEN}"))
