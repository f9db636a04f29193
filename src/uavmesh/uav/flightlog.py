"""The local flight log: every bus message, full, in MCAP files (ROS 2 CDR, definitions embedded).

Files are ``<dir>/<hostname>/<UTC start>.mcap`` (``20240501T120000Z.mcap``), rotated by size
and never overwritten. Messages are stamped with the node's system time (the log does not
depend on a GPS fix); the PPS time references are on the bus, so they are logged too and GPS
time can be recovered later. ``rosbags`` (``AnyReader``, ``rosbag2.Reader``) and Foxglove read
the files. Writing runs on its own thread behind a bounded queue: a slow disk never blocks a
sensor (messages that do not fit are counted in ``dropped``).
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer
from rosbags.typesys.store import Typestore

from uavmesh import __version__
from uavmesh.clock import Clock, SystemClock
from uavmesh.uav.bus import Bus, BusMessage, Subscription
from uavmesh.uav.errors import FlightLogError
from uavmesh.uav.messages import header_stamp
from uavmesh.uav.names import ros_topic

log = logging.getLogger(__name__)

PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
QOS_PROFILE = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n"
    "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  liveliness: 1\n"
    "  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  avoid_ros_namespace_conventions: false\n"
)
_STOP = object()


def utc_name(system_time: float) -> str:
    """``20240501T120000Z``: a file name that sorts by time and suits any file system."""
    return datetime.fromtimestamp(system_time, UTC).strftime("%Y%m%dT%H%M%SZ")


def _ns(seconds: float) -> int:
    return max(0, round(seconds * 1e9))


@dataclass
class _OpenFile:
    path: Path
    handle: IO[bytes]
    writer: Writer
    schemas: dict[str, int]
    channels: dict[tuple[str, str], int]
    messages: int = 0


def open_exclusive(directory: Path, stem: str, suffix: str = ".mcap") -> tuple[Path, IO[bytes]]:
    """Create ``<stem><suffix>`` (or ``<stem>-N<suffix>``) in ``directory``, never overwriting."""
    directory.mkdir(parents=True, exist_ok=True)
    for attempt in range(10000):
        name = f"{stem}{suffix}" if attempt == 0 else f"{stem}-{attempt}{suffix}"
        path = directory / name
        try:
            return path, path.open("xb")
        except FileExistsError:
            continue
        except OSError as exc:
            raise FlightLogError(f"cannot create flight log {path}: {exc}") from exc
    raise FlightLogError(f"cannot find a free flight log name for {stem} in {directory}")


class FlightLog:
    """Writes every message it is given to size-rotated MCAP files in ``directory``."""

    def __init__(
        self,
        directory: Path,
        typestore: Typestore,
        *,
        hostname: str = "",
        clock: Clock | None = None,
        rotate_bytes: int = 256 * 1024 * 1024,
        queue_size: int = 10000,
        metadata: dict[str, str] | None = None,
    ) -> None:
        self.directory = Path(directory)
        self.typestore = typestore
        self.hostname = hostname
        self.clock = clock or SystemClock()
        self.rotate_bytes = max(4096, rotate_bytes)
        self.metadata = dict(metadata or {})
        self.files: list[Path] = []
        self.written = 0
        self.dropped = 0
        self.errors = 0
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=queue_size)
        self._current: _OpenFile | None = None
        self._thread: threading.Thread | None = None
        self._subscription: Subscription | None = None
        self._definitions: dict[str, str] = {}
        self._closed = False

    # -- lifecycle ---------------------------------------------------------------------------

    def start(self) -> None:
        """Open the first file and start the writer thread."""
        if self._thread is not None:
            return
        self._current = self._open()
        self._thread = threading.Thread(target=self._run, name="flightlog", daemon=True)
        self._thread.start()

    def attach(self, bus: Bus) -> None:
        """Log every message on ``bus``."""
        self._subscription = bus.subscribe(None, self.enqueue)

    def close(self, timeout: float = 10.0) -> None:
        """Write what is queued, finish the current file."""
        if self._closed:
            return
        self._closed = True
        if self._subscription is not None:
            self._subscription.close()
        if self._thread is None:
            return
        deadline = time.monotonic() + timeout
        while True:
            try:
                self._queue.put(_STOP, timeout=0.1)
                break
            except queue.Full:
                if time.monotonic() > deadline:
                    log.error(
                        "flight log: writer is stuck; abandoning %d messages", self._queue.qsize()
                    )
                    return
        self._thread.join(timeout)
        self._thread = None

    # -- producer side -----------------------------------------------------------------------

    def enqueue(self, message: BusMessage) -> None:
        """Queue ``message`` for writing (never blocks; counts drops when the queue is full)."""
        if self._closed:
            return
        try:
            self._queue.put_nowait(message)
        except queue.Full:
            self.dropped += 1
            if self.dropped == 1 or self.dropped % 1000 == 0:
                log.warning("flight log: queue full, %d messages dropped", self.dropped)

    # -- writer thread -----------------------------------------------------------------------

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                break
            try:
                self._write(item)
            except Exception:
                self.errors += 1
                log.exception("flight log: cannot write a %s message", getattr(item, "topic", "?"))
        self._finish()

    def _open(self) -> _OpenFile:
        path, handle = open_exclusive(self.directory, utc_name(self.clock.now()))
        chunk_size = min(1024 * 1024, max(1024, self.rotate_bytes // 8))
        writer = Writer(handle, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        writer.start(profile=PROFILE, library=f"uavmesh/{__version__}")
        info = {
            "hostname": self.hostname,
            "start_system_time": repr(self.clock.now()),
            "clock": repr(self.clock),
            "part": str(len(self.files)),
            **self.metadata,
        }
        writer.add_metadata("uavmesh", info)
        self.files.append(path)
        log.info("flight log: writing %s", path)
        return _OpenFile(path, handle, writer, {}, {})

    def _definition(self, type_name: str) -> str:
        if type_name not in self._definitions:
            definition = self.typestore.generate_msgdef(type_name, ros_version=2)[0]
            self._definitions[type_name] = definition
        return self._definitions[type_name]

    def _channel(self, current: _OpenFile, topic: str, type_name: str) -> int:
        key = (topic, type_name)
        if key not in current.channels:
            if type_name not in current.schemas:
                current.schemas[type_name] = current.writer.register_schema(
                    type_name, SCHEMA_ENCODING, self._definition(type_name).encode("utf-8")
                )
            current.channels[key] = current.writer.register_channel(
                ros_topic(topic),
                MESSAGE_ENCODING,
                current.schemas[type_name],
                {"offered_qos_profiles": QOS_PROFILE},
            )
        return current.channels[key]

    def _write(self, message: BusMessage) -> None:
        current = self._current
        if current is None:
            return
        channel = self._channel(current, message.topic, message.type_name)
        sample_time = header_stamp(message.msg)
        current.writer.add_message(
            channel,
            log_time=_ns(message.stamp),
            data=message.cdr,
            publish_time=_ns(sample_time if sample_time is not None else message.stamp),
            sequence=message.sequence % 2**32,
        )
        current.messages += 1
        self.written += 1
        if current.handle.tell() >= self.rotate_bytes:
            self._rotate()

    def _rotate(self) -> None:
        self._finish()
        self._current = self._open()

    def _finish(self) -> None:
        current, self._current = self._current, None
        if current is None:
            return
        try:
            current.writer.add_metadata(
                "uavmesh.end",
                {"end_system_time": repr(self.clock.now()), "messages": str(current.messages)},
            )
            current.writer.finish()
        finally:
            current.handle.close()
        log.info("flight log: closed %s (%d messages)", current.path, current.messages)

    def stats(self) -> dict[str, Any]:
        return {
            "files": [str(p) for p in self.files],
            "written": self.written,
            "dropped": self.dropped,
            "errors": self.errors,
        }

    def __repr__(self) -> str:
        return f"FlightLog({self.directory}, {json.dumps(self.stats())})"
