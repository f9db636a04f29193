"""XBee API frames: encoding (API mode 1 and 2) and a stream parser robust to garbage.

A frame on the wire is ``0x7E | length (2 bytes, big-endian) | frame data | checksum`` where
*frame data* starts with the frame type and ``checksum = 0xFF - (sum(frame data) & 0xFF)``.
In API mode 2 ("escaped") every byte after the start delimiter that is 0x7E, 0x7D, 0x11 or
0x13 is sent as ``0x7D, byte ^ 0x20``.

This module only moves frame data; it knows nothing about what the frames mean.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from uavmesh.clock import Clock, MonotonicClock

__all__ = [
    "API_ESCAPED",
    "API_PLAIN",
    "ESCAPE",
    "ESCAPED_BYTES",
    "START",
    "FrameParser",
    "ParserStats",
    "checksum",
    "encode_frame",
    "escape",
]

_log = logging.getLogger(__name__)

START = 0x7E
ESCAPE = 0x7D
XON = 0x11
XOFF = 0x13
ESCAPED_BYTES = frozenset((START, ESCAPE, XON, XOFF))

API_PLAIN = 1
API_ESCAPED = 2

#: Largest frame-data length the parser accepts; a longer length field is garbage.
DEFAULT_MAX_LENGTH = 2048


def checksum(frame_data: bytes) -> int:
    """The XBee API checksum of ``frame_data``."""
    return 0xFF - (sum(frame_data) & 0xFF)


def escape(data: bytes) -> bytes:
    """Escape ``data`` for API mode 2 (every byte of a frame except the start delimiter)."""
    if not any(b in ESCAPED_BYTES for b in data):
        return bytes(data)
    out = bytearray()
    for b in data:
        if b in ESCAPED_BYTES:
            out.append(ESCAPE)
            out.append(b ^ 0x20)
        else:
            out.append(b)
    return bytes(out)


def encode_frame(frame_data: bytes, api_mode: int = API_PLAIN) -> bytes:
    """Wrap ``frame_data`` (frame type first) into a complete API frame."""
    if not frame_data:
        raise ValueError("frame data must contain at least the frame type")
    if len(frame_data) > 0xFFFF:
        raise ValueError("frame data longer than 65535 bytes")
    body = len(frame_data).to_bytes(2, "big") + bytes(frame_data) + bytes((checksum(frame_data),))
    if api_mode == API_ESCAPED:
        body = escape(body)
    elif api_mode != API_PLAIN:
        raise ValueError(f"API mode must be 1 or 2, got {api_mode}")
    return bytes((START,)) + body


@dataclass
class ParserStats:
    """What a :class:`FrameParser` threw away."""

    frames: int = 0
    bad_checksum: int = 0
    bad_length: int = 0
    discarded_bytes: int = 0
    aborted: int = 0  # a new start delimiter (mode 2) or an idle timeout cut a frame short


class FrameParser:
    """Incremental parser: feed it bytes, get complete, checksum-verified frame data back.

    Garbage is skipped by hunting for the next start delimiter; a frame with a bad checksum
    or an impossible length is dropped and the search resumes just after its delimiter, so
    a real frame hidden inside garbage is still found. In API mode 2 an unescaped 0x7E always
    starts a new frame. A partial frame older than ``idle_timeout`` seconds is dropped when
    new bytes arrive (a real module's UART does the same).
    """

    def __init__(
        self,
        api_mode: int = API_PLAIN,
        *,
        max_length: int = DEFAULT_MAX_LENGTH,
        idle_timeout: float | None = 0.5,
        clock: Clock | None = None,
    ) -> None:
        self.api_mode = api_mode
        self.max_length = max_length
        self.idle_timeout = idle_timeout
        self.stats = ParserStats()
        self._clock = clock if clock is not None else MonotonicClock()
        self._buf = bytearray()  # raw bytes (still escaped in mode 2)
        self._last = 0.0

    @property
    def api_mode(self) -> int:
        return self._api_mode

    @api_mode.setter
    def api_mode(self, mode: int) -> None:
        if mode not in (API_PLAIN, API_ESCAPED):
            raise ValueError(f"API mode must be 1 or 2, got {mode}")
        self._api_mode = mode

    def reset(self) -> None:
        """Forget any partial frame."""
        if self._buf:
            self.stats.discarded_bytes += len(self._buf)
        self._buf.clear()

    def feed(self, data: bytes) -> list[bytes]:
        """Add ``data``; return the frame data of every frame completed by it."""
        now = self._clock.now()
        if self._buf and self.idle_timeout is not None and now - self._last > self.idle_timeout:
            self.stats.aborted += 1
            self.reset()
        self._last = now
        self._buf += data
        if self._api_mode == API_PLAIN:
            return self._parse_plain()
        return self._parse_escaped()

    # -- mode 1 -----------------------------------------------------------------------------
    def _parse_plain(self) -> list[bytes]:
        out: list[bytes] = []
        buf = self._buf
        pos = 0
        n = len(buf)
        while True:
            start = buf.find(START, pos)
            if start < 0:
                self.stats.discarded_bytes += n - pos
                pos = n
                break
            self.stats.discarded_bytes += start - pos
            pos = start
            if n - pos < 3:
                break
            length = buf[pos + 1] << 8 | buf[pos + 2]
            if length == 0 or length > self.max_length:
                self.stats.bad_length += 1
                self.stats.discarded_bytes += 1
                pos += 1
                continue
            end = pos + 3 + length + 1
            if n < end:
                break
            data = bytes(buf[pos + 3 : end - 1])
            if (sum(data) + buf[end - 1]) & 0xFF != 0xFF:
                self.stats.bad_checksum += 1
                self.stats.discarded_bytes += 1
                pos += 1
                continue
            out.append(data)
            self.stats.frames += 1
            pos = end
        del buf[:pos]
        return out

    # -- mode 2 -----------------------------------------------------------------------------
    def _parse_escaped(self) -> list[bytes]:
        out: list[bytes] = []
        buf = self._buf
        pos = 0
        n = len(buf)
        while True:
            start = buf.find(START, pos)
            if start < 0:
                self.stats.discarded_bytes += n - pos
                pos = n
                break
            self.stats.discarded_bytes += start - pos
            pos = start
            # Unescape after the delimiter until we have length + data + checksum.
            body = bytearray()
            i = pos + 1
            need: int | None = None
            restart_at: int | None = None
            complete = False
            while i < n:
                b = buf[i]
                if b == START:  # unescaped delimiter: the current frame was cut short
                    restart_at = i
                    break
                if b == ESCAPE:
                    if i + 1 >= n:
                        break  # wait for the escaped byte
                    b = buf[i + 1] ^ 0x20
                    i += 2
                else:
                    i += 1
                body.append(b)
                if need is None and len(body) == 2:
                    length = body[0] << 8 | body[1]
                    if length == 0 or length > self.max_length:
                        self.stats.bad_length += 1
                        restart_at = pos + 1
                        break
                    need = 2 + length + 1
                if need is not None and len(body) == need:
                    complete = True
                    break
            if restart_at is not None:
                if complete is False and restart_at != pos + 1:
                    self.stats.aborted += 1
                self.stats.discarded_bytes += restart_at - pos
                pos = restart_at
                continue
            if not complete:
                break  # keep the partial frame for the next feed
            data = bytes(body[2:-1])
            if (sum(data) + body[-1]) & 0xFF != 0xFF:
                self.stats.bad_checksum += 1
                self.stats.discarded_bytes += 1
                pos += 1
                continue
            out.append(data)
            self.stats.frames += 1
            pos = i
        del buf[:pos]
        return out
