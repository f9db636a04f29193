"""API frame encoding and the garbage-tolerant stream parser."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmesh.clock import ManualClock
from uavmesh.radio.frames import (
    ESCAPED_BYTES,
    START,
    FrameParser,
    checksum,
    encode_frame,
    escape,
)

frame_data = st.binary(min_size=1, max_size=300)
garbage = st.binary(max_size=40).map(lambda b: bytes(x for x in b if x != START))


def test_known_frame_mode1() -> None:
    # AT command "NP", frame id 1: 7E 00 04 08 01 4E 50 58
    assert encode_frame(bytes.fromhex("08014E50")) == bytes.fromhex("7E000408014E5058")


def test_escaping_known_bytes() -> None:
    assert escape(bytes([0x7E, 0x7D, 0x11, 0x13, 0x42])) == bytes(
        [0x7D, 0x5E, 0x7D, 0x5D, 0x7D, 0x31, 0x7D, 0x33, 0x42]
    )


@given(frame_data)
def test_checksum_makes_sum_ff(data: bytes) -> None:
    assert (sum(data) + checksum(data)) & 0xFF == 0xFF


@given(frame_data)
def test_escaped_frame_has_no_special_bytes_after_start(data: bytes) -> None:
    raw = encode_frame(data, 2)
    assert raw[0] == START
    assert not any(b in ESCAPED_BYTES - {0x7D} for b in raw[1:])


@pytest.mark.parametrize("mode", [1, 2])
@settings(max_examples=60, deadline=None)
@given(
    frames=st.lists(frame_data, min_size=1, max_size=6),
    junk=st.lists(garbage, min_size=7, max_size=7),
    chunk=st.integers(min_value=1, max_value=64),
)
def test_roundtrip_through_garbage_in_chunks(
    mode: int, frames: list[bytes], junk: list[bytes], chunk: int
) -> None:
    stream = b"".join(j + encode_frame(f, mode) for j, f in zip(junk, frames, strict=False))
    stream += junk[-1]
    parser = FrameParser(mode, idle_timeout=None)
    out: list[bytes] = []
    for i in range(0, len(stream), chunk):
        out += parser.feed(stream[i : i + chunk])
    assert out == frames
    assert parser.stats.frames == len(frames)


@pytest.mark.parametrize("mode", [1, 2])
def test_bad_checksum_is_counted_and_parser_resyncs(mode: int) -> None:
    good = encode_frame(b"\x08\x01NP", mode)
    bad = bytearray(encode_frame(b"\x08\x02NI", mode))
    bad[-1] ^= 0xFF
    parser = FrameParser(mode)
    assert parser.feed(bytes(bad) + good) == [b"\x08\x01NP"]
    assert parser.stats.bad_checksum == 1


def test_mode1_frame_hidden_in_garbage_with_start_bytes_is_found() -> None:
    good = encode_frame(b"\x10\x01" + bytes(12) + b"payload")
    # A fake start with a long length swallows the real frame; the parser must back off.
    junk = b"\x7e\x00\x30" + b"\x01" * 5
    parser = FrameParser(1)
    out = parser.feed(junk + good + b"\x00" * 64)
    assert out == [b"\x10\x01" + bytes(12) + b"payload"]
    assert parser.stats.bad_checksum >= 1


def test_mode2_unescaped_start_cuts_frame_short() -> None:
    good = encode_frame(b"\x08\x01NP", 2)
    parser = FrameParser(2)
    assert parser.feed(b"\x7e\x00\x10\x08" + good) == [b"\x08\x01NP"]
    assert parser.stats.aborted == 1


def test_impossible_length_is_garbage() -> None:
    good = encode_frame(b"\x08\x01NP")
    parser = FrameParser(1, max_length=100)
    assert parser.feed(b"\x7e\xff\xff" + good) == [b"\x08\x01NP"]
    assert parser.stats.bad_length == 1


def test_idle_partial_frame_is_dropped() -> None:
    clock = ManualClock(0.0)
    parser = FrameParser(1, idle_timeout=0.5, clock=clock)
    assert parser.feed(b"\x7e\x00\x20\x10") == []
    clock.set(2.0)
    assert parser.feed(encode_frame(b"\x08\x01NP")) == [b"\x08\x01NP"]
    assert parser.stats.aborted == 1


def test_escape_split_across_feeds() -> None:
    raw = encode_frame(b"\x10\x7e\x7d\x11\x13", 2)
    parser = FrameParser(2)
    out: list[bytes] = []
    for b in raw:
        out += parser.feed(bytes([b]))
    assert out == [b"\x10\x7e\x7d\x11\x13"]


def test_encode_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        encode_frame(b"")
    with pytest.raises(ValueError):
        encode_frame(b"\x08", 3)
    with pytest.raises(ValueError):
        FrameParser(0)
