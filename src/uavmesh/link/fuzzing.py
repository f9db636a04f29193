"""Fuzzing the ground's decoding path (endpoint -> verify -> decode -> receiver session).

Shared by the bounded hypothesis target (``tests/link/test_link_fuzz.py``) and the
million-frame run (``bench/fuzz_link.py``), so both feed the same kinds of frames to the same
node and hold it to the same counting rules: every frame counted once (with state, or as an
unregistered source), every bad frame once, and per code
``samples + duplicates + bad == frames``.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Any

from uavmesh.clock import ManualClock
from uavmesh.codec import Layout, compile_layout
from uavmesh.link.endpoint import LinkEndpoint
from uavmesh.link.frames import (
    SENSOR_CODES,
    AckFrame,
    DataFrame,
    Frame,
    HostnameFrame,
    SpecFrame,
    UnknownHostnameFrame,
    UnknownSensorFrame,
)
from uavmesh.link.receiver import ReceiverSession
from uavmesh.link.sender import SenderSession
from uavmesh.link.signing import Signer

__all__ = ["FUZZ_TYPES", "GROUND", "SOURCES", "FrameGenerator", "FuzzNode",
           "counter_mismatches", "fuzz_node"]

SOURCES = (0x0013A20040000001, 0x0013A20040000002, 0xFFFFFFFFFFFFFFFF, 0)
"""The fuzzed sources: two ordinary ones, broadcast and zero (the first is the usual one)."""
GROUND = 0x0013A200400000FF
FUZZ_TYPES = ("environ_msgs/msg/Pth", "environ_msgs/msg/Wind", "std_msgs/msg/Bool",
              "x/msg/Y", "nope/Nothing")
"""Type names a spec frame may claim: known ones and ones the typestore lacks."""
_ALPHABET = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_./-"
_DATA_SIZES = (0, 1, 5, 13, 14, 15, 60)


class FrameGenerator:
    """Well-formed frames of every kind, with arbitrary contents, from one seeded generator."""

    def __init__(self, rng: random.Random) -> None:
        self.rng = rng

    def text(self) -> str:
        return "".join(self.rng.choice(_ALPHABET) for _ in range(self.rng.choice((1, 2, 8, 64))))

    def frame(self) -> Frame:
        rng = self.rng
        code = rng.choice(SENSOR_CODES[:4] + SENSOR_CODES)
        kind = rng.randrange(6)
        if kind == 0:
            return SpecFrame(code, rng.choice(FUZZ_TYPES), self.text(), rng.randbytes(4))
        if kind == 1:
            return AckFrame(code)
        if kind == 2:
            return UnknownSensorFrame(code)
        if kind == 3:
            return HostnameFrame(rng.choice(("uav1", self.text())))
        if kind == 4:
            return UnknownHostnameFrame()
        return DataFrame(code, rng.randrange(256), rng.uniform(-1e9, 1e9),
                         rng.randbytes(rng.choice(_DATA_SIZES)))

    def registered_data(self, layout: Layout) -> DataFrame:
        """A data frame of the right size for ``layout`` under code 4 (the Pth spec's)."""
        return DataFrame(4, self.rng.randrange(256), self.rng.uniform(0, 1e3),
                         self.rng.randbytes(layout.size))


@dataclass(frozen=True)
class FuzzNode:
    endpoint: LinkEndpoint
    receiver: ReceiverSession
    clock: ManualClock


def fuzz_node(typestore: Any, signer: Signer | None) -> FuzzNode:
    """A ground node as the station runs it: receiver with room for 3 sources, and a
    downlink sender of plans to the first source (so replies and plans interleave)."""
    clock = ManualClock()
    receiver = ReceiverSession(typestore, clock, signer=signer, address=GROUND, max_sources=3)
    endpoint = LinkEndpoint(receiver, signer=signer)
    down = SenderSession("ground", clock, signer=signer, address=GROUND)
    down.add_sensor("plan", compile_layout(typestore, "uavmesh_msgs/msg/RollPlan", 256,
                                           down.trailer))
    endpoint.add_sender(SOURCES[0], down)
    return FuzzNode(endpoint, receiver, clock)


def counter_mismatches(receiver: ReceiverSession, to_receiver: dict[int, int],
                       bad: int) -> list[str]:
    """The counting rules the session broke after ``to_receiver`` frames per source reached
    it, ``bad`` of them refused as bad; empty when every rule holds."""
    every = [*receiver.stats().values(), receiver.stranger_stats()]  # strangers: the evicted
    broken = []
    if (counted := sum(s.frames for s in every)) != sum(to_receiver.values()):
        broken.append(f"{counted} frames counted, {sum(to_receiver.values())} received")
    if (counted_bad := sum(sum(s.bad.values()) for s in every)) != bad:
        broken.append(f"{counted_bad} bad frames counted, {bad} refused")
    for source in every:
        if source.frames > to_receiver.get(source.address, source.frames):
            broken.append(f"source {source.address:#x}: more frames counted than it sent")
        retired = [source.retired] if source.retired is not None else []
        for code in [*source.codes.values(), *retired]:
            if code.samples + code.duplicates + sum(code.bad.values()) != code.frames:
                broken.append(f"source {source.address:#x} code {code.code}: samples + duplicates"
                              " + bad != frames")
            if code.drops < 0 or code.samples > code.frames:
                broken.append(f"source {source.address:#x} code {code.code}: impossible counts")
    return broken
