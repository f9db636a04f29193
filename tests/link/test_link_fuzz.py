"""Fuzz target: the ground-side decoding path (endpoint -> verify -> decode -> session).

Bounded for CI: a fixed number of inputs (``UAVMESH_FUZZ_EXAMPLES``, default 2000), no
deadline. Each input is a sequence of payloads from a few sources, mixing arbitrary bytes,
damaged valid frames and valid frames, so the session really reaches its registered states.
"""

from __future__ import annotations

import os
import random
from collections import Counter
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.link.link_strategies import mutated
from uavmesh.codec import compile_layout
from uavmesh.link import (
    AckFrame,
    BadFrame,
    DataFrame,
    HostnameFrame,
    Outcome,
    Signer,
    SpecFrame,
    UnknownHostnameFrame,
    UnknownSensorFrame,
    decode,
    encode,
)
from uavmesh.link.frames import SENDER_FRAMES
from uavmesh.link.fuzzing import GROUND, SOURCES, FrameGenerator, FuzzNode, counter_mismatches
from uavmesh.link.fuzzing import fuzz_node as _fuzz_node
from uavmesh.msgs import load_typestore

EXAMPLES = int(os.environ.get("UAVMESH_FUZZ_EXAMPLES", "2000"))
TYPESTORE = load_typestore()
PTH = compile_layout(TYPESTORE, "environ_msgs/msg/Pth", 256)
PTH_SIGNED = compile_layout(TYPESTORE, "environ_msgs/msg/Pth", 256, 8)
KEY = Signer(bytes(range(16)))


def valid_stream(layout: Any) -> st.SearchStrategy[bytes]:
    """Frames a real UAV would send: hostname, the Pth spec, data of the right size."""
    return st.one_of(
        st.just(HostnameFrame("uav1").encode()),
        st.just(SpecFrame.for_layout(4, "pth", layout).encode()),
        st.builds(lambda seq, t, p: DataFrame(4, seq, t, p).encode(), st.integers(0, 255),
                  st.floats(0, 1e3), st.binary(min_size=layout.size, max_size=layout.size)),
    )


def frame_pool(seed: int = 2022, size: int = 400) -> list[bytes]:
    """Valid frames of every kind, built once from a seeded generator: drawing from a pool is
    far cheaper than regex-driven strategies, so the fixed budget goes into the session."""
    generator = FrameGenerator(random.Random(seed))
    return [generator.frame().encode() for _ in range(size)]


POOL = frame_pool()


def payloads(layout: Any) -> st.SearchStrategy[bytes]:
    valid = valid_stream(layout)
    pool = st.sampled_from(POOL)
    return st.one_of(st.binary(max_size=80), valid, mutated(valid), pool, mutated(pool))


@st.composite
def stream(draw: st.DrawFn, layout: Any) -> list[tuple[int, bytes, float]]:
    """Up to 16 payloads, mostly from one source; half the time that source registered first,
    so data frames meet a live registration (seq accounting, duplicates, bad lengths)."""
    sources = st.sampled_from((SOURCES[0],) * 4 + SOURCES)
    items = draw(st.lists(st.tuples(sources, payloads(layout), st.floats(0, 2)), max_size=16))
    if draw(st.booleans()):
        preamble = [HostnameFrame("uav1").encode(),
                    SpecFrame.for_layout(4, "pth", layout).encode()]
        items = [(SOURCES[0], raw, 0.0) for raw in preamble] + items
    return items


def fuzz_node(signer: Signer | None) -> FuzzNode:
    return _fuzz_node(TYPESTORE, signer)


REPLY_KINDS = (AckFrame, UnknownSensorFrame, UnknownHostnameFrame, HostnameFrame, SpecFrame)


def run_stream(items: list[tuple[int, bytes, float]], signer: Signer | None) -> None:
    node = fuzz_node(signer)
    endpoint, receiver, clock = node.endpoint, node.receiver, node.clock
    bad = 0
    to_receiver: Counter[int] = Counter()
    for source, raw, dt in items:
        clock.advance(dt)
        wire = signer.sign(source, raw) if signer is not None else raw
        result = endpoint.receive(source, wire)
        assert isinstance(result.outcome, Outcome)
        if not isinstance(result.frame, SENDER_FRAMES):
            to_receiver[source] += 1
            bad += result.outcome is Outcome.BAD
        for reply in result.replies:
            assert isinstance(decode(reply, source=GROUND, signer=signer), REPLY_KINDS)
        sample = result.sample
        assert (sample is not None) == (result.outcome is Outcome.SAMPLE)
        if sample is not None:
            assert len(sample.payload) == sample.layout.size
            assert set(sample.fields()) == set(sample.layout.fields)
            assert sample.hostname == receiver.hostname(source)
    assert len(receiver.stats()) <= 3
    assert counter_mismatches(receiver, to_receiver, bad) == []


@pytest.mark.slow
@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(stream(PTH))
def test_fuzz_ground_decoding_path(items: list[tuple[int, bytes, float]]) -> None:
    run_stream(items, None)


@pytest.mark.slow
@settings(max_examples=EXAMPLES // 4, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(stream(PTH_SIGNED), st.booleans())
def test_fuzz_signed_ground_decoding_path(
    items: list[tuple[int, bytes, float]], sign: bool
) -> None:
    """Signed: genuine frames (signed here) reach the session; unsigned bytes never do."""
    if sign:
        run_stream(items, KEY)
        return
    node = fuzz_node(KEY)
    endpoint, receiver = node.endpoint, node.receiver
    for source, raw, _dt in items:
        result = endpoint.receive(source, raw)
        assert result.sample is None and result.replies == ()
        if raw and len(raw) > 8:
            assert isinstance(result.frame, BadFrame)
    assert receiver.stats() == {}  # nothing verified: no source got state


def test_fuzz_target_reaches_samples() -> None:
    """The stream strategy is not vacuous: a plain registration sequence yields samples."""
    endpoint = fuzz_node(None).endpoint
    source = SOURCES[1]
    endpoint.receive(source, b"2,uav1")
    endpoint.receive(source, SpecFrame.for_layout(4, "pth", PTH).encode())
    result = endpoint.receive(source, DataFrame(4, 0, 1.0, bytes(PTH.size)).encode())
    assert result.outcome is Outcome.SAMPLE
    assert encode(AckFrame(4)) == b"0,\x04"
