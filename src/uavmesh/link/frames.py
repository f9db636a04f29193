"""The six frames that cross the radio (docs/wire-format.md): build, encode, decode them exactly.

Byte 0 says what a frame is. ``0x30``-``0x33`` (ASCII ``'0'``-``'3'``) start control frames;
``0``-``3`` are reserved; every other value is the sensor code of a data frame.

=================  ===============================================  ==================
frame              bytes                                            class
=================  ===============================================  ==================
spec               ``0,<code>,<type>,<topic>,<digest hex>``         :class:`SpecFrame`
ack                ``0,`` + code (1 raw byte), exactly 3 bytes      :class:`AckFrame`
unknown sensor     ``1,`` + code (1 raw byte), exactly 3 bytes      :class:`UnknownSensorFrame`
hostname           ``2,<hostname>``                                 :class:`HostnameFrame`
unknown hostname   ``3``                                            :class:`UnknownHostnameFrame`
data               code u8, seq u8, GPS time f64 LE, packed fields  :class:`DataFrame`
=================  ===============================================  ==================

Frames are frozen dataclasses that validate their fields when built, so a frame object is
always encodable. :func:`decode` never raises on bytes: it returns a frame or a
:class:`BadFrame` naming the reason. Decoding is strict and canonical: every accepted byte
string re-encodes to itself (no leading zeros in codes, lower-case digests, ASCII only).
"""

from __future__ import annotations

import math
import re
import struct
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Any, ClassVar

from uavmesh.codec import HEADER_SIZE
from uavmesh.link.errors import FrameError

if TYPE_CHECKING:
    from uavmesh.codec import Layout
    from uavmesh.link.signing import Signer

SPEC_OR_ACK = 0x30  # '0'
UNKNOWN_SENSOR = 0x31  # '1'
HOSTNAME = 0x32  # '2'
UNKNOWN_HOSTNAME = 0x33  # '3'
CONTROL_CODES = frozenset((SPEC_OR_ACK, UNKNOWN_SENSOR, HOSTNAME, UNKNOWN_HOSTNAME))
SENSOR_CODES: tuple[int, ...] = tuple(c for c in range(4, 256) if c not in CONTROL_CODES)
"""Every code a sensor may use: 4-255 except 48-51, in the order sessions assign them."""

MAX_TEXT = 64
"""Longest hostname or topic."""
MAX_TYPE = 128
"""Longest message type name."""

_TEXT_RE = re.compile(r"[A-Za-z0-9_./-]{1,64}")
_TYPE_RE = re.compile(r"[A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z][A-Za-z0-9_]*){1,2}")
_CODE_RE = re.compile(r"[1-9][0-9]{0,2}")
_DIGEST_RE = re.compile(r"[0-9a-f]{8}")
_DATA_HEADER = struct.Struct("<BBd")
assert _DATA_HEADER.size == HEADER_SIZE


class Reason(StrEnum):
    """Why bytes are not a valid frame. Values are the strings logs and JSON show."""

    EMPTY = "empty"
    SHORT = "short"
    LONG = "long"
    MALFORMED = "malformed"
    RESERVED_CODE = "reserved code"
    BAD_CODE = "bad code"
    BAD_TEXT = "bad text"
    BAD_DIGEST = "bad digest"
    BAD_TIME = "bad time"
    BAD_SIGNATURE = "bad signature"
    # Found by a session, not by the frame decoder:
    BAD_LENGTH = "bad length"
    REPLAYED = "replayed"
    STALE = "stale"  # signed data older than the session's max_age
    AHEAD = "ahead"  # signed data more than max_ahead ahead of the receive time


def is_sensor_code(code: int) -> bool:
    """Whether ``code`` may name a sensor (4-255 except 48-51)."""
    return 4 <= code <= 255 and code not in CONTROL_CODES


def valid_text(text: str) -> bool:
    """Whether ``text`` is a valid hostname or topic: ``[A-Za-z0-9_./-]{1,64}``."""
    return _TEXT_RE.fullmatch(text) is not None


def valid_type_name(name: str) -> bool:
    """Whether ``name`` looks like a ROS 2 type name (``pkg/msg/Type`` or ``pkg/Type``)."""
    return len(name) <= MAX_TYPE and _TYPE_RE.fullmatch(name) is not None


