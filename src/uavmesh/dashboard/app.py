"""The dashboard's ASGI app (Starlette): the page, its JSON API and the live WebSocket.

- ``GET /``: the page (``assets/``, served from the installed package: no CDN);
- ``GET /api/state``: everything the page draws, at once (it then follows ``/ws``);
- ``GET /api/fleet``, ``/api/link-stats`` (the lines of ``uavmesh link-stats --json``),
  ``/api/streams``, ``/api/series?uav=&topic=&field=&since=`` (one field of the rows
  ``uavmesh query`` reads);
- ``/ws``: new samples, the fleet table and whatever changed of the belief, plans, map and
  progress, at most :data:`MIN_UPDATE_INTERVAL_S` apart per client.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from importlib import resources
from typing import Any

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.types import ASGIApp
from starlette.websockets import WebSocket, WebSocketDisconnect

from uavmesh.dashboard.auth import TokenMiddleware
from uavmesh.dashboard.reader import StoreReader
from uavmesh.dashboard.state import LiveState

log = logging.getLogger(__name__)

MIN_UPDATE_INTERVAL_S = 0.2
"""At most five WebSocket updates a second per client."""
VERSIONED = ("belief", "plans", "progress")


class _Hub:
    """Wakes every WebSocket client (on the server's loop) when the live state changes."""

    def __init__(self, state: LiveState) -> None:
        self.state = state
        self.loop: asyncio.AbstractEventLoop | None = None
        self.clients: set[asyncio.Event] = set()
        self._pending = threading.Event()
        state.add_listener(self._on_change)

    def _on_change(self) -> None:
        loop = self.loop
        if loop is None or self._pending.is_set():
            return  # the clients are woken already and have not read yet: coalesce
        self._pending.set()
        with contextlib.suppress(RuntimeError):  # the loop closed meanwhile
            loop.call_soon_threadsafe(self._wake)

    def _wake(self) -> None:
        for event in self.clients:
            event.set()

    def rearm(self) -> None:
        """A client is about to read the state: the next change wakes the clients again
        (so the producer's threads cross into the loop at most once per update)."""
        self._pending.clear()

    def close(self) -> None:
        with contextlib.suppress(ValueError):
            self.state.remove_listener(self._on_change)


def _snapshot(state: LiveState) -> dict[str, Any]:
    return {"type": "snapshot", "fleet": state.fleet(), "map": state.map_view(),
            **state.parts(VERSIONED), "cursor": state.cursor(),
            "versions": state.snapshot_versions()}


async def _follow(ws: WebSocket, hub: _Hub) -> None:
    state = hub.state
    snapshot = await asyncio.to_thread(_snapshot, state)
    cursor, versions = snapshot.pop("cursor"), snapshot.pop("versions")
    await ws.send_json(snapshot)
    event = asyncio.Event()
    hub.clients.add(event)
    hub.rearm()
    try:
        last = 0.0
        while True:
            await event.wait()
            wait = last + MIN_UPDATE_INTERVAL_S - time.monotonic()
            if wait > 0:
                await asyncio.sleep(wait)
            event.clear()
            hub.rearm()
            cursor, samples = state.samples_since(cursor)
            now_versions = state.snapshot_versions()
            changed = [k for k, v in now_versions.items() if versions.get(k) != v]
            versions = now_versions
            update: dict[str, Any] = {"type": "update", "samples": samples,
                                      "fleet": state.fleet(), **state.parts(changed)}
            if "map" in changed:
                update["map"] = state.map_view()
            await ws.send_json(update)
            last = time.monotonic()
    finally:
        hub.clients.discard(event)


async def _websocket(ws: WebSocket) -> None:
    hub: _Hub = ws.app.state.hub
    hub.loop = asyncio.get_running_loop()
    await ws.accept()
    sender = asyncio.create_task(_follow(ws, hub))
    try:
        while True:  # the page sends nothing; this notices it going away
            message = await ws.receive()
            if message["type"] == "websocket.disconnect":
                break
    except WebSocketDisconnect:
        pass
    finally:
        sender.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await sender


def _reader(request: Request) -> StoreReader:
    reader: StoreReader = request.app.state.reader
    return reader


async def _index(_request: Request) -> Response:
    page = resources.files("uavmesh.dashboard").joinpath("assets/index.html").read_text("utf-8")
    return HTMLResponse(page, headers={"cache-control": "no-store"})


async def _state(request: Request) -> Response:
    state: LiveState = request.app.state.live
    snapshot = await asyncio.to_thread(_snapshot, state)
    return JSONResponse(snapshot)


async def _fleet(request: Request) -> Response:
    state: LiveState = request.app.state.live
    return JSONResponse(state.fleet())


async def _link_stats(request: Request) -> Response:
    return JSONResponse(await asyncio.to_thread(_reader(request).link_stats))


async def _streams(request: Request) -> Response:
    return JSONResponse(await asyncio.to_thread(_reader(request).streams))


async def _series(request: Request) -> Response:
    q = request.query_params
    missing = [k for k in ("uav", "topic", "field") if not q.get(k)]
    if missing:
        return JSONResponse({"error": f"missing query parameter(s): {', '.join(missing)}"},
                            status_code=400)
    since = None
    if q.get("since"):
        try:
            since = float(q["since"])
        except ValueError:
            return JSONResponse({"error": f"since: not a number: {q['since']!r}"},
                                status_code=400)
    series = await asyncio.to_thread(_reader(request).series, q["uav"], q["topic"], q["field"],
                                     since)
    return JSONResponse(series)


def create_app(state: LiveState, reader: StoreReader) -> Starlette:
    """The dashboard app on ``state`` (live) and ``reader`` (the store); wrap it in
    :func:`protect` to require a token."""
    app = Starlette(routes=[
        Route("/", _index),
        Route("/api/state", _state),
        Route("/api/fleet", _fleet),
        Route("/api/link-stats", _link_stats),
        Route("/api/streams", _streams),
        Route("/api/series", _series),
        WebSocketRoute("/ws", _websocket),
        Mount("/assets", StaticFiles(packages=[("uavmesh.dashboard", "assets")])),
    ])
    app.state.live = state
    app.state.reader = reader
    app.state.hub = _Hub(state)
    return app


def protect(app: ASGIApp, token: str | None) -> ASGIApp:
    """``app`` behind the token check (unchanged without a token)."""
    return TokenMiddleware(app, token) if token else app


def close_app(app: Starlette) -> None:
    """Stop following the live state (the server has stopped)."""
    app.state.hub.close()
