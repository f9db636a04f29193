"""The server thread: a taken port is an error, closing stops it even with a client open."""

from __future__ import annotations

import asyncio
import time

import pytest
import websockets

from uavmesh.dashboard import Dashboard, DashboardError, ListenAddress
from uavmesh.ground.store import Store


def test_a_taken_port_is_a_dashboard_error(dashboard: Dashboard, store: Store) -> None:
    taken = ListenAddress("127.0.0.1", dashboard.server.port)
    with pytest.raises(DashboardError, match="could not listen"):
        Dashboard(taken, store=store).start()


def test_close_stops_the_server_with_a_websocket_client_open(store: Store) -> None:
    board = Dashboard(ListenAddress("127.0.0.1", 0), store=store).start()
    url = board.url.replace("http", "ws") + "ws"

    async def hold_open_while_closing() -> float:
        async with websockets.connect(url, open_timeout=10) as ws:
            await ws.recv()  # the snapshot
            started = time.monotonic()
            await asyncio.to_thread(board.close)
            return time.monotonic() - started

    assert asyncio.run(hold_open_while_closing()) < 5.0
    assert board.server._thread is None
