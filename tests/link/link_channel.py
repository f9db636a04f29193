"""A seeded lossy radio channel and a UAV <-> ground simulation on it (for the link tests).

The channel loses, duplicates, delays and so reorders frames, and keeps its own record of
every frame it was given, lost, duplicated and delivered, so a test can compare the
sessions' counters with what really happened on the air.
"""

from __future__ import annotations

import heapq
import random
import struct
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from uavmesh.clock import ManualClock
from uavmesh.codec import Layout, compile_layout
from uavmesh.link import (
    DataFrame,
    LinkEndpoint,
    ReceiverSession,
    Sample,
    SenderSession,
    Signer,
    decode,
)

UAV = 0x0013A20040000001
GROUND = 0x0013A200400000FF
GPS_EPOCH = 1_400_000_000.0  # GPS time = clock + this


@dataclass(frozen=True)
class Packet:
    sent_at: float
    src: int
    dst: int
    payload: bytes
    number: int  # position in LossyChannel.sent


@dataclass
class LossyChannel:
    """Loss, duplication, random delay (so reordering) and occasional long hold-backs."""

    seed: int
    loss: float = 0.3
    duplicate: float = 0.05
    delay: tuple[float, float] = (0.001, 0.15)
    hold_back: float = 0.05  # probability of an extra delay of up to hold_back_max
    hold_back_max: float = 1.0
    sent: list[Packet] = field(default_factory=list)
    lost: list[Packet] = field(default_factory=list)
    duplicated: list[Packet] = field(default_factory=list)
    delivered: list[tuple[float, Packet]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)
        self._queue: list[tuple[float, int, Packet]] = []
        self._order = 0

    def send(self, now: float, src: int, dst: int, payload: bytes) -> None:
        packet = Packet(now, src, dst, payload, len(self.sent))
        self.sent.append(packet)
        if self._rng.random() < self.loss:
            self.lost.append(packet)
            return
        copies = 1
        if self._rng.random() < self.duplicate:
            self.duplicated.append(packet)
            copies = 2
        for _ in range(copies):
            delay = self._rng.uniform(*self.delay)
            if self._rng.random() < self.hold_back:
                delay += self._rng.uniform(0, self.hold_back_max)
            heapq.heappush(self._queue, (now + delay, self._order, packet))
            self._order += 1

    def inject(self, at: float, src: int, dst: int, payload: bytes) -> None:
        """Deliver ``payload`` at ``at`` without loss (an attacker's radio, say)."""
        packet = Packet(at, src, dst, payload, -1)
        heapq.heappush(self._queue, (at, self._order, packet))
        self._order += 1

    def due(self, now: float) -> list[Packet]:
        out = []
        while self._queue and self._queue[0][0] <= now:
            at, _order, packet = heapq.heappop(self._queue)
            self.delivered.append((at, packet))
            out.append(packet)
        return out

    @property
    def in_flight(self) -> int:
        return len(self._queue)


@dataclass(frozen=True)
class SensorSpec:
    topic: str
    type_name: str
    rate: float  # Hz


DEFAULT_SENSORS = (
    SensorSpec("pth", "environ_msgs/msg/Pth", 20.0),
    SensorSpec("wind", "environ_msgs/msg/Wind", 10.0),
    SensorSpec("gas", "environ_msgs/msg/Gas", 5.0),
)


def random_payload(rng: random.Random, layout: Layout) -> bytes:
    values: list[Any] = []
    for code in layout.codes:
        if code in "fd":
            values.append(rng.uniform(-1000, 1000))
        elif code == "?":
            values.append(rng.random() < 0.5)
        else:
            bits = struct.calcsize(code) * 8
            values.append(rng.randrange(0, 1 << (bits - 1)))
    return struct.pack(layout.fmt, *values)


