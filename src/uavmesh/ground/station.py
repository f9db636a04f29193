"""The live ground station: radio in, rows out, plans back up.

:class:`GroundStation` owns the link endpoint (receiver session for every UAV's uplink, one
sender per UAV for the downlink), the batch writer on a store and the optional capture. The
transport's receive callback only queues the payload; one ingest thread decodes, stores,
answers (acks, ``3``, ``1,<code>``) and sends due downlink frames, so the radio thread is
never held up by the database.

The session's tables are bounded (:class:`~uavmesh.link.SessionLimits`, from ``[link]`` and
``[fleet]`` of ``ground.toml``); with signing on, data more than 10 minutes old or 5 s ahead of
the station's clock (on GPS time: ``to_gps`` of its clock) is refused, and a restarted
station restores the store's replay marks, so recorded frames replayed into it are refused.

The planner sends through :meth:`GroundStation.send`, which runs the same spec/ack handshake
towards the UAV as the UAV runs towards us; a message given before its topic is
acknowledged is held (the newest per topic) and sent as soon as the ack arrives.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from uavmesh.clock import Clock, SystemClock
from uavmesh.codec import Layout, compile_layout
from uavmesh.ground.capture import CaptureWriter
from uavmesh.ground.errors import StationError
from uavmesh.ground.feed import LiveRows, RowCallback, Subscription
from uavmesh.ground.ingest import Ingestor
from uavmesh.ground.store import Store
from uavmesh.ground.writer import MAX_DELAY_S, MAX_ROWS, BatchWriter, Commit
from uavmesh.link.endpoint import LinkEndpoint
from uavmesh.link.frames import format_address
from uavmesh.link.limits import SessionLimits
from uavmesh.link.receiver import ReceiverSession
from uavmesh.link.sender import SenderSession
from uavmesh.link.signing import Signer
from uavmesh.msgs import resolve_type
from uavmesh.radio import DeliveryError, DeliveryStatus, Transport

log = logging.getLogger(__name__)

StatusCallback = Callable[[DeliveryStatus | None], None]
"""Told a downlink frame's transmit status (None: the radio gave none)."""

QUEUE_SIZE = 100_000
IDLE_WAIT_S = 0.25
SNAPSHOT_INTERVAL_S = 0.2
GROUND_HOSTNAME = "ground"
MAX_AGE_S = 600.0
"""With signing on, data older than this (GPS time against the station's clock) is refused."""
MAX_AHEAD_S = 5.0
"""With signing on, data this far ahead of the station's clock is refused."""
DEFAULT_LIMITS = SessionLimits(max_age=MAX_AGE_S, max_ahead=MAX_AHEAD_S)

_STOP = object()


@dataclass(frozen=True)
class StationStatus:
    """A snapshot of the station's counters (for the CLI status line and monitoring)."""

    uavs: int
    frames: int
    samples: int
    drops: int
    duplicates: int
    bad_frames: int
    unknown: int
    commits: int
    committed: int
    pending: int
    queued: int
    overflowed: int
    unregistered: int = 0  # frames from sources without state (no accepted hostname)
    evicted: int = 0  # sources, codes and names the bounded tables evicted or expired
    ignored: int = 0  # rate-limited refusals and frames outside the fleet allow-list

    def line(self) -> str:
        guard = (f"  unregistered {self.unregistered}  evicted {self.evicted}"
                 f"  ignored {self.ignored}"
                 if self.unregistered or self.evicted or self.ignored else "")
        return (f"uavs {self.uavs}  frames {self.frames}  rows {self.committed}"
                f" (pending {self.pending})  drops {self.drops}  dups {self.duplicates}"
                f"  bad {self.bad_frames}  unknown {self.unknown}  commits {self.commits}"
                f"  queue {self.queued}{guard}" + (f"  OVERFLOW {self.overflowed}"
                                                   if self.overflowed else ""))


def _identity(t: float) -> float:
    return t


