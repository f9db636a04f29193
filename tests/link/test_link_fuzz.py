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
from uavmesh.clock import ManualClock
from uavmesh.codec import compile_layout
from uavmesh.link import (
    AckFrame,
    BadFrame,
    DataFrame,
    HostnameFrame,
    LinkEndpoint,
    Outcome,
    ReceiverSession,
    SenderSession,
    Signer,
    SpecFrame,
    UnknownHostnameFrame,
    UnknownSensorFrame,
    decode,
    encode,
)
from uavmesh.link.frames import SENDER_FRAMES, SENSOR_CODES
from uavmesh.msgs import load_typestore

EXAMPLES = int(os.environ.get("UAVMESH_FUZZ_EXAMPLES", "2000"))
SOURCES = (0x0013A20040000001, 0x0013A20040000002, 0xFFFFFFFFFFFFFFFF, 0)
GROUND = 0x0013A200400000FF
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
    rng = random.Random(seed)
    alphabet = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_./-"

    def text() -> str:
        return "".join(rng.choice(alphabet) for _ in range(rng.choice((1, 2, 8, 64))))

    def type_name() -> str:
        return rng.choice(["environ_msgs/msg/Pth", "environ_msgs/msg/Wind", "std_msgs/msg/Bool",
                           "x/msg/Y", "nope/Nothing"])

    def frame() -> Any:
        code = rng.choice(SENSOR_CODES[:4] + SENSOR_CODES)
        kind = rng.randrange(6)
        if kind == 0:
            return SpecFrame(code, type_name(), text(), rng.randbytes(4))
        if kind == 1:
            return AckFrame(code)
        if kind == 2:
            return UnknownSensorFrame(code)
        if kind == 3:
            return HostnameFrame(text())
        if kind == 4:
            return UnknownHostnameFrame()
        size = rng.choice((0, 1, 5, 13, 14, 15, 60))
        return DataFrame(code, rng.randrange(256), rng.uniform(-1e9, 1e9), rng.randbytes(size))

    return [frame().encode() for _ in range(size)]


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


def node(signer: Signer | None) -> tuple[LinkEndpoint, ReceiverSession, ManualClock]:
    clock = ManualClock()
    receiver = ReceiverSession(TYPESTORE, clock, signer=signer, address=GROUND, max_sources=3)
    endpoint = LinkEndpoint(receiver, signer=signer)
    down = SenderSession("ground", clock, signer=signer, address=GROUND)
    down.add_sensor("plan", compile_layout(TYPESTORE, "uavmesh_msgs/msg/RollPlan", 256,
                                           down.trailer))
    endpoint.add_sender(SOURCES[0], down)
    return endpoint, receiver, clock


REPLY_KINDS = (AckFrame, UnknownSensorFrame, UnknownHostnameFrame, HostnameFrame, SpecFrame)


def run_stream(items: list[tuple[int, bytes, float]], signer: Signer | None) -> None:
    endpoint, receiver, clock = node(signer)
    outcomes: dict[int, Counter[Outcome]] = {}
    to_receiver: Counter[int] = Counter()
    for source, raw, dt in items:
        clock.advance(dt)
        wire = signer.sign(source, raw) if signer is not None else raw
        result = endpoint.receive(source, wire)
        assert isinstance(result.outcome, Outcome)
        if not isinstance(result.frame, SENDER_FRAMES):
            to_receiver[source] += 1
            outcomes.setdefault(source, Counter())[result.outcome] += 1
        for reply in result.replies:
            assert isinstance(decode(reply, source=GROUND, signer=signer), REPLY_KINDS)
        sample = result.sample
        assert (sample is not None) == (result.outcome is Outcome.SAMPLE)
        if sample is not None:
            assert len(sample.payload) == sample.layout.size
            assert set(sample.fields()) == set(sample.layout.fields)
            assert sample.hostname == receiver.hostname(source)
    stats = receiver.stats()
    assert len(stats) <= 3
    every = [*stats.values(), receiver.stranger_stats()]  # strangers hold the evicted, too
    # Exact: every frame and every bad frame is counted once, with state or without.
    assert sum(s.frames for s in every) == sum(to_receiver.values())
    assert sum(sum(s.bad.values()) for s in every) == sum(
        seen[Outcome.BAD] for seen in outcomes.values())
    for source_stats in every:
        assert source_stats.frames <= to_receiver.get(source_stats.address, source_stats.frames)
        retired = [source_stats.retired] if source_stats.retired is not None else []
        for code in [*source_stats.codes.values(), *retired]:
            assert code.drops >= 0 and code.samples <= code.frames
            assert code.samples + code.duplicates + sum(code.bad.values()) == code.frames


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
    endpoint, receiver, _clock = node(KEY)
    for source, raw, _dt in items:
        result = endpoint.receive(source, raw)
        assert result.sample is None and result.replies == ()
        if raw and len(raw) > 8:
            assert isinstance(result.frame, BadFrame)
    assert receiver.stats() == {}  # nothing verified: no source got state


def test_fuzz_target_reaches_samples() -> None:
    """The stream strategy is not vacuous: a plain registration sequence yields samples."""
    endpoint, _receiver, _clock = node(None)
    source = SOURCES[1]
    endpoint.receive(source, b"2,uav1")
    endpoint.receive(source, SpecFrame.for_layout(4, "pth", PTH).encode())
    result = endpoint.receive(source, DataFrame(4, 0, 1.0, bytes(PTH.size)).encode())
    assert result.outcome is Outcome.SAMPLE
    assert encode(AckFrame(4)) == b"0,\x04"
