"""Counters of the :class:`~uavmesh.uav.transmitter.Transmitter` (what ``stats()`` returns)."""

from __future__ import annotations

from dataclasses import dataclass

from uavmesh.uav.queues import QueueStats


@dataclass(frozen=True)
class ChannelStats:
    topic: str
    type_name: str
    code: int
    acked: bool
    queue: QueueStats
    sent: int
    pack_errors: int


@dataclass(frozen=True)
class TransmitterStats:
    """Counters of a :class:`~uavmesh.uav.transmitter.Transmitter`."""

    channels: dict[str, ChannelStats]
    local_topics: dict[str, str]
    frames_sent: int
    send_failures: dict[str, int]
    radio_unavailable: int
    downlink_samples: int
    downlink_refused: int
    hostname_sends: int
    spec_sends: int
    ignored: int = 0
    """Frames from addresses other than the ground station."""
    data_payloads: int = 0
    """Radio payloads of data handed to the radio (each packs one or more samples)."""

    @property
    def data_sent(self) -> int:
        return sum(c.sent for c in self.channels.values())

    @property
    def dropped(self) -> int:
        return sum(c.queue.dropped for c in self.channels.values())
