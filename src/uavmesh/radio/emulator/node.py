"""The emulator's state of one virtual module: radio, host side (pty) and AT interface."""

from __future__ import annotations

import math
import random
from collections.abc import Iterable
from pathlib import Path

from uavmesh.radio.address import Address
from uavmesh.radio.emulator.airtime import AirSchedule
from uavmesh.radio.emulator.config import NodeInfo
from uavmesh.radio.emulator.counters import NodeCounters
from uavmesh.radio.emulator.model import Position
from uavmesh.radio.emulator.module import VirtualModule
from uavmesh.radio.frames import FrameParser

__all__ = ["MeshNode", "parse_position"]


class MeshNode:
    """One virtual module as the emulator sees it (internal to the emulator)."""

    def __init__(
        self,
        name: str,
        address: Address,
        position: Position,
        module: VirtualModule,
        rng: random.Random,
    ) -> None:
        self.name = name
        self.address = address
        self.position = position
        self.module = module
        self.rng = rng
        self.counters = NodeCounters()
        self.parser = FrameParser(module.api_mode)
        self.master: int | None = None
        self.device = ""
        self.link_path: Path | None = None
        self.host_present = False
        self.outbuf = bytearray()
        self.powered = True
        self.air = AirSchedule()
        self.routes: dict[Address, list[MeshNode]] = {}
        self.last_rssi = 0
        self.stats = {"GD": 0, "EA": 0, "TR": 0, "UA": 0, "ER": 0, "BC": 0}

    @property
    def busy_until(self) -> float:
        """Modelled time the radio is free again (after everything booked)."""
        return self.air.busy_until

    def rssi(self) -> int:
        return self.last_rssi

    def stat(self, key: str) -> int:
        return self.stats[key]

    def info(self) -> NodeInfo:
        port = str(self.link_path) if self.link_path is not None else self.device
        return NodeInfo(self.name, self.address, port, self.device, self.position)

    def reset_radio(self) -> None:
        """A power cycle or software reset: cached routes and queued AT changes are gone."""
        self.routes.clear()
        self.module.reset()


def parse_position(value: Iterable[float]) -> Position:
    """``(x, y)`` or ``(x, y, z)`` finite metres as a 3-D position (ValueError otherwise)."""
    coords = tuple(float(v) for v in value)
    if len(coords) == 2:
        coords = (*coords, 0.0)
    if len(coords) != 3 or not all(math.isfinite(c) for c in coords):
        raise ValueError(f"a position is 2 or 3 finite coordinates in metres, got {value!r}")
    return coords[0], coords[1], coords[2]