def format_address(address: int) -> str:
    """A 64-bit radio address as XBee prints it: 16 upper-case hex digits."""
    return f"{address:016X}"


def _check_code(code: int) -> None:
    if not isinstance(code, int) or isinstance(code, bool) or not is_sensor_code(code):
        raise FrameError(f"{code!r} is not a sensor code (4-255 except 48-51)")


def _check_text(what: str, text: str) -> None:
    if not isinstance(text, str) or not valid_text(text):
        raise FrameError(f"{what} {text!r} must match [A-Za-z0-9_./-]{{1,{MAX_TEXT}}}")


@dataclass(frozen=True)
class SpecFrame:
    """UAV -> ground: code ``code`` carries ``type_name`` on ``topic`` with layout ``digest``."""

    kind: ClassVar[str] = "spec"
    code: int
    type_name: str
    topic: str
    digest: bytes

    def __post_init__(self) -> None:
        _check_code(self.code)
        if not isinstance(self.type_name, str) or not valid_type_name(self.type_name):
            raise FrameError(f"type {self.type_name!r} is not a ROS 2 type name")
        _check_text("topic", self.topic)
        if not isinstance(self.digest, bytes) or len(self.digest) != 4:
            raise FrameError(f"digest must be 4 bytes, got {self.digest!r}")

    @classmethod
    def for_layout(cls, code: int, topic: str, layout: Layout) -> SpecFrame:
        """The spec announcing ``layout`` on ``topic`` under ``code``."""
        return cls(code, layout.type, topic, layout.digest)

    @property
    def digest_hex(self) -> str:
        return self.digest.hex()

    def encode(self) -> bytes:
        text = f"{self.code},{self.type_name},{self.topic},{self.digest.hex()}"
        return b"0," + text.encode("ascii")


@dataclass(frozen=True)
class AckFrame:
    """Ground -> UAV: the spec of ``code`` is registered; data may flow."""

    kind: ClassVar[str] = "ack"
    code: int

    def __post_init__(self) -> None:
        _check_code(self.code)

    def encode(self) -> bytes:
        return bytes((SPEC_OR_ACK, 0x2C, self.code))


@dataclass(frozen=True)
class UnknownSensorFrame:
    """Ground -> UAV: data came for ``code``, which the ground does not know: re-send its spec."""

    kind: ClassVar[str] = "unknown_sensor"
    code: int

    def __post_init__(self) -> None:
        _check_code(self.code)

    def encode(self) -> bytes:
        return bytes((UNKNOWN_SENSOR, 0x2C, self.code))


@dataclass(frozen=True)
class HostnameFrame:
    """UAV -> ground: the sender's hostname."""

    kind: ClassVar[str] = "hostname"
    hostname: str

    def __post_init__(self) -> None:
        _check_text("hostname", self.hostname)

    def encode(self) -> bytes:
        return b"2," + self.hostname.encode("ascii")


@dataclass(frozen=True)
class UnknownHostnameFrame:
    """Ground -> UAV: the ground does not know the sender's address: re-send the hostname."""

    kind: ClassVar[str] = "unknown_hostname"

    def encode(self) -> bytes:
        return b"3"


@dataclass(frozen=True)
class DataFrame:
    """One sample: ``code``, ``seq`` (per code, wraps at 256), GPS time, packed fields."""

    kind: ClassVar[str] = "data"
    code: int
    seq: int
    gps_time: float
    payload: bytes

    def __post_init__(self) -> None:
        _check_code(self.code)
        if not isinstance(self.seq, int) or isinstance(self.seq, bool) or not 0 <= self.seq <= 255:
            raise FrameError(f"seq {self.seq!r} must be an integer in 0-255")
        gps_time = self.gps_time
        if isinstance(gps_time, bool) or not isinstance(gps_time, float | int):
            raise FrameError(f"GPS time {gps_time!r} must be a number of seconds")
        if not math.isfinite(gps_time):
            raise FrameError(f"GPS time {gps_time!r} must be finite")
        object.__setattr__(self, "gps_time", float(gps_time))
        if not isinstance(self.payload, bytes):
            raise FrameError("payload must be bytes")

    def encode(self) -> bytes:
        return _DATA_HEADER.pack(self.code, self.seq, self.gps_time) + self.payload


