"""The transmitter: every transmittable publisher on the bus, over the radio to the ground station.

For each publisher the bus reports it compiles the layout with the radio's ``max_payload`` (and
the signing trailer), takes the topic's code from the persisted :class:`CodeTable`, and
registers it with the link's :class:`~uavmesh.link.sender.SenderSession`, which runs the
handshake (hostname, specs with back-off, data only after the ack, per-code seq, signing).
Samples are packed at once into bounded per-topic queues (drop-oldest, optional rate limit),
so a dead radio never blocks a sensor or grows memory; one sender thread drains the queues
round-robin, converting each sample's system time to GPS time as it goes, packs the frames into
payloads (:class:`~uavmesh.link.packing.Packer`: within ``[transmit] pack_budget_s`` and the
payload size, one signature per payload) and sends them through the
:class:`~uavmesh.radio.Transport`.

Downlink: frames from the ground that are not answers to our handshake (its hostname, specs,
data) go to a :class:`~uavmesh.link.receiver.ReceiverSession`; decoded samples (plans,
commands) are published on the bus as local messages for whoever subscribes.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass

from uavmesh.clock import Clock, MonotonicClock, SystemClock
from uavmesh.codec import Layout, PackError, compile_layout
from uavmesh.link.endpoint import LinkEndpoint
from uavmesh.link.packing import Batch, Packer
from uavmesh.link.receiver import Outcome, ReceiverSession, Sample
from uavmesh.link.sender import Backoff, SenderSession
from uavmesh.link.signing import Signer
from uavmesh.radio import DeliveryError, RadioUnavailableError, Transport, TransportClosedError
from uavmesh.uav.bus import ORIGIN_DOWNLINK, Bus, BusMessage, PublisherInfo, Subscription
from uavmesh.uav.codes import CodeTable
from uavmesh.uav.config import TopicConfig, TransmitConfig
from uavmesh.uav.errors import CodeTableError, NoGpsFixError
from uavmesh.uav.gpstime import GpsTime
from uavmesh.uav.messages import header_stamp
from uavmesh.uav.queues import QueueStats, TopicQueue
from uavmesh.uav.transmit_stats import ChannelStats, TransmitterStats

log = logging.getLogger(__name__)

_IDLE_POLL_S = 0.05
_RADIO_RETRY_MIN_S = 0.1
_RADIO_RETRY_MAX_S = 2.0


@dataclass
class _Queued:
    """A packed sample waiting for the radio."""

    system_time: float
    payload: bytes


@dataclass
class Channel:
    """One transmitted topic."""

    topic: str
    type_name: str
    layout: Layout
    code: int
    queue: TopicQueue[_Queued]


class Transmitter:
    """Sends every transmittable publisher of ``bus`` to ``ground`` through ``transport``."""

    def __init__(
        self,
        *,
        hostname: str,
        bus: Bus,
        transport: Transport,
        ground: int,
        gps: GpsTime,
        codes: CodeTable | None = None,
        config: TransmitConfig | None = None,
        topics: Mapping[str, TopicConfig] | None = None,
        require_fix: bool = False,
        signer: Signer | None = None,
        max_payload: int | None = None,
        clock: Clock | None = None,
        link_clock: Clock | None = None,
        send_timeout: float | None = None,
    ) -> None:
        self.hostname = hostname
        self.bus = bus
        self.transport = transport
        self.ground = int(ground)
        self.gps = gps
        self.codes = codes if codes is not None else CodeTable()
        self.config = config or TransmitConfig()
        self.topics = dict(topics or {})
        self.require_fix = require_fix
        self.clock = clock or SystemClock()
        self.send_timeout = send_timeout
        self._link_clock = link_clock if link_clock is not None else MonotonicClock()
        self.max_payload = max_payload if max_payload is not None else transport.max_payload
        address = int(transport.address)
        backoff = Backoff(
            base=self.config.spec_retry_s,
            cap=max(self.config.spec_retry_s, self.config.spec_retry_max_s),
        )
        self.session = SenderSession(
            hostname,
            self._link_clock,
            max_payload=self.max_payload,
            signer=signer,
            address=address,
            peer=self.ground,
            backoff=backoff,
        )
        self.downlink = ReceiverSession(
            bus.typestore,
            self._link_clock,
            max_payload=self.max_payload,
            signer=signer,
            address=address,
        )
        self.endpoint = LinkEndpoint(self.downlink, signer=signer)
        self.endpoint.add_sender(self.ground, self.session)
        self._ignored = 0
        self._packer: Packer[str] = Packer(
            self.max_payload - self.session.trailer, self.config.pack_budget_s, self.session.seal
        )
        self._flushing = False  # while draining: send the open payload without waiting
        self._opened_wall = 0.0  # time.monotonic() when the open payload got its first frame
        self._data_payloads = 0
        self._lock = threading.RLock()
        self._wake = threading.Condition(self._lock)
        self._channels: dict[str, Channel] = {}
        self._order: list[str] = []
        self._next = 0
        self._local: dict[str, str] = {}
        self._sent: Counter[str] = Counter()
        self._pack_errors: Counter[str] = Counter()
        self._failures: Counter[str] = Counter()
        self._frames_sent = 0
        self._radio_unavailable = 0
        self._downlink_samples = 0
        self._downlink_refused = 0
        self._radio_down_until = 0.0
        self._radio_backoff = _RADIO_RETRY_MIN_S
        self._warned_no_fix = False
        self._subscription: Subscription | None = None
        self._thread: threading.Thread | None = None
        self._running = False

    # -- lifecycle ---------------------------------------------------------------------------

    def start(self) -> None:
        """Discover publishers, listen to the radio and start sending."""
        if self._running:
            return
        self._running = True
        self.transport.add_receive_callback(self._on_radio)
        self._subscription = self.bus.subscribe(None, self._on_message)
        self.bus.on_publisher(self._on_publisher)
        self._thread = threading.Thread(target=self._run, name=f"{self.hostname}-tx", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0, drain: float = 1.0) -> None:
        """Stop sending; the transport stays open.

        Samples still queued get up to ``drain`` seconds to go out (when the radio works);
        what is left after that is dropped.
        """
        self._drain(drain)
        with self._wake:
            if not self._running:
                return
            self._running = False
            self._wake.notify_all()
        self.transport.remove_receive_callback(self._on_radio)
        if self._subscription is not None:
            self._subscription.close()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    def _drain(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        with self._wake:
            self._flushing = True
            self._wake.notify_all()
            while self._running and time.monotonic() < deadline and self._sendable():
                self._wake.wait(0.02)

    def _sendable(self) -> bool:
        """Whether some acknowledged topic has samples queued and the radio is up."""
        if self._radio_down_until:
            return False
        return bool(len(self._packer)) or any(
            len(c.queue) and self.session.acked(c.code) for c in self._channels.values()
        )

    # -- discovery ---------------------------------------------------------------------------

    def _on_publisher(self, info: PublisherInfo) -> None:
        if info.origin == ORIGIN_DOWNLINK or info.topic in self._channels:
            return
        reason = self._local_reason(info)
        if reason is None:
            try:
                self._add_channel(info)
                return
            except CodeTableError as exc:
                reason = str(exc)
        with self._lock:
            self._local[info.topic] = reason
        log.info(
            "%s: %s (%s) is not transmitted: %s", self.hostname, info.topic, info.type_name, reason
        )

    def _local_reason(self, info: PublisherInfo) -> str | None:
        if info.local:
            return "local publisher"
        if not self.topics.get(info.topic, TopicConfig()).transmit:
            return "transmit = false in [topic]"
        return None

    def _add_channel(self, info: PublisherInfo) -> None:
        layout = compile_layout(
            self.bus.typestore, info.type_name, self.max_payload, self.session.trailer
        )
        if not layout.transmit:
            raise CodeTableError("its layout is empty or the type has DONT_TRANSMIT")
        code = self.codes.code_for(info.topic, layout.type)
        topic_config = self.topics.get(info.topic, TopicConfig())
        queue: TopicQueue[_Queued] = TopicQueue(
            topic_config.queue or self.config.queue, topic_config.rate_hz or self.config.rate_hz
        )
        with self._wake:
            self.session.add_sensor(info.topic, layout, code)
            self._channels[info.topic] = Channel(info.topic, layout.type, layout, code, queue)
            self._order.append(info.topic)
            self._wake.notify_all()
        log.info(
            "%s: transmitting %s (%s) as code %d, %d-byte payload%s",
            self.hostname,
            info.topic,
            layout.type,
            code,
            layout.size,
            " (truncated)" if layout.truncated else "",
        )

    # -- samples -----------------------------------------------------------------------------

    def _on_message(self, message: BusMessage) -> None:
        channel = self._channels.get(message.topic)
        if channel is None or message.local or message.origin == ORIGIN_DOWNLINK:
            return
        try:
            payload = channel.layout.pack(message.msg)
        except PackError as exc:
            self._pack_errors[message.topic] += 1
            log.warning("%s: cannot pack a %s sample: %s", self.hostname, message.topic, exc)
            return
        sample_time = header_stamp(message.msg)
        system_time = sample_time if sample_time is not None else message.stamp
        if channel.queue.offer(_Queued(system_time, payload), system_time):
            with self._wake:
                self._wake.notify_all()

    def _gps_time(self, system_time: float) -> float | None:
        try:
            return self.gps.to_gps(system_time)
        except NoGpsFixError:
            if self.require_fix:
                return None
            if not self._warned_no_fix:
                self._warned_no_fix = True
                log.warning(
                    "%s: no GPS time reference yet; stamping with the system clock", self.hostname
                )
            return self.gps.to_gps_or_nominal(system_time)

    # -- sending -----------------------------------------------------------------------------

    def _run(self) -> None:
        while True:
            with self._wake:
                if not self._running:
                    return
            try:
                busy = self._step()
            except Exception:
                log.exception("%s: transmitter error", self.hostname)
                busy = False
            if not busy:
                self._idle()

    def _idle(self) -> None:
        with self._wake:
            if not self._running:
                return
            wait = _IDLE_POLL_S
            due = self.session.next_due()
            if due is not None:
                wait = min(wait, max(0.0, due - self._link_clock.now()))
            if len(self._packer):
                wait = min(wait, max(0.0, self._packed_wait()))
            if self._radio_down_until:
                wait = max(wait, self._radio_down_until - time.monotonic())
            self._wake.wait(max(0.001, wait))

    def _step(self) -> bool:
        """Send what is due; True when something was sent (so look again at once)."""
        if self._radio_down_until and time.monotonic() < self._radio_down_until:
            return False
        with self._lock:
            frames = self.session.poll()
        sent = False
        for frame in frames:
            sent = self._send(frame) or sent
        data = self._next_data()
        with self._lock:
            if data is not None:
                was_open = len(self._packer)
                batches = self._packer.add(data[1], data[0], data[2], self.clock.now())
                if len(self._packer) and (batches or not was_open):
                    self._opened_wall = time.monotonic()
            else:
                force = self._flushing or self._packed_wait() <= 0
                batch = self._packer.take(self.clock.now(), force=force)
                batches = [] if batch is None else [batch]
        for batch in batches:
            sent = self._send_batch(batch) or sent
        return sent or data is not None

    def _packed_wait(self) -> float:
        """Wall seconds until the open payload is due: one budget on the node's clock (a
        scaled clock's rate converts it) or in real time, whichever comes first (a stopped
        manual clock must not hold samples)."""
        wall = self._opened_wall + self._packer.budget - time.monotonic()
        due = self._packer.due()
        if due is None:
            return wall
        return min(wall, (due - self.clock.now()) / getattr(self.clock, "rate", 1.0))

    def _send_batch(self, batch: Batch[str]) -> bool:
        self._data_payloads += 1
        return self._send(batch.payload, batch.tags)

    def _next_data(self) -> tuple[str, bytes, float] | None:
        """The next data frame (unsigned, with its topic and sample time), round-robin over
        acknowledged topics with queued samples."""
        with self._lock:
            count = len(self._order)
            for offset in range(count):
                topic = self._order[(self._next + offset) % count]
                channel = self._channels[topic]
                if not self.session.acked(channel.code) or not len(channel.queue):
                    continue
                if self.require_fix and not self.gps.has_fix:
                    return None
                item = channel.queue.take()
                if item is None:
                    continue
                self._next = (self._next + offset + 1) % count
                gps_time = self._gps_time(item.system_time)
                if gps_time is None:
                    return None
                frame = self.session.data_frame(channel.code, gps_time, item.payload)
                if frame is not None:
                    return topic, frame, item.system_time
            return None

    def _send(self, frame: bytes, topics: tuple[str, ...] = ()) -> bool:
        try:
            status = self.transport.send(self.ground, frame, timeout=self.send_timeout)
        except RadioUnavailableError:
            self._radio_failed("radio unavailable")
            return False
        except TransportClosedError:
            self._radio_failed("transport closed")
            return False
        except DeliveryError as exc:
            self._failures[exc.status.name] += 1
            log.debug("%s: send failed: %s", self.hostname, exc)
            return False
        self._radio_ok()
        self._frames_sent += 1
        if not status.ok:
            self._failures[status.name] += 1
            log.debug("%s: delivery status %s", self.hostname, status.name)
            return False
        self._sent.update(topics)
        return True

    def _radio_failed(self, why: str) -> None:
        self._radio_unavailable += 1
        if self._radio_backoff == _RADIO_RETRY_MIN_S:
            log.warning(
                "%s: %s; samples stay queued (bounded) until it is back", self.hostname, why
            )
        self._radio_down_until = time.monotonic() + self._radio_backoff
        self._radio_backoff = min(self._radio_backoff * 2.0, _RADIO_RETRY_MAX_S)

    def _radio_ok(self) -> None:
        if self._radio_down_until:
            log.warning("%s: radio is back", self.hostname)
        self._radio_down_until = 0.0
        self._radio_backoff = _RADIO_RETRY_MIN_S

    # -- receiving ---------------------------------------------------------------------------

    def _on_radio(self, source: int, payload: bytes, rx_time: float) -> None:
        if source != self.ground:
            self._ignored += 1
            log.debug(
                "%s: ignoring a frame from %016X, not our ground station", self.hostname, source
            )
            return
        with self._wake:
            results = self.endpoint.receive_payload(source, payload)
            self._wake.notify_all()
        for received in results:
            if received.outcome is Outcome.REFUSED:
                self._downlink_refused += 1
            if received.sample is not None:
                self._publish_downlink(received.sample)
            for reply in received.replies:
                self._reply(source, reply)

    def _publish_downlink(self, sample: Sample) -> None:
        msg = sample.message()
        cdr = bytes(self.bus.typestore.serialize_cdr(msg, sample.type_name))
        self.bus.advertise(PublisherInfo(sample.topic, sample.type_name, True, ORIGIN_DOWNLINK))
        self._downlink_samples += 1
        self.bus.publish(
            BusMessage(
                sample.topic,
                sample.type_name,
                msg,
                self.clock.now(),
                cdr,
                True,
                ORIGIN_DOWNLINK,
                sequence=sample.seq,
            )
        )

    def _reply(self, dest: int, frame: bytes) -> None:
        try:
            self.transport.send_async(dest, frame)
        except DeliveryError as exc:
            log.debug("%s: cannot send a reply: %s", self.hostname, exc)

    # -- inspection --------------------------------------------------------------------------

    def channel(self, topic: str) -> Channel | None:
        return self._channels.get(topic)

    def backlog_age(self, now: float) -> float:
        """Seconds (of this node's clock) the oldest sample of an acknowledged topic has
        waited for the radio at ``now``; 0 when nothing waits."""
        with self._lock:
            channels = [c for c in self._channels.values() if self.session.acked(c.code)]
            packed = self._packer.oldest
        ages = [now - item.system_time for c in channels if (item := c.queue.peek()) is not None]
        return max([*ages, *([] if packed is None else [now - packed])], default=0.0)

    @property
    def all_acked(self) -> bool:
        with self._lock:
            return bool(self._channels) and self.session.all_acked

    def stats(self) -> TransmitterStats:
        with self._lock:
            session = self.session.stats()
            channels = {
                topic: ChannelStats(
                    topic,
                    c.type_name,
                    c.code,
                    self.session.acked(c.code),
                    QueueStats(**vars(c.queue.stats)),
                    self._sent[topic],
                    self._pack_errors[topic],
                )
                for topic, c in self._channels.items()
            }
            return TransmitterStats(
                channels=channels,
                local_topics=dict(self._local),
                frames_sent=self._frames_sent,
                send_failures=dict(self._failures),
                radio_unavailable=self._radio_unavailable,
                downlink_samples=self._downlink_samples,
                downlink_refused=self._downlink_refused,
                hostname_sends=session.hostname_sends,
                spec_sends=session.spec_sends,
                ignored=self._ignored,
                data_payloads=self._data_payloads,
            )
