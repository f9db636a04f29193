"""Foxglove live: a Foxglove WebSocket server (``foxglove-sdk``) fed like the dashboard.

Channels: ``/<uav>/<topic>`` (JSON, one per stream, the numeric fields with ``t``, ``delay``
and ``seq``), ``/plans`` (JSON), ``/progress`` (JSON) and ``/belief`` (a
``foxglove.CompressedImage``, PNG). Messages are logged at their sample's time.
Foxglove's protocol has no authentication, so the bridge listens on loopback only (reach it
from elsewhere through an SSH tunnel).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from uavmesh.dashboard.address import ListenAddress
from uavmesh.dashboard.errors import DashboardError, ListenAddressError
from uavmesh.dashboard.image import map_png
from uavmesh.dashboard.state import MapGrid, Point, numeric_fields
from uavmesh.ground.schema import Row
from uavmesh.timescale import gps_to_unix

log = logging.getLogger(__name__)

SERVER_NAME = "uavmesh"
PLANS_TOPIC = "/plans"
PROGRESS_TOPIC = "/progress"
BELIEF_TOPIC = "/belief"
MAP_FRAME = "map"


def _nanoseconds(gps: float) -> int:
    return int(gps_to_unix(gps) * 1e9)


def _schema(fields: Sequence[str]) -> dict[str, Any]:
    properties = {name: {"type": "number"} for name in ("t", "delay", "seq", *fields)}
    return {"type": "object", "properties": properties}


class FoxgloveBridge:
    """A :class:`~uavmesh.dashboard.state.LiveSink` that serves Foxglove on ``address``."""

    def __init__(self, address: ListenAddress) -> None:
        if not address.loopback:
            raise ListenAddressError(
                f"--foxglove {address}: the Foxglove protocol has no authentication;"
                " listen on loopback and tunnel it (ssh -L)")
        import foxglove

        self._foxglove = foxglove
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(name=SERVER_NAME, host=address.host,
                                                 port=address.port, context=self._context)
        except Exception as exc:  # the SDK raises its own RuntimeError-like errors
            raise DashboardError(f"--foxglove {address}: cannot listen: {exc}") from exc
        self.address = address
        self.port = int(self._server.port)
        self._lock = threading.Lock()
        self._streams: dict[tuple[str, str], Any] = {}
        self._plans = foxglove.Channel(PLANS_TOPIC, schema=None, context=self._context)
        self._progress = foxglove.Channel(PROGRESS_TOPIC, schema=None, context=self._context)
        from foxglove.channels import CompressedImageChannel

        self._belief = CompressedImageChannel(BELIEF_TOPIC, context=self._context)
        self._last_t = 0.0
        log.info("Foxglove server on ws://%s:%d", address.host, self.port)

    def _channel(self, row: Row, fields: Mapping[str, float]) -> Any:
        key = (row.uav, row.topic)
        channel = self._streams.get(key)
        if channel is None:
            channel = self._foxglove.Channel(
                f"/{row.uav}/{row.topic}", schema=_schema(sorted(fields)),
                context=self._context, metadata={"type": row.type})
            self._streams[key] = channel
        return channel

    def on_row(self, row: Row) -> None:
        fields = numeric_fields(row)
        with self._lock:
            self._last_t = max(self._last_t, row.t)
            channel = self._channel(row, fields)
        channel.log({"t": row.t, "delay": row.delay, "seq": row.seq, **fields},
                    log_time=_nanoseconds(row.t))

    def set_clock(self, now: Callable[[], float]) -> None:
        """Messages carry their sample's time; no clock needed."""

    def set_map(self, grid: MapGrid) -> None:
        """Nothing to send: Foxglove draws the belief image as it is."""

    def set_belief(self, confidence: Any) -> None:
        from foxglove.messages import CompressedImage

        self._belief.log(CompressedImage(frame_id=MAP_FRAME, data=map_png(confidence),
                                         format="png"), log_time=self._now())

    def set_plan(self, uav: str, round_id: int, path: Sequence[Point]) -> None:
        self._plans.log({"uav": uav, "round": round_id,
                         "path": [{"x": float(x), "y": float(y)} for x, y in path]},
                        log_time=self._now())

    def annotate(self, uav: str, *, plan_round: int | None = None,
                 status: str | None = None) -> None:
        """The fleet's status lives in the dashboard; Foxglove shows the streams."""

    def set_progress(self, progress: Mapping[str, float | None]) -> None:
        self._progress.log(dict(progress), log_time=self._now())

    def set_plume(self, plume: Mapping[str, Any] | None) -> None:
        if plume is not None:
            self._progress.log({"plume": dict(plume)}, log_time=self._now())

    def _now(self) -> int | None:
        with self._lock:
            return _nanoseconds(self._last_t) if self._last_t else None

    def close(self) -> None:
        self._server.stop()

    def __enter__(self) -> FoxgloveBridge:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