@dataclass(frozen=True)
class BadFrame:
    """Bytes that are not a valid frame; ``reason`` is counted, ``detail`` is for logs."""

    kind: ClassVar[str] = "bad"
    reason: Reason
    detail: str = ""

    def __str__(self) -> str:
        return f"{self.reason}: {self.detail}" if self.detail else str(self.reason)


Frame = SpecFrame | AckFrame | UnknownSensorFrame | HostnameFrame | UnknownHostnameFrame | DataFrame
"""Any valid frame."""

SENDER_FRAMES = (AckFrame, UnknownSensorFrame, UnknownHostnameFrame)
"""Frames answering a sender (the UAV role): an endpoint routes these to its sender session."""
RECEIVER_FRAMES = (SpecFrame, HostnameFrame, DataFrame)
"""Frames a sender emits: an endpoint routes these (and bad frames) to its receiver session."""


def encode(frame: Frame, *, source: int | None = None, signer: Signer | None = None) -> bytes:
    """The bytes of ``frame``; with ``signer``, plus the 8-byte tag over ``source`` (our own)."""
    raw = frame.encode()
    if signer is None:
        return raw
    if source is None:
        raise FrameError("signing needs the sender's own 64-bit address (source)")
    return signer.sign(source, raw)


def decode(
    raw: bytes | bytearray | memoryview, *, source: int | None = None, signer: Signer | None = None
) -> Frame | BadFrame:
    """Decode bytes from the air; never raises on their content.

    With ``signer``, the last 8 bytes must be the tag of ``source`` (the radio's source
    address) and the frame, else the result is ``BadFrame(Reason.BAD_SIGNATURE)``.
    """
    data = raw if isinstance(raw, bytes) else bytes(raw)
    if not data:
        return BadFrame(Reason.EMPTY)
    if signer is not None:
        if source is None:
            raise FrameError("verifying a signature needs the radio's source address")
        body = signer.verify(source, data)
        if body is None:
            return BadFrame(Reason.BAD_SIGNATURE, f"{len(data)}-byte frame, tag does not verify")
        data = body
    return _decode_plain(data)


def _decode_plain(data: bytes) -> Frame | BadFrame:
    first = data[0]
    if first < 4:
        return BadFrame(Reason.RESERVED_CODE, f"byte 0 is {first}, reserved")
    if first == SPEC_OR_ACK:
        return _decode_zero(data)
    if first == UNKNOWN_SENSOR:
        return _decode_unknown_sensor(data)
    if first == HOSTNAME:
        return _decode_hostname(data)
    if first == UNKNOWN_HOSTNAME:
        if len(data) == 1:
            return UnknownHostnameFrame()
        return BadFrame(Reason.LONG, f"unknown-hostname frame of {len(data)} bytes, expected 1")
    return _decode_data(data)


def _control_prefix(data: bytes, what: str) -> BadFrame | None:
    if len(data) < 3:
        return BadFrame(Reason.SHORT, f"{what} frame of {len(data)} bytes")
    if data[1] != 0x2C:
        return BadFrame(Reason.MALFORMED, f"{what} frame: byte 1 is {data[1]:#04x}, expected ','")
    return None


def _raw_code(code: int, what: str) -> BadFrame | None:
    if is_sensor_code(code):
        return None
    return BadFrame(Reason.RESERVED_CODE, f"{what} for code {code}, not a sensor code")


def _decode_zero(data: bytes) -> Frame | BadFrame:
    bad = _control_prefix(data, "ack/spec")
    if bad is not None:
        return bad
    if len(data) == 3:
        return _raw_code(data[2], "ack") or AckFrame(data[2])
    return _decode_spec(data[2:])


def _decode_unknown_sensor(data: bytes) -> Frame | BadFrame:
    bad = _control_prefix(data, "unknown-sensor")
    if bad is not None:
        return bad
    if len(data) > 3:
        return BadFrame(Reason.LONG, f"unknown-sensor frame of {len(data)} bytes, expected 3")
    return _raw_code(data[2], "unknown-sensor") or UnknownSensorFrame(data[2])


