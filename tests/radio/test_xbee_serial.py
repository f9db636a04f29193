"""The XBee driver's serial port reads a plain API frame whole, as digi-xbee reads it byte by
byte: the same frame for the same bytes, None for a truncated one. On a real pseudo-terminal."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
from digi.xbee.models.mode import OperatingMode
from digi.xbee.serial import XBeeSerialPort
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmesh.radio.frames import API_ESCAPED, API_PLAIN, encode_frame
from uavmesh.radio.xbee import _serial_port_class

READ_TIMEOUT_S = 0.3


@pytest.fixture
def pty() -> Iterator[tuple[int, Any]]:
    """(the master's fd, our serial port on the slave)."""
    master, slave = os.openpty()
    port = _serial_port_class()(9600, os.ttyname(slave), READ_TIMEOUT_S, 1.0,
                                lambda *_: None)
    port.open()
    try:
        yield master, port
    finally:
        port.close()
        os.close(slave)
        os.close(master)


def test_a_frame_after_noise_is_read_whole(pty: tuple[int, Any]) -> None:
    master, port = pty
    frame = encode_frame(bytes([0x90]) + bytes(range(40)), API_PLAIN)
    os.write(master, b"\x00\x13noise" + frame)
    assert port.wait_for_frame(OperatingMode.API_MODE) == bytearray(frame)


def test_a_frame_written_in_pieces_is_read_whole(pty: tuple[int, Any]) -> None:
    master, port = pty
    frame = encode_frame(bytes([0x8B, 1, 0xFF, 0xFE, 0, 0, 0]), API_PLAIN)

    def write_slowly() -> None:
        for piece in (frame[:2], frame[2:5], frame[5:]):
            os.write(master, piece)
            time.sleep(0.05)  # well inside the read timeout

    writer = threading.Thread(target=write_slowly)
    writer.start()
    assert port.wait_for_frame(OperatingMode.API_MODE) == bytearray(frame)
    writer.join()


def test_a_truncated_frame_times_out_and_the_next_one_is_read(pty: tuple[int, Any]) -> None:
    master, port = pty
    os.write(master, bytes([0x7E, 0x00, 0x0A, 0x90, 0x01]))  # 10 bytes promised, 2 sent
    assert port.wait_for_frame(OperatingMode.API_MODE) is None
    frame = encode_frame(bytes([0x90, 7, 7]), API_PLAIN)
    os.write(master, frame)
    assert port.wait_for_frame(OperatingMode.API_MODE) == bytearray(frame)


@settings(max_examples=40, deadline=None)
@given(data=st.binary(min_size=1, max_size=120), noise=st.binary(max_size=8),
       escaped=st.booleans())
def test_the_same_frame_as_digi_xbees_own_reader(data: bytes, noise: bytes,
                                                 escaped: bool) -> None:
    mode = OperatingMode.ESCAPED_API_MODE if escaped else OperatingMode.API_MODE
    frame = encode_frame(data, API_ESCAPED if escaped else API_PLAIN)
    noise = noise.replace(b"\x7e", b"")
    got = []
    for cls in (_serial_port_class(), XBeeSerialPort):
        master, slave = os.openpty()
        args = (9600, os.ttyname(slave))
        port = cls(*args, READ_TIMEOUT_S, 1.0, lambda *_: None) if cls is not XBeeSerialPort \
            else cls(*args, timeout=READ_TIMEOUT_S)
        port.open()
        try:
            os.write(master, noise + frame)
            got.append(port.wait_for_frame(mode))
        finally:
            port.close()
            os.close(slave)
            os.close(master)
    assert got[0] == got[1] and got[0] is not None
