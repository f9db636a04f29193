"""The ingest pipeline shared by the live station and replay: frame -> session -> store.

:meth:`Ingestor.receive` records the payload in the capture (if any), runs it through the link
endpoint (receiver session plus downlink senders), queues each sample or link event for the
batch writer and returns link's :class:`~uavmesh.link.receiver.Received`, one per frame (a
packed payload holds several data frames), whose ``replies`` the caller sends back (live) or
discards (replay).

Bad frames from sources without state (no accepted hostname: spoofed addresses, a wrong
key) are stored as one event per second, with their count, under the UAV name
:data:`UNREGISTERED`, so junk from many addresses cannot add a row (and a link-stats line)
per frame.
"""

from __future__ import annotations

import hashlib
import logging
from collections import Counter

from uavmesh.ground.capture import CaptureWriter
from uavmesh.ground.schema import EventKind, LinkEvent, Sample
from uavmesh.ground.writer import BatchWriter
from uavmesh.link.endpoint import LinkEndpoint
from uavmesh.link.frames import BadFrame, DataFrame, SpecFrame, format_address
from uavmesh.link.receiver import Outcome, Received, ReceiverSession

log = logging.getLogger(__name__)

UNREGISTERED = "(unregistered)"
"""The ``uav`` of the events that count bad frames from sources without state (no hostname
can take this name)."""
STRANGER_EVENT_INTERVAL_S = 1.0

_EVENT_OF: dict[Outcome, str] = {
    Outcome.DUPLICATE: EventKind.DUPLICATE,
    Outcome.BAD: EventKind.BAD_FRAME,
    Outcome.UNKNOWN_CODE: EventKind.UNKNOWN_CODE,
    Outcome.UNKNOWN_SOURCE: EventKind.UNKNOWN_HOST,
    Outcome.REFUSED: EventKind.REFUSED,
}


class Ingestor:
    """Feeds received frames through the link and into the batch writer (one thread)."""

    def __init__(
        self, endpoint: LinkEndpoint, writer: BatchWriter, *, capture: CaptureWriter | None = None
    ) -> None:
        if endpoint.receiver is None:
            raise ValueError("the ingest endpoint needs a ReceiverSession")
        self.endpoint = endpoint
        self.session: ReceiverSession = endpoint.receiver
        self.writer = writer
        self.capture = capture
        if capture is not None:  # the capture reaches the OS with every batch
            writer.on_handoff = capture.flush
        self._other: Counter[str] = Counter()  # outcomes other than samples
        self.frames = 0
        self.samples = 0
        self._addresses: dict[int, str] = {}  # radio address -> its 16 hex digits
        self._strangers_pending = 0  # bad frames from sources without state, not yet an event
        self._strangers_at = float("-inf")  # receive time of the last such event
        self._stranger_events = 0
        self._last_rx = float("-inf")

    def receive(self, source: int, raw: bytes, t_rx: float) -> list[Received]:
        """One received payload (``t_rx``: its GPS receive time); the replies are the caller's."""
        if self.capture is not None:
            self.capture.write(t_rx, source, raw)
        self.frames += 1
        self._last_rx = t_rx
        results = self.endpoint.receive_payload(source, raw, t_rx)
        for result in results:
            self._ingest(source, raw, t_rx, result)
        return results

    def _ingest(self, source: int, raw: bytes, t_rx: float, result: Received) -> None:
        sample = result.sample
        if sample is not None:  # the hot path: keep it lean
            self.samples += 1
            layout = sample.layout
            self.writer.add(Sample(layout, sample.hostname, sample.topic, sample.gps_time,
                                   sample.rx_time, sample.seq,
                                   layout.unpack_values(sample.payload),
                                   self._address_text(sample.source), sample.code))
            return
        self._other[result.outcome] += 1
        if result.outcome is Outcome.BAD and self.session.hostname(source) is None:
            self._stranger_bad(t_rx)
        elif result.outcome in _EVENT_OF:
            self.writer.add_event(self._event(source, raw, t_rx, result))
        else:
            self.writer.poll()

    def _stranger_bad(self, t_rx: float) -> None:
        self._strangers_pending += 1
        if not t_rx - self._strangers_at < STRANGER_EVENT_INTERVAL_S:
            self._flush_strangers(t_rx)
        else:
            self.writer.poll()

    def _flush_strangers(self, t_rx: float) -> None:
        if self._strangers_pending:
            self._stranger_events += 1  # the event's seq: distinct, and the same on a replay
            self.writer.add_event(LinkEvent(
                EventKind.BAD_FRAME, t_rx, UNREGISTERED, seq=self._stranger_events,
                detail="from sources without an accepted hostname",
                count=self._strangers_pending))
        self._strangers_pending, self._strangers_at = 0, t_rx

    def _address_text(self, address: int) -> str:
        text = self._addresses.get(address)
        if text is None:
            if len(self._addresses) >= self.session.max_sources:
                self._addresses.clear()  # a cache: bounded like the session's source table
            text = self._addresses[address] = format_address(address)
        return text

    @property
    def outcomes(self) -> Counter[str]:
        """How many received frames had each :class:`~uavmesh.link.Outcome`."""
        counts = Counter({str(k): v for k, v in self._other.items()})
        if self.samples:
            counts[str(Outcome.SAMPLE)] = self.samples
        return counts

    def _event(self, source: int, raw: bytes, t_rx: float, result: Received) -> LinkEvent:
        kind = _EVENT_OF[result.outcome]
        frame = result.frame
        uav = self.session.hostname(source) or format_address(source)
        if isinstance(frame, BadFrame):
            tag = hashlib.blake2b(raw, digest_size=4).hexdigest()
            return LinkEvent(kind, t_rx, uav, detail=f"{frame} [{tag}]")
        if isinstance(frame, DataFrame):
            registration = self.session.registrations(source).get(frame.code)
            topic = registration.topic if registration is not None else "*"
            detail = "" if registration is not None else f"code {frame.code}"
            return LinkEvent(kind, t_rx, uav, topic, frame.seq, frame.gps_time, detail)
        if isinstance(frame, SpecFrame):
            return LinkEvent(kind, t_rx, uav, frame.topic,
                             detail=f"{frame.type_name} {frame.digest_hex} code {frame.code}")
        return LinkEvent(kind, t_rx, uav, detail=frame.kind)

    def poll(self) -> None:
        """Commit the pending batch if it is due."""
        self.writer.poll()

    def close(self) -> None:
        """Commit what is pending and close the capture."""
        try:
            self._flush_strangers(self._last_rx)
            self.writer.close()
        finally:
            if self.capture is not None:
                self.capture.close()