def _ascii(body: bytes, what: str) -> str | BadFrame:
    if not body.isascii():
        return BadFrame(Reason.BAD_TEXT, f"{what} is not ASCII")
    return body.decode("ascii")


def _decode_spec(body: bytes) -> Frame | BadFrame:
    text = _ascii(body, "spec")
    if isinstance(text, BadFrame):
        return text
    parts = text.split(",")
    if len(parts) != 4:
        return BadFrame(Reason.MALFORMED, f"spec has {len(parts)} fields, expected 4")
    code_text, type_name, topic, digest = parts
    if _CODE_RE.fullmatch(code_text) is None or int(code_text) > 255:
        return BadFrame(Reason.BAD_CODE, f"spec code {code_text[:8]!r} is not a decimal 4-255")
    code = int(code_text)
    if not is_sensor_code(code):
        return BadFrame(Reason.RESERVED_CODE, f"spec for code {code}, not a sensor code")
    if not valid_type_name(type_name):
        return BadFrame(Reason.BAD_TEXT, f"spec type {type_name[:MAX_TYPE]!r} is not a type name")
    if not valid_text(topic):
        return BadFrame(Reason.BAD_TEXT, f"spec topic {topic[:MAX_TEXT]!r} is not valid")
    if _DIGEST_RE.fullmatch(digest) is None:
        return BadFrame(Reason.BAD_DIGEST, f"spec digest {digest[:16]!r} is not 8 lower-case hex")
    return SpecFrame(code, type_name, topic, bytes.fromhex(digest))


def _decode_hostname(data: bytes) -> Frame | BadFrame:
    if len(data) < 2:
        return BadFrame(Reason.SHORT, "hostname frame of 1 byte")
    if data[1] != 0x2C:
        return BadFrame(Reason.MALFORMED, f"hostname frame: byte 1 is {data[1]:#04x}, expected ','")
    text = _ascii(data[2:], "hostname")
    if isinstance(text, BadFrame):
        return text
    if not valid_text(text):
        return BadFrame(Reason.BAD_TEXT, f"hostname {text[:MAX_TEXT]!r} is not valid")
    return HostnameFrame(text)


def _decode_data(data: bytes) -> Frame | BadFrame:
    if len(data) < HEADER_SIZE:
        detail = f"data frame of {len(data)} bytes, header needs {HEADER_SIZE}"
        return BadFrame(Reason.SHORT, detail)
    code, seq, gps_time = _DATA_HEADER.unpack_from(data)
    if not math.isfinite(gps_time):
        return BadFrame(Reason.BAD_TIME, f"data frame GPS time is {gps_time}")
    return DataFrame(code, seq, gps_time, data[HEADER_SIZE:])


def json_value(value: Any) -> Any:
    """``value`` safe for strict JSON: non-finite floats become ``"nan"``, ``"inf"``, ``"-inf"``."""
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def describe(frame: Frame | BadFrame, layout: Layout | None = None) -> dict[str, Any]:
    """A JSON-ready dict: ``kind`` then the frame's fields (``fields`` for data with a layout).

    Raises :class:`~uavmesh.codec.PayloadSizeError` when ``layout`` does not fit the payload.
    """
    out: dict[str, Any] = {"kind": frame.kind}
    if isinstance(frame, BadFrame):
        out.update(reason=str(frame.reason), detail=frame.detail)
    elif isinstance(frame, SpecFrame):
        out.update(code=frame.code, type=frame.type_name, topic=frame.topic)
        out.update(digest=frame.digest_hex)
    elif isinstance(frame, AckFrame | UnknownSensorFrame):
        out.update(code=frame.code)
    elif isinstance(frame, HostnameFrame):
        out.update(hostname=frame.hostname)
    elif isinstance(frame, DataFrame):
        out.update(code=frame.code, seq=frame.seq, gps_time=frame.gps_time)
        out.update(payload=frame.payload.hex())
        if layout is not None:
            fields = layout.unpack_dict(frame.payload)
            out.update(type=layout.type, fields={k: json_value(v) for k, v in fields.items()})
    return out
