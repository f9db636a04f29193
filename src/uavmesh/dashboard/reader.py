"""The dashboard's own read connection to the store: link statistics, series, streams.

It opens the store by URL on first use (a mission creates its store after the dashboard
starts), so its reads never queue behind the station's writes on the writer's connection.
"""

from __future__ import annotations

import contextlib
import threading
import time
from typing import Any

from uavmesh.dashboard.state import numeric_fields
from uavmesh.ground.errors import StoreError, StoreMissingError
from uavmesh.ground.output import json_safe
from uavmesh.ground.stats import link_stats
from uavmesh.ground.store import Store, open_store, store_file

LINK_STATS_CACHE_S = 5.0
MAX_SERIES_POINTS = 20_000


def _own_connection(store: Store | None) -> bool:
    """Whether to read through a connection of our own: for a store file, yes; a server
    store's URL lacks its password, and an in-memory store has no second connection."""
    if store is None:
        return True
    path = store_file(store.url)
    return path is not None and str(path) != ":memory:"


class StoreReader:
    """Reads for the dashboard's API, from ``url``, or from ``store`` (a store file through a
    second connection; else through ``store`` itself, which it does not close)."""

    def __init__(self, url: str | None = None, *, store: Store | None = None) -> None:
        self._owned = _own_connection(store)
        self.url = store.url if store is not None and self._owned else url
        self._store = None if self._owned else store
        self._lock = threading.Lock()
        self._stats: tuple[float, list[dict[str, Any]]] | None = None

    def store(self) -> Store | None:
        """The store, or None while it does not exist yet."""
        with self._lock:
            if self._store is None:
                try:
                    self._store = open_store(self.url, create=False)
                except StoreMissingError:
                    return None
            else:
                self._store.refresh()
            return self._store

    def link_stats(self) -> list[dict[str, Any]]:
        """The lines of ``uavmesh link-stats --json`` (cached for a few seconds: it reads
        every row)."""
        now = time.monotonic()
        cached = self._stats
        if cached is not None and now - cached[0] < LINK_STATS_CACHE_S:
            return cached[1]
        store = self.store()
        lines = [] if store is None else [json_safe(s.as_dict()) for s in link_stats(store)]
        self._stats = (now, lines)
        return lines

    def streams(self) -> list[dict[str, Any]]:
        """Every stream with its numeric fields (from its newest row)."""
        store = self.store()
        if store is None:
            return []
        latest = {(r.uav, r.topic): r for r in store.latest()}
        return [{"uav": s.uav, "topic": s.topic, "type": s.type,
                 "fields": sorted(numeric_fields(latest[(s.uav, s.topic)]))
                 if (s.uav, s.topic) in latest else []}
                for s in store.streams()]

    def series(self, uav: str, topic: str, field: str,
               since: float | None = None) -> dict[str, Any]:
        """``t`` and ``values`` of one field, as ``uavmesh query`` reads the rows."""
        store = self.store()
        rows = [] if store is None else store.query(uav=uav, topic=topic, since=since)
        rows = rows[-MAX_SERIES_POINTS:]
        points = [(r.t, numeric_fields(r).get(field)) for r in rows]
        return {"uav": uav, "topic": topic, "field": field,
                "t": [t for t, v in points if v is not None],
                "values": [v for _t, v in points if v is not None]}

    def close(self) -> None:
        with self._lock:
            if self._owned and self._store is not None:
                with contextlib.suppress(StoreError):  # closing: nothing left to lose
                    self._store.close()
                self._store = None