class LinkSim:
    """One UAV and one ground station on a :class:`LossyChannel`, stepped on a manual clock.

    The UAV node runs an uplink sender and a downlink receiver; the ground node an uplink
    receiver and (with ``downlink``) a downlink sender named ``"ground"``.
    """

    def __init__(
        self,
        typestore: Any,
        channel: LossyChannel,
        *,
        sensors: tuple[SensorSpec, ...] = DEFAULT_SENSORS,
        signer: Signer | None = None,
        downlink: SensorSpec | None = None,
        replay_window: float = 60.0,
        seed: int = 1,
    ) -> None:
        self.typestore = typestore
        self.channel = channel
        self.clock = ManualClock()
        self.signer = signer
        self.sensors = sensors
        self.downlink = downlink
        self.replay_window = replay_window
        self._rng = random.Random(seed)
        self.trailer = 8 if signer else 0
        self.layouts = {s.topic: compile_layout(typestore, s.type_name, 256, self.trailer)
                        for s in (*sensors, *([downlink] if downlink else []))}
        self.uplink_samples: list[Sample] = []
        self.downlink_samples: list[Sample] = []
        self.sent_payloads: dict[tuple[int, int, float], bytes] = {}  # (dir, code, gps) -> bytes
        self.all_acked_at: float | None = None
        self.generating = True
        self.uav_node, self.uav = self._uav_node()
        self.ground_node, self.ground, self.down = self._ground_node()
        self._next_sample = {s.topic: 0.0 for s in sensors}
        self._next_plan = 0.0

    # -- nodes -------------------------------------------------------------------------

    def _uav_node(self) -> tuple[LinkEndpoint, SenderSession]:
        uplink = SenderSession("uav1", self.clock, signer=self.signer, address=UAV, peer=GROUND,
                            seed=7)
        for spec in self.sensors:
            uplink.add_sensor(spec.topic, self.layouts[spec.topic])
        receiver = ReceiverSession(self.typestore, self.clock, signer=self.signer, address=UAV,
                                 replay_window=self.replay_window)
        node = LinkEndpoint(receiver, signer=self.signer)
        node.add_sender(GROUND, uplink)
        return node, uplink

    def _ground_node(self) -> tuple[LinkEndpoint, ReceiverSession, SenderSession | None]:
        receiver = ReceiverSession(self.typestore, self.clock, signer=self.signer, address=GROUND,
                                 replay_window=self.replay_window)
        node = LinkEndpoint(receiver, signer=self.signer)
        down = None
        if self.downlink is not None:
            down = SenderSession("ground", self.clock, signer=self.signer, address=GROUND, peer=UAV,
                              seed=11)
            down.add_sensor(self.downlink.topic, self.layouts[self.downlink.topic])
            node.add_sender(UAV, down)
        return node, receiver, down

    def restart_ground(self) -> None:
        """The ground station process restarts: all its state is gone."""
        self.ground_node, self.ground, self.down = self._ground_node()

    def restart_uav(self) -> None:
        """The UAV reboots: new sessions, seq from 0."""
        self.uav_node, self.uav = self._uav_node()
        self._next_sample = {s.topic: self.clock.now() for s in self.sensors}

    # -- stepping ----------------------------------------------------------------------

    def run(self, until: float, dt: float = 0.01,
            on_step: Callable[[LinkSim], None] | None = None) -> None:
        while self.clock.now() < until - 1e-9:
            self.clock.advance(dt)
            self.step()
            if on_step is not None:
                on_step(self)

    def drain(self, dt: float = 0.01, limit: float = 30.0) -> None:
        """Stop generating data and run until nothing is in flight."""
        self.generating = False
        end = self.clock.now() + limit
        while self.channel.in_flight and self.clock.now() < end:
            self.clock.advance(dt)
            self.step()

    def step(self) -> None:
        now = self.clock.now()
        for packet in self.channel.due(now):
            node = self.ground_node if packet.dst == GROUND else self.uav_node
            result = node.receive(packet.src, packet.payload)
            for reply in result.replies:
                self.channel.send(now, packet.dst, packet.src, reply)
            if result.sample is not None:
                out = self.uplink_samples if packet.dst == GROUND else self.downlink_samples
                out.append(result.sample)
        for node, me in ((self.uav_node, UAV), (self.ground_node, GROUND)):
            for dest, raw in node.poll():
                self.channel.send(now, me, dest, raw)
        if self.generating:
            self._generate(now)
        if self.all_acked_at is None and self.uav.all_acked:
            self.all_acked_at = now

    def _generate(self, now: float) -> None:
        for spec in self.sensors:
            while self._next_sample[spec.topic] <= now:
                self._next_sample[spec.topic] += 1 / spec.rate
                self._emit(self.uav, spec.topic, UAV, GROUND, now)
        if self.down is not None and self.downlink is not None and self._next_plan <= now:
            self._next_plan += 1 / self.downlink.rate
            self._emit(self.down, self.downlink.topic, GROUND, UAV, now)

    def _emit(self, sender: SenderSession, topic: str, src: int, dst: int, now: float) -> None:
        code = sender.code_for(topic)
        assert code is not None
        payload = random_payload(self._rng, self.layouts[topic])
        gps_time = GPS_EPOCH + now
        raw = sender.data(code, gps_time, payload)
        if raw is not None:
            self.sent_payloads[(src, code, gps_time)] = payload
            self.channel.send(now, src, dst, raw)


@dataclass(frozen=True)
class DataRecord:
    """What the channel did to the data frames of one code in one direction."""

    sent: int
    lost: int
    duplicated: int
    lost_in_span: int  # lost frames between the first and the last one delivered
    delivered_unique: int


def data_records(channel: LossyChannel, src: int, signer: Signer | None) -> dict[int, DataRecord]:
    """Per code, the channel's own record of the data frames ``src`` sent."""
    index: dict[int, dict[int, int]] = defaultdict(dict)  # code -> packet number -> index
    for packet in channel.sent:
        if packet.src != src:
            continue
        frame = decode(packet.payload, source=src, signer=signer)
        if isinstance(frame, DataFrame):
            index[frame.code][packet.number] = len(index[frame.code])
    copies: dict[int, int] = defaultdict(int)
    for _at, packet in channel.delivered:
        copies[packet.number] += 1
    lost_numbers = {p.number for p in channel.lost}
    dup_numbers = {p.number for p in channel.duplicated}
    out = {}
    for code, numbers in index.items():
        delivered = [i for n, i in numbers.items() if copies[n]]
        lo, hi = (min(delivered), max(delivered)) if delivered else (0, -1)
        lost = [i for n, i in numbers.items() if n in lost_numbers]
        out[code] = DataRecord(
            sent=len(numbers),
            lost=len(lost),
            duplicated=sum(1 for n in numbers if n in dup_numbers and copies[n] == 2),
            lost_in_span=sum(1 for i in lost if lo < i < hi),
            delivered_unique=len(delivered),
        )
    return out
