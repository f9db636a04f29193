"""Settings of the mesh emulator and what a host sees of a node."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import quote

from uavmesh.radio.address import Address
from uavmesh.radio.emulator.model import LinkModel, Position

__all__ = ["EmulatorConfig", "NodeInfo"]


@dataclass(frozen=True)
class EmulatorConfig:
    """Settings of a :class:`MeshEmulator` (defaults: sub-GHz XBee-PRO DigiMesh)."""

    link: LinkModel = field(default_factory=LinkModel)
    #: ``NP``: maximum RF payload (256 sub-GHz XBee-PRO; 73 emulates an XBee 3 at 2.4 GHz).
    max_payload: int = 256
    #: ``AP`` of new modules: 1 (API) or 2 (API with escaping).
    api_mode: int = 1
    #: Seed of all randomness; ``None`` picks one (see :attr:`MeshEmulator.seed`).
    seed: int | None = None
    #: Modelled delays are divided by this (simulated time runs this much faster).
    time_scale: float = 1.0
    #: Wall-clock floor between a frame from the host and any reply it causes (>= 1 ms:
    #: digi-xbee misses replies that come back before it waits for them; 2 ms is about
    #: what a real module on a 115200 baud UART needs to answer an AT command).
    min_latency_s: float = 0.002
    #: Wall-clock floor for answers to local AT commands (0x08/0x09). Larger than
    #: ``min_latency_s`` because digi-xbee's synchronous AT calls (``open()`` sends about ten)
    #: stall for their whole timeout when an answer beats them, and a busy Python process can
    #: hold the sending thread off for a few milliseconds (the GIL switch interval is 5 ms).
    at_latency_s: float = 0.005
    #: Modelled time a module takes to process a frame from its host.
    processing_s: float = 0.001
    #: ``RR``, ``MR``, ``NH``, ``MT`` of new modules.
    mac_retries: int = 10
    mesh_retries: int = 1
    max_hops: int = 7
    broadcast_transmissions: int = 3
    #: ``HV`` and ``VR`` (XBee-PRO 900HP DigiMesh; an XBee 3 would be 0x4241 and 0x300B).
    hardware_version: int = 0x2341
    firmware_version: int = 0x8075
    #: Modelled seconds of queued transmissions a module's radio holds; beyond that a frame
    #: from the host gets status 0x32 (resource error) and a relay drops what it would forward.
    tx_queue_s: float = 1.0
    #: Bytes held for a host that does not read before frames are dropped.
    host_buffer_bytes: int = 1 << 20

    def __post_init__(self) -> None:
        if not 1 <= self.max_payload <= 1500:
            raise ValueError("max_payload must be in [1, 1500]")
        if self.api_mode not in (1, 2):
            raise ValueError("api_mode must be 1 or 2")
        if not self.time_scale > 0 or not math.isfinite(self.time_scale):
            raise ValueError("time_scale must be a positive number")
        if self.min_latency_s < 0.001 or self.at_latency_s < 0.001:
            raise ValueError(
                "min_latency_s and at_latency_s must be >= 0.001 (digi-xbee misses instant replies)"
            )
        if self.processing_s < 0:
            raise ValueError("processing_s must be >= 0")
        if not self.tx_queue_s > 0:
            raise ValueError("tx_queue_s must be > 0")
        if not 0 <= self.mac_retries <= 0xF:
            raise ValueError("mac_retries must be in [0, 15]")
        if not 0 <= self.mesh_retries <= 7:
            raise ValueError("mesh_retries must be in [0, 7]")
        if not 1 <= self.max_hops <= 0x20:
            raise ValueError("max_hops must be in [1, 32]")
        if not 0 <= self.broadcast_transmissions <= 0xF:
            raise ValueError("broadcast_transmissions must be in [0, 15]")


@dataclass(frozen=True)
class NodeInfo:
    """A virtual module as a host sees it."""

    name: str
    address: Address
    #: Path a host opens: the symlink in ``link_dir`` if there is one, else ``device``.
    port: str
    #: The pseudo-terminal slave (``/dev/pts/N``); changes when the node is re-plugged.
    device: str
    position: Position

    @property
    def url(self) -> str:
        """``emulator://PORT``: open it with :func:`uavmesh.radio.open_transport`."""
        return f"emulator://{quote(self.port, safe='/')}"

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "address": str(self.address),
            "port": self.port,
            "device": self.device,
            "position": list(self.position),
        }
