"""What the live views show, pushed in by the ground station and the mission.

:class:`LiveSink` is the interface the producers push into: every committed row
(:meth:`~LiveSink.on_row`, a feed callback), the map's frame, the belief map, each aircraft's
current plan, fleet annotations and the mission's progress. :class:`LiveState` (the web
dashboard's model) and :class:`~uavmesh.dashboard.foxglove.FoxgloveBridge` implement it;
:class:`Fanout` pushes into several.

:class:`LiveState` is thread-safe and cheap on the producer's side: it stores, bumps a
version and signals its listeners, which hand the work to their own threads.
"""

from __future__ import annotations

import base64
import itertools
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from uavmesh.dashboard.fleet import FleetTable
from uavmesh.dashboard.image import map_png
from uavmesh.ground.schema import Row
from uavmesh.timescale import unix_to_gps

NAVSATFIX = "sensor_msgs/msg/NavSatFix"
GAS_FIELD = "ppm"
RECENT_SAMPLES = 4000
TRACK_POINTS = 2000
GAS_POINTS = 3000
EARTH_RADIUS_M = 6_371_000.0
DEFAULT_CELL_M = 10.0

Point = tuple[float, float]
ToCells = Callable[[float, float], Point]


@dataclass(frozen=True)
class MapGrid:
    """The map: ``width`` x ``height`` cells of ``cell_m`` metres, cell (0, 0) south-west;
    ``to_cells(lat, lon)`` places a fix on it; ``geofence`` a polygon in cells."""

    width: int
    height: int
    cell_m: float = DEFAULT_CELL_M
    to_cells: ToCells | None = None
    geofence: tuple[Point, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        fence = self.geofence or ((0.0, 0.0), (self.width, 0.0),
                                  (self.width, self.height), (0.0, self.height))
        return {"width": self.width, "height": self.height, "cell_m": self.cell_m,
                "geofence": [list(p) for p in fence]}


class LiveSink(Protocol):
    """What the ground station and the mission push into (each call is quick)."""

    def on_row(self, row: Row) -> None: ...

    def set_clock(self, now: Callable[[], float]) -> None: ...

    def set_map(self, grid: MapGrid) -> None: ...

    def set_belief(self, confidence: Any) -> None: ...

    def set_plan(self, uav: str, round_id: int, path: Sequence[Point]) -> None: ...

    def annotate(self, uav: str, *, plan_round: int | None = None,
                 status: str | None = None) -> None: ...

    def set_progress(self, progress: Mapping[str, float | None]) -> None: ...

    def set_plume(self, plume: Mapping[str, Any] | None) -> None: ...


class Fanout:
    """Push into every sink of ``sinks``."""

    def __init__(self, sinks: Sequence[LiveSink]) -> None:
        self.sinks = list(sinks)

    def on_row(self, row: Row) -> None:
        for sink in self.sinks:
            sink.on_row(row)

    def set_clock(self, now: Callable[[], float]) -> None:
        for sink in self.sinks:
            sink.set_clock(now)

    def set_map(self, grid: MapGrid) -> None:
        for sink in self.sinks:
            sink.set_map(grid)

    def set_belief(self, confidence: Any) -> None:
        for sink in self.sinks:
            sink.set_belief(confidence)

    def set_plan(self, uav: str, round_id: int, path: Sequence[Point]) -> None:
        for sink in self.sinks:
            sink.set_plan(uav, round_id, path)

    def annotate(self, uav: str, *, plan_round: int | None = None,
                 status: str | None = None) -> None:
        for sink in self.sinks:
            sink.annotate(uav, plan_round=plan_round, status=status)

    def set_progress(self, progress: Mapping[str, float | None]) -> None:
        for sink in self.sinks:
            sink.set_progress(progress)

    def set_plume(self, plume: Mapping[str, Any] | None) -> None:
        for sink in self.sinks:
            sink.set_plume(plume)


def numeric_fields(row: Row) -> dict[str, float]:
    """The row's finite numeric fields (what the plots can draw)."""
    out: dict[str, float] = {}
    for name, value in row.fields.items():
        if isinstance(value, bool):
            out[name] = float(value)
        elif isinstance(value, int | float) and math.isfinite(value):
            out[name] = value
    return out


class _LocalProjection:
    """Without a configured map: metres east/north of the first fix, in cells."""

    def __init__(self, cell_m: float) -> None:
        self.cell_m = cell_m
        self.origin: Point | None = None

    def __call__(self, lat: float, lon: float) -> Point:
        if self.origin is None:
            self.origin = (lat, lon)
        lat0, lon0 = self.origin
        east = math.radians(lon - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
        north = math.radians(lat - lat0) * EARTH_RADIUS_M
        return east / self.cell_m, north / self.cell_m


def _gps_now() -> float:
    return unix_to_gps(time.time())


class LiveState:
    """The dashboard's model (see the module docstring); ``now()`` is GPS time."""

    def __init__(self, *, now: Callable[[], float] = _gps_now) -> None:
        self.now = now
        self._lock = threading.Lock()
        self._listeners: list[Callable[[], None]] = []
        self._fleet = FleetTable()
        self._ids = itertools.count(1)
        self._samples: deque[tuple[int, dict[str, Any]]] = deque(maxlen=RECENT_SAMPLES)
        self._grid: MapGrid | None = None
        self._to_cells: ToCells = _LocalProjection(DEFAULT_CELL_M)
        self._tracks: dict[str, deque[Point]] = {}
        self._headings: dict[str, float] = {}
        self._gas: deque[tuple[float, float, float]] = deque(maxlen=GAS_POINTS)
        self._belief: str | None = None
        self._plans: dict[str, dict[str, Any]] = {}
        self._progress: dict[str, float | None] = {}
        self._plume: dict[str, Any] | None = None
        self.versions = {"map": 0, "belief": 0, "plans": 0, "progress": 0}

    # -- listeners ---------------------------------------------------------------------------
    def add_listener(self, callback: Callable[[], None]) -> None:
        """``callback()`` after every change, on the producer's thread: keep it quick."""
        self._listeners.append(callback)

    def remove_listener(self, callback: Callable[[], None]) -> None:
        self._listeners.remove(callback)

    def _changed(self) -> None:
        for callback in list(self._listeners):
            callback()

    # -- the sink ----------------------------------------------------------------------------
    def on_row(self, row: Row) -> None:
        fields = numeric_fields(row)
        sample = {"uav": row.uav, "topic": row.topic, "t": row.t, "t_rx": row.t_rx,
                  "delay": row.delay, "seq": row.seq, "fields": fields}
        with self._lock:
            self._fleet.add(row)
            self._samples.append((next(self._ids), sample))
            if row.type == NAVSATFIX:
                self._add_fix(row.uav, fields.get("latitude"), fields.get("longitude"))
            if GAS_FIELD in fields:
                self._add_gas(row.uav, fields[GAS_FIELD])
        self._changed()

    def _add_fix(self, uav: str, lat: float | None, lon: float | None) -> None:
        if lat is None or lon is None:
            return
        x, y = self._to_cells(lat, lon)
        track = self._tracks.setdefault(uav, deque(maxlen=TRACK_POINTS))
        if track:
            px, py = track[-1]
            if math.hypot(x - px, y - py) > 1e-6:
                self._headings[uav] = math.atan2(y - py, x - px)
        track.append((x, y))

    def _add_gas(self, uav: str, ppm: float) -> None:
        track = self._tracks.get(uav)
        if track:
            x, y = track[-1]
            self._gas.append((x, y, ppm))

    def set_clock(self, now: Callable[[], float]) -> None:
        """Where "last seen" counts from (a mission's clock runs faster than the wall's)."""
        self.now = now

    def set_map(self, grid: MapGrid) -> None:
        with self._lock:
            self._grid = grid
            if grid.to_cells is not None:
                self._to_cells = grid.to_cells
            self.versions["map"] += 1
        self._changed()

    def set_belief(self, confidence: Any) -> None:
        encoded = base64.b64encode(map_png(confidence)).decode("ascii")
        with self._lock:
            self._belief = encoded
            self.versions["belief"] += 1
        self._changed()

    def set_plan(self, uav: str, round_id: int, path: Sequence[Point]) -> None:
        with self._lock:
            self._plans[uav] = {"round": round_id, "path": [[float(x), float(y)] for x, y in path]}
            self._fleet.annotate(uav, plan_round=round_id)
            self.versions["plans"] += 1
        self._changed()

    def annotate(self, uav: str, *, plan_round: int | None = None,
                 status: str | None = None) -> None:
        with self._lock:
            self._fleet.annotate(uav, plan_round=plan_round, status=status)
        self._changed()

    def set_progress(self, progress: Mapping[str, float | None]) -> None:
        with self._lock:
            self._progress = {k: _finite(v) for k, v in progress.items()}
            self.versions["progress"] += 1
        self._changed()

    def set_plume(self, plume: Mapping[str, Any] | None) -> None:
        with self._lock:
            self._plume = None if plume is None else dict(plume)
            self.versions["map"] += 1
        self._changed()

    # -- reading -----------------------------------------------------------------------------
    def fleet(self) -> list[dict[str, Any]]:
        with self._lock:
            lines = self._fleet.lines(self.now())
            for line in lines:
                track = self._tracks.get(line["uav"])
                line["x"], line["y"] = track[-1] if track else (None, None)
                line["heading"] = self._headings.get(line["uav"])
        return lines

    def samples_since(self, cursor: int) -> tuple[int, list[dict[str, Any]]]:
        """The samples after ``cursor`` still held, and the new cursor."""
        with self._lock:
            if not self._samples:
                return cursor, []
            last = self._samples[-1][0]
            count = min(max(last - cursor, 0), len(self._samples))  # the ids run 1, 2, 3...
            new = [s for _i, s in itertools.islice(reversed(self._samples), count)]
        new.reverse()
        return max(last, cursor), new

    def cursor(self) -> int:
        with self._lock:
            return self._samples[-1][0] if self._samples else 0

    def map_view(self) -> dict[str, Any]:
        """Map, tracks, gas and plume (what changes with the fixes and the map)."""
        with self._lock:
            return {
                "grid": None if self._grid is None else self._grid.as_dict(),
                "tracks": {u: [list(p) for p in t] for u, t in self._tracks.items()},
                "gas": [list(g) for g in self._gas], "plume": self._plume,
            }

    def parts(self, names: Sequence[str]) -> dict[str, Any]:
        """The versioned parts ``names`` (``belief``, ``plans``, ``progress``) as JSON-ready."""
        with self._lock:
            everything = {"belief": None if self._belief is None else {"png": self._belief},
                          "plans": dict(self._plans), "progress": dict(self._progress)}
            return {name: everything[name] for name in names if name in everything}

    def snapshot_versions(self) -> dict[str, int]:
        with self._lock:
            return dict(self.versions)


def _finite(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)
