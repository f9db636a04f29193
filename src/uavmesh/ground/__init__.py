"""Ground station: receiver, durable time-series store (SQLite, PostgreSQL), queries, live
feed, link statistics, capture and replay.

- :func:`open_store` (``sqlite:///PATH`` or ``postgresql://...``) -> a :class:`Store`:
  ``write``, ``query``, ``latest``, ``streams``, ``events``, ``feed`` (live rows). Backends
  are registered by URL scheme in :mod:`uavmesh.ground.store`.
- :class:`GroundStation`: a transport in, rows out, ``send()`` for downlink messages.
- :func:`replay_capture`: ingest a JSON Lines capture exactly as if live.
- :func:`link_stats`: drops, duplicates, bad frames and delays per UAV and topic.

Names are imported on first use, so ``uavmesh --help`` does not load the store machinery.
Test helpers (a throw-away PostgreSQL server) live in :mod:`uavmesh.ground.testing`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uavmesh._exports import lazy_exports

if TYPE_CHECKING:
    from uavmesh.ground.capture import CapturedFrame, CaptureReader, CaptureWriter
    from uavmesh.ground.errors import (
        ExportError,
        GroundConfigError,
        GroundError,
        StationError,
        StoreError,
        StoreMissingError,
        StoreUrlError,
    )
    from uavmesh.ground.export import export_csv, export_mcap
    from uavmesh.ground.feed import Feed, LiveRows, Subscription
    from uavmesh.ground.replay import ReplayResult, replay_capture
    from uavmesh.ground.schema import EventKind, LinkEvent, Row, Sample, StreamInfo
    from uavmesh.ground.station import GroundStation, StationStatus
    from uavmesh.ground.stats import LinkStats, link_stats, plot_delay_map
    from uavmesh.ground.store import DEFAULT_URL, Store, open_store

_WHERE = {
    "CapturedFrame": "capture", "CaptureReader": "capture", "CaptureWriter": "capture",
    "ExportError": "errors", "GroundConfigError": "errors", "GroundError": "errors",
    "StationError": "errors", "StoreError": "errors", "StoreMissingError": "errors",
    "StoreUrlError": "errors",
    "export_csv": "export", "export_mcap": "export",
    "Feed": "feed", "LiveRows": "feed", "Subscription": "feed",
    "ReplayResult": "replay", "replay_capture": "replay",
    "EventKind": "schema", "LinkEvent": "schema", "Row": "schema", "Sample": "schema",
    "StreamInfo": "schema",
    "GroundStation": "station", "StationStatus": "station",
    "LinkStats": "stats", "link_stats": "stats", "plot_delay_map": "stats",
    "DEFAULT_URL": "store", "Store": "store", "open_store": "store",
}

__all__ = [
    "DEFAULT_URL",
    "CaptureReader",
    "CaptureWriter",
    "CapturedFrame",
    "EventKind",
    "ExportError",
    "Feed",
    "GroundConfigError",
    "GroundError",
    "GroundStation",
    "LinkEvent",
    "LinkStats",
    "LiveRows",
    "ReplayResult",
    "Row",
    "Sample",
    "StationError",
    "StationStatus",
    "Store",
    "StoreError",
    "StoreMissingError",
    "StoreUrlError",
    "StreamInfo",
    "Subscription",
    "export_csv",
    "export_mcap",
    "link_stats",
    "open_store",
    "plot_delay_map",
    "replay_capture",
]


__getattr__, __dir__ = lazy_exports(globals(), _WHERE)
