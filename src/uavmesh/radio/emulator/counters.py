"""Counters of the mesh emulator: per module, per directed link, per flow."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["FlowCounters", "LinkCounters", "MeshCounters", "NodeCounters"]


@dataclass
class NodeCounters:
    """Per-module counters (host side and radio side)."""

    frames_in: int = 0
    frames_out: int = 0
    bad_frames: int = 0  # bad checksum or impossible length
    garbage_bytes: int = 0
    unknown_frames: int = 0
    at_commands: int = 0
    tx_requests: int = 0
    broadcasts: int = 0
    tx_status: dict[int, int] = field(default_factory=dict)
    rx_unicast: int = 0
    rx_broadcast: int = 0
    rx_duplicates: int = 0
    relayed: int = 0
    queue_drops: int = 0  # packets this radio refused or dropped because its queue was full
    host_drops: int = 0  # frames for the host dropped: no host connected or host not reading


@dataclass
class LinkCounters:
    """Per directed radio link (MAC level)."""

    transmissions: int = 0  # MAC attempts (broadcast copies included)
    acked: int = 0  # unicast attempts that got a MAC ACK
    fades: int = 0  # packets lost to slow fading
    failures: int = 0  # unicast hops given up after all MAC retries
    frames: int = 0  # packets that crossed the link
    bytes: int = 0


@dataclass
class FlowCounters:
    """Per source/destination pair (end to end, unicast)."""

    sent: int = 0
    delivered: int = 0  # transmissions whose data reached the destination module
    lost: int = 0  # transmissions the link model lost (never reached the destination)
    duplicates: int = 0  # extra copies delivered by mesh retries
    mac_retries: int = 0


@dataclass
class MeshCounters:
    """Snapshot returned by :meth:`MeshEmulator.counters`."""

    nodes: dict[str, NodeCounters]
    links: dict[tuple[str, str], LinkCounters]
    flows: dict[tuple[str, str], FlowCounters]

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly form (tuple keys become ``"a->b"``)."""
        return {
            "nodes": {k: asdict(v) for k, v in self.nodes.items()},
            "links": {f"{a}->{b}": asdict(v) for (a, b), v in self.links.items()},
            "flows": {f"{a}->{b}": asdict(v) for (a, b), v in self.flows.items()},
        }

    def total_flow(self) -> FlowCounters:
        total = FlowCounters()
        for flow in self.flows.values():
            total.sent += flow.sent
            total.delivered += flow.delivered
            total.lost += flow.lost
            total.duplicates += flow.duplicates
            total.mac_retries += flow.mac_retries
        return total
