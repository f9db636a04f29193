"""Live views of the ground station: the web dashboard and the Foxglove bridge.

- :class:`LiveState` / :class:`LiveSink`: what the ground station and the mission push
  (rows from the store's feed, the map, the belief, plans, progress); :class:`Fanout`
  pushes into several sinks.
- :class:`Dashboard`: the ASGI app (Starlette) on uvicorn in a background thread: the page,
  ``/api/*`` and the ``/ws`` live feed; loopback, or any address with a token.
- :class:`FoxgloveBridge`: a Foxglove WebSocket server (``foxglove-sdk``) publishing the
  samples per aircraft and topic, the plans and the belief map as an image.

Sits above ground: it reads the store and the feed, never the mission.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uavmesh._exports import lazy_exports

if TYPE_CHECKING:
    from uavmesh.dashboard.address import ListenAddress, parse_listen
    from uavmesh.dashboard.errors import DashboardError, ListenAddressError
    from uavmesh.dashboard.foxglove import FoxgloveBridge
    from uavmesh.dashboard.server import Dashboard
    from uavmesh.dashboard.state import Fanout, LiveSink, LiveState, MapGrid

_WHERE = {
    "ListenAddress": "address", "parse_listen": "address",
    "DashboardError": "errors", "ListenAddressError": "errors",
    "FoxgloveBridge": "foxglove",
    "Dashboard": "server",
    "Fanout": "state", "LiveSink": "state", "LiveState": "state", "MapGrid": "state",
}

__all__ = [
    "Dashboard",
    "DashboardError",
    "Fanout",
    "FoxgloveBridge",
    "ListenAddress",
    "ListenAddressError",
    "LiveSink",
    "LiveState",
    "MapGrid",
    "parse_listen",
]

__getattr__, __dir__ = lazy_exports(globals(), _WHERE)