class GroundStation:
    """Receive, store and answer every UAV on ``transport``; send them downlink messages.

    ``clock`` is the clock of the transport's ``rx_time`` (by default the system clock, as for
    the radio layer's transports); ``to_gps`` converts its readings to GPS time (identity when
    the clocks already agree). The station neither opens nor closes ``transport`` and ``store``.
    ``limits`` bounds the receiver session (default :data:`DEFAULT_LIMITS`).
    """

    def __init__(
        self, transport: Transport, store: Store, typestore: Any, *,
        signer: Signer | None = None, capture: Path | str | None = None,
        clock: Clock | None = None, to_gps: Callable[[float], float] = _identity,
        hostname: str = GROUND_HOSTNAME, max_rows: int = MAX_ROWS,
        max_delay: float = MAX_DELAY_S, queue_size: int = QUEUE_SIZE,
        on_commit: Callable[[Commit], None] | None = None,
        limits: SessionLimits = DEFAULT_LIMITS,
    ) -> None:
        self.transport = transport
        self.store = store
        self.typestore = typestore
        self.signer = signer
        self.hostname = hostname
        self._clock = clock if clock is not None else SystemClock()
        self._to_gps = to_gps
        self.max_payload = transport.max_payload
        self.address = int(transport.address)
        session = ReceiverSession(typestore, self._clock, max_payload=self.max_payload,
                                signer=signer, address=self.address, limits=limits)
        if signer is not None:
            self._restore_marks(session)
        self.endpoint = LinkEndpoint(session, signer=signer)
        self.session = session
        writer = BatchWriter(store, max_rows=max_rows, max_delay=max_delay, live=True,
                             on_commit=on_commit)
        self.ingestor = Ingestor(self.endpoint, writer,
                                 capture=CaptureWriter(capture) if capture is not None else None)
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=queue_size)
        self._lock = threading.RLock()  # endpoint + writer: ingest thread vs send()
        self._layouts: dict[str, Layout] = {}
        self._held: dict[tuple[int, int], tuple[float, bytes, StatusCallback | None]] = {}
        self._thread: threading.Thread | None = None
        self.overflowed = 0
        self.send_failures = 0
        self._snapshot = self._take_snapshot()
        self._snapshot_at = time.monotonic()

    def _restore_marks(self, session: ReceiverSession) -> None:
        """The store's replay marks (those young enough to matter) into ``session``."""
        max_age = session.limits.max_age
        since = None if max_age is None else self._to_gps(self._clock.now()) - max_age
        marks = {}
        for (src, code), mark in self.store.replay_marks(since).items():
            try:
                marks[(int(src, 16), code)] = mark
            except ValueError:
                log.warning("ignoring the replay mark of source %r: not a radio address", src)
        session.restore_marks(marks)
        log.info("restored %d replay marks from %s", len(marks), self.store.url)

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> GroundStation:
        if self._thread is not None:
            raise StationError("the ground station is already running")
        self._thread = threading.Thread(target=self._run, name="ground-ingest", daemon=True)
        self._thread.start()
        self.transport.add_receive_callback(self._on_receive)
        log.info("ground station %s on %s listening (max payload %d, signing %s)",
                 self.hostname, format_address(self.address), self.max_payload,
                 "on" if self.signer else "off")
        return self

    def close(self, timeout: float = 10.0) -> None:
        """Stop receiving, process what is queued, commit it and close the capture."""
        self.transport.remove_receive_callback(self._on_receive)
        thread, self._thread = self._thread, None
        if thread is not None:
            self._queue.put(_STOP)
            thread.join(timeout)
            if thread.is_alive():
                log.error("ingest thread did not stop within %.1f s", timeout)
        with self._lock:
            self.ingestor.close()

    def __enter__(self) -> GroundStation:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ receiving
    def _on_receive(self, source: int, payload: bytes, rx_time: float) -> None:
        """The radio thread's callback: queue and return at once."""
        try:
            self._queue.put_nowait((source, payload, rx_time))
        except queue.Full:
            self.overflowed += 1
            if self.overflowed == 1 or self.overflowed % 1000 == 0:
                log.error("ingest queue full: %d frames dropped so far", self.overflowed)

    def _run(self) -> None:
        while True:
            try:
                item = self._queue.get(timeout=self._wait_timeout())
            except queue.Empty:
                item = None
            if item is _STOP:
                self._queue.task_done()
                return
            try:
                with self._lock:
                    if item is not None:
                        self._ingest(*item)
                    self.ingestor.poll()
                    self._send_due()
                    if time.monotonic() - self._snapshot_at >= SNAPSHOT_INTERVAL_S:
                        self._refresh_snapshot()
            except Exception:
                log.exception("ingest of a frame failed; continuing")
            finally:
                if item is not None:
                    self._queue.task_done()

    def _wait_timeout(self) -> float:
        """How long the ingest thread may wait for a frame: until the batch or a downlink
        re-send is due, at most ``IDLE_WAIT_S``."""
        with self._lock:
            waits = [IDLE_WAIT_S]
            batch_due = self.ingestor.writer.timeout()
            if batch_due is not None:
                waits.append(batch_due)
            resend_due = self.endpoint.next_due()
            if resend_due is not None:
                waits.append(resend_due - self._clock.now())
        return max(0.0, min(waits))

    def _ingest(self, source: int, raw: bytes, rx_time: float) -> None:
        for result in self.ingestor.receive(source, raw, self._to_gps(rx_time)):
            for reply in result.replies:
                self._transmit(source, reply)

    def _transmit(self, dest: int, frame: bytes, on_status: StatusCallback | None = None) -> None:
        try:
            future = self.transport.send_async(dest, frame)
        except DeliveryError as exc:
            self.send_failures += 1
            log.warning("cannot send %d bytes to %s: %s", len(frame), format_address(dest), exc)
            self._tell(on_status, exc.status, dest)
            return
        future.add_done_callback(lambda f: self._sent(dest, f, on_status))

    def _sent(self, dest: int, future: Future[DeliveryStatus],
              on_status: StatusCallback | None) -> None:
        try:
            status: DeliveryStatus | None = future.result()
        except Exception as exc:
            status = exc.status if isinstance(exc, DeliveryError) else None
            log.debug("send to %s failed: %s", format_address(dest), exc)
        if status is not DeliveryStatus.SUCCESS:
            self.send_failures += 1
            if status is not None:
                log.debug("send to %s: %s", format_address(dest), status.name)
        self._tell(on_status, status, dest)

    @staticmethod
    def _tell(on_status: StatusCallback | None, status: DeliveryStatus | None, dest: int) -> None:
        """Give the sender its frame's status; its callback's failure is logged, not raised
        (it runs on the radio's thread, or inside another sender's ``send``)."""
        if on_status is None:
            return
        try:
            on_status(status)
        except Exception:
            log.exception("the transmit status callback for %s failed", format_address(dest))

    # ------------------------------------------------------------------ downlink
    def send(self, uav_hostname: str, topic: str, type_name: str, msg: Any, *,
             gps_time: float | None = None, on_status: StatusCallback | None = None) -> bool:
        """Send ``msg`` (a ``type_name`` message) on ``topic`` to the UAV ``uav_hostname``.

        Returns True when the data frame went out now, False when it is held until the
        UAV acknowledges the topic's spec (the newest held message per topic is sent then).
        The frame's GPS time is ``gps_time``, else the message's ``header.stamp`` when its
        type has a header, else now. Raises :class:`StationError` for a UAV the station has
        not heard from, or a topic already used with another type.

        ``on_status`` is called once with the radio's transmit status of the frame (None
        when the radio gave none), on the radio's thread; never for a held message that a
        newer one replaced before it was sent.
        """
        with self._lock:
            address = self.session.address_of(uav_hostname)
            if address is None:
                raise StationError(f"no UAV {uav_hostname!r} has registered with this station")
            sender = self._sender(address)
            layout, code = self._downlink_code(sender, topic, type_name)
            payload = layout.pack(msg)
            t = gps_time if gps_time is not None else self._stamp(layout, msg)
            frame = sender.data(code, t, payload)
            if frame is None:
                self._held[(address, code)] = (t, payload, on_status)
                log.debug("%s/%s: held until the UAV acknowledges the spec", uav_hostname, topic)
            else:
                self._transmit(address, frame, on_status)
            self._send_due()
        return frame is not None

    def _sender(self, address: int) -> SenderSession:
        sender = self.endpoint.sender(address)
        if sender is None:
            sender = SenderSession(self.hostname, self._clock, max_payload=self.max_payload,
                                signer=self.signer, address=self.address, peer=address)
            self.endpoint.add_sender(address, sender)
        return sender

    def _downlink_code(
        self, sender: SenderSession, topic: str, type_name: str
    ) -> tuple[Layout, int]:
        full = resolve_type(self.typestore, type_name)
        code = sender.code_for(topic)
        if code is not None:
            layout = sender.layout(code)
            if layout.type != full:
                raise StationError(f"downlink topic {topic!r} carries {layout.type}, not {full}")
            return layout, code
        compiled = self._layouts.get(full)
        if compiled is None:
            compiled = compile_layout(self.typestore, full, self.max_payload, sender.trailer)
            self._layouts[full] = compiled
        return compiled, sender.add_sensor(topic, compiled)

    def _stamp(self, layout: Layout, msg: Any) -> float:
        if layout.has_header:
            stamp = msg.header.stamp
            return float(stamp.sec) + float(stamp.nanosec) * 1e-9
        return self._to_gps(self._clock.now())

    def _send_due(self) -> None:
        for dest, frame in self.endpoint.poll():
            self._transmit(dest, frame)
        if not self._held:
            return
        for (address, code), (t, payload, on_status) in list(self._held.items()):
            sender = self.endpoint.sender(address)
            if sender is not None and sender.acked(code):
                data = sender.data(code, t, payload)
                del self._held[(address, code)]
                if data is not None:
                    self._transmit(address, data, on_status)

    # ------------------------------------------------------------------ live rows, status
    def subscribe(self, callback: RowCallback, *, uav: str | None = None,
                  topic: str | None = None) -> Subscription:
        """``callback(row)`` for every committed row (on the commit thread: keep it quick)."""
        return self.store.feed.subscribe(callback, uav=uav, topic=topic)

    def rows(self, *, uav: str | None = None, topic: str | None = None) -> LiveRows:
        """An async iterator of committed rows (create it inside the consuming event loop)."""
        return self.store.feed.rows(uav=uav, topic=topic)

    def flush(self, timeout: float = 5.0) -> bool:
        """Wait until every frame queued so far is ingested and committed (for tests/tools)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if self._queue.unfinished_tasks == 0:
                    done = self.ingestor.writer.wait(max(0.0, deadline - time.monotonic()))
                    self._refresh_snapshot()
                    return done
            time.sleep(0.005)
        return False

    def status(self) -> StationStatus:
        """The counters as of the ingest thread's last snapshot (at most 0.2 s old while it
        runs; never waits for it), with the queue depth of now."""
        return replace(self._snapshot, queued=self._queue.qsize(), overflowed=self.overflowed)

    def _refresh_snapshot(self) -> None:
        self._snapshot = self._take_snapshot()
        self._snapshot_at = time.monotonic()

    def _take_snapshot(self) -> StationStatus:
        stats = self.session.stats()
        strangers = self.session.stranger_stats()
        guard = self.session.guard_stats()
        writer = self.ingestor.writer
        codes = [c for s in (*stats.values(), strangers) for c in s.codes.values()]
        codes += [s.retired for s in (*stats.values(), strangers) if s.retired is not None]
        every = [*stats.values(), strangers]
        return StationStatus(
            uavs=sum(1 for s in stats.values() if s.hostname is not None),
            frames=self.ingestor.frames, samples=sum(c.samples for c in codes),
            drops=sum(c.drops for c in codes), duplicates=sum(c.duplicates for c in codes),
            bad_frames=sum(sum(s.bad.values()) for s in every),
            unknown=sum(s.unknown_source + sum(s.unknown_code.values()) for s in every),
            commits=writer.commits, committed=writer.committed_samples, pending=writer.pending,
            queued=self._queue.qsize(), overflowed=self.overflowed,
            unregistered=strangers.frames,
            evicted=(guard.evicted_sources + guard.expired_sources + guard.evicted_codes
                     + guard.evicted_names),
            ignored=guard.rate_limited + guard.not_allowed,
        )
