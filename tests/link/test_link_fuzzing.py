"""The fuzzing helpers themselves: the counting rules catch a miscount, frames are valid."""

from __future__ import annotations

import random

from uavmesh.codec import compile_layout
from uavmesh.link import BadFrame, HostnameFrame, ReceiverSession, SpecFrame, decode
from uavmesh.link.fuzzing import SOURCES, FrameGenerator, counter_mismatches, fuzz_node
from uavmesh.msgs import load_typestore

TYPESTORE = load_typestore()


def registered_node_after(frames: int) -> tuple[ReceiverSession, dict[int, int]]:
    node = fuzz_node(TYPESTORE, None)
    layout = compile_layout(TYPESTORE, "environ_msgs/msg/Pth", 256)
    generator = FrameGenerator(random.Random(1))
    source = SOURCES[1]
    node.endpoint.receive(source, HostnameFrame("uav1").encode())
    node.endpoint.receive(source, SpecFrame.for_layout(4, "pth", layout).encode())
    for _ in range(frames):
        node.endpoint.receive(source, generator.registered_data(layout).encode())
    return node.receiver, {source: frames + 2}


def test_exact_counts_break_no_rule() -> None:
    receiver, sent = registered_node_after(5)
    assert counter_mismatches(receiver, sent, bad=0) == []


def test_a_miscount_is_reported() -> None:
    receiver, sent = registered_node_after(5)
    source = next(iter(sent))
    broken = counter_mismatches(receiver, {source: sent[source] + 1}, bad=1)
    assert len(broken) == 2
    assert "frames counted" in broken[0] and "bad frames counted" in broken[1]


def test_generated_frames_decode_as_frames() -> None:
    generator = FrameGenerator(random.Random(7))
    for _ in range(200):
        assert not isinstance(decode(generator.frame().encode()), BadFrame)
