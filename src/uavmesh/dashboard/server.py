"""The dashboard's web server: uvicorn on its own thread with its own event loop.

The station's and the mission's threads never wait for it; it reads the live state and its
own store connection. :class:`Dashboard` is what the CLI starts: state + reader + server.
"""

from __future__ import annotations

import asyncio
import logging
import os
import threading
import time
from pathlib import Path
from typing import Any

import uvicorn

from uavmesh.dashboard.address import ListenAddress, check_token
from uavmesh.dashboard.app import close_app, create_app, protect
from uavmesh.dashboard.errors import DashboardError
from uavmesh.dashboard.reader import StoreReader
from uavmesh.dashboard.state import LiveState

log = logging.getLogger(__name__)

START_TIMEOUT_S = 10.0
GRACEFUL_S = 2
"""Seconds open connections (a browser's WebSocket) get to close when the server stops."""


class WebServer:
    """Serve ``app`` on ``address`` from a background thread (:meth:`start`, :meth:`close`)."""

    def __init__(self, app: Any, address: ListenAddress) -> None:
        self.address = address
        config = uvicorn.Config(app, host=address.host, port=address.port, log_level="warning",
                                lifespan="off", access_log=False, ws="websockets-sansio",
                                timeout_graceful_shutdown=GRACEFUL_S)
        self._server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None
        self.port = address.port
        self.failed = False

    def start(self) -> WebServer:
        self._thread = threading.Thread(target=self._run, name="dashboard-http", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + START_TIMEOUT_S
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise DashboardError(f"the dashboard could not listen on {self.address}")
            time.sleep(0.01)
        sockets = [s for server in self._server.servers for s in server.sockets]
        if sockets:
            self.port = int(sockets[0].getsockname()[1])
        return self

    def _run(self) -> None:
        try:
            asyncio.run(self._server.serve())
        except SystemExit:  # uvicorn's answer to a port it cannot bind (it logged why)
            self.failed = True

    def thread_cpu_s(self) -> float | None:
        """CPU seconds the server's thread has used (Linux ``/proc``; None elsewhere)."""
        thread = self._thread
        if thread is None or thread.native_id is None:
            return None
        try:
            fields = Path(f"/proc/self/task/{thread.native_id}/stat").read_text().split()
        except OSError:
            return None
        after_name = fields[fields.index(next(f for f in fields if f.endswith(")"))) + 1:]
        return (int(after_name[11]) + int(after_name[12])) / os.sysconf("SC_CLK_TCK")

    def close(self, timeout: float = 5.0) -> None:
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                log.warning("the dashboard server did not stop within %.1f s", timeout)
            self._thread = None


class Dashboard:
    """The live web dashboard on ``address`` over the store at ``db_url`` (or ``store``).

    Push into :attr:`state` (a :class:`~uavmesh.dashboard.state.LiveSink`); a
    non-loopback ``address`` needs ``token``.
    """

    def __init__(self, address: ListenAddress, *, db_url: str | None = None,
                 store: Any = None, token: str | None = None,
                 state: LiveState | None = None) -> None:
        check_token(address, token)
        self.state = state if state is not None else LiveState()
        self.reader = StoreReader(db_url, store=store)
        self._app = create_app(self.state, self.reader)
        self.server = WebServer(protect(self._app, token), address)

    @property
    def url(self) -> str:
        host = self.server.address.host
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{self.server.port}/"

    def start(self) -> Dashboard:
        self.server.start()
        log.info("dashboard on %s", self.url)
        return self

    def close(self) -> None:
        self.server.close()
        close_app(self._app)
        self.reader.close()

    def __enter__(self) -> Dashboard:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.close()
