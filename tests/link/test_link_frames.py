"""Frames of docs/wire-format.md: byte-exact encoding, strict never-raising decoding."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.link.link_strategies import frames, mutated
from uavmesh.link import (
    AckFrame,
    BadFrame,
    DataFrame,
    FrameError,
    HostnameFrame,
    Reason,
    SpecFrame,
    UnknownHostnameFrame,
    UnknownSensorFrame,
    decode,
    describe,
    encode,
)
from uavmesh.link.frames import SENSOR_CODES, format_address, is_sensor_code, json_value

DIGEST = bytes.fromhex("1a2b3c4d")


def test_sensor_codes_are_4_to_255_except_control() -> None:
    assert SENSOR_CODES[0] == 4 and SENSOR_CODES[-1] == 255
    assert len(SENSOR_CODES) == 252 - 4
    assert not any(is_sensor_code(c) for c in (0, 1, 2, 3, 48, 49, 50, 51, 256, -1))


@pytest.mark.parametrize(
    ("frame", "wire"),
    [
        (SpecFrame(4, "environ_msgs/msg/Pth", "pth", DIGEST),
         b"0,4,environ_msgs/msg/Pth,pth,1a2b3c4d"),
        (SpecFrame(255, "std_msgs/Float32", "a/b.c-d_e", bytes(4)),
         b"0,255,std_msgs/Float32,a/b.c-d_e,00000000"),
        (AckFrame(4), b"0,\x04"),
        (AckFrame(44), b"0,,"),  # code 44 is ',' and still an ack: 3 bytes
        (UnknownSensorFrame(200), b"1,\xc8"),
        (HostnameFrame("uav-1.fleet_a"), b"2,uav-1.fleet_a"),
        (UnknownHostnameFrame(), b"3"),
        (DataFrame(4, 7, 1234.5, b"\x01\x02"),
         b"\x04\x07" + struct.pack("<d", 1234.5) + b"\x01\x02"),
    ],
)
def test_design_wire_format(frame: object, wire: bytes) -> None:
    assert frame.encode() == wire  # type: ignore[attr-defined]
    assert decode(wire) == frame


def test_data_header_is_ten_bytes_code_seq_gps_le() -> None:
    raw = DataFrame(52, 255, -0.5, b"").encode()
    assert raw == bytes([52, 255]) + struct.pack("<d", -0.5)
    assert len(raw) == 10
    assert decode(raw) == DataFrame(52, 255, -0.5, b"")


def test_ack_and_spec_told_apart_by_length() -> None:
    assert isinstance(decode(b"0,\x34"), AckFrame)  # '4' as a raw byte: ack of code 52
    assert isinstance(decode(b"0,4,a/b,t,00000000"), SpecFrame)
    assert decode(b"0,4,").reason is Reason.MALFORMED  # type: ignore[union-attr]


LONG = "x" * 65


@pytest.mark.parametrize(
    ("raw", "reason"),
    [
        (b"", Reason.EMPTY),
        (b"\x00", Reason.RESERVED_CODE),
        (b"\x03\x00" + bytes(8), Reason.RESERVED_CODE),
        (b"0", Reason.SHORT),
        (b"0,", Reason.SHORT),
        (b"0;\x04", Reason.MALFORMED),
        (b"0,\x30", Reason.RESERVED_CODE),  # ack of code 48
        (b"0,\x03", Reason.RESERVED_CODE),
        (b"1", Reason.SHORT),
        (b"1,", Reason.SHORT),
        (b"1,\x04\x05", Reason.LONG),
        (b"1.\x04", Reason.MALFORMED),
        (b"1,\x33", Reason.RESERVED_CODE),
        (b"2", Reason.SHORT),
        (b"2x", Reason.MALFORMED),
        (b"2,", Reason.BAD_TEXT),
        (b"2,uav 1", Reason.BAD_TEXT),
        (b"2,uav,1", Reason.BAD_TEXT),
        (b"2,\xc3\xa9t\xc3\xa9", Reason.BAD_TEXT),
        (b"2,uav\n", Reason.BAD_TEXT),
        (b"2," + LONG.encode(), Reason.BAD_TEXT),
        (b"3\x00", Reason.LONG),
        (b"33", Reason.LONG),
        (b"0,4,environ_msgs/msg/Pth,pth", Reason.MALFORMED),
        (b"0,4,environ_msgs/msg/Pth,pth,1a2b3c4d,x", Reason.MALFORMED),
        (b"0,04,environ_msgs/msg/Pth,pth,1a2b3c4d", Reason.BAD_CODE),
        (b"0,+4,environ_msgs/msg/Pth,pth,1a2b3c4d", Reason.BAD_CODE),
        (b"0, 4,environ_msgs/msg/Pth,pth,1a2b3c4d", Reason.BAD_CODE),
        (b"0,256,environ_msgs/msg/Pth,pth,1a2b3c4d", Reason.BAD_CODE),
        (b"0,9999,environ_msgs/msg/Pth,pth,1a2b3c4d", Reason.BAD_CODE),
        (b"0,x,environ_msgs/msg/Pth,pth,1a2b3c4d", Reason.BAD_CODE),
        (b"0,48,environ_msgs/msg/Pth,pth,1a2b3c4d", Reason.RESERVED_CODE),
        (b"0,3,environ_msgs/msg/Pth,pth,1a2b3c4d", Reason.RESERVED_CODE),
        (b"0,4,environ msgs/Pth,pth,1a2b3c4d", Reason.BAD_TEXT),
        (b"0,4,Pth,pth,1a2b3c4d", Reason.BAD_TEXT),
        (b"0,4,a/b/c/d,pth,1a2b3c4d", Reason.BAD_TEXT),
        (b"0,4,environ_msgs/msg/Pth,,1a2b3c4d", Reason.BAD_TEXT),
        (b"0,4,environ_msgs/msg/Pth," + LONG.encode() + b",1a2b3c4d", Reason.BAD_TEXT),
        (b"0,4,environ_msgs/msg/Pth,p\xfft,1a2b3c4d", Reason.BAD_TEXT),
        (b"0,4,environ_msgs/msg/Pth,pth,1A2B3C4D", Reason.BAD_DIGEST),
        (b"0,4,environ_msgs/msg/Pth,pth,1a2b3c4", Reason.BAD_DIGEST),
        (b"0,4,environ_msgs/msg/Pth,pth,1a2b3c4d5", Reason.BAD_DIGEST),
        (b"0,4,environ_msgs/msg/Pth,pth,1a2b3c4g", Reason.BAD_DIGEST),
        (b"\x04", Reason.SHORT),
        (b"\x04\x00" + bytes(7), Reason.SHORT),
        (b"\x04\x00" + struct.pack("<d", float("nan")), Reason.BAD_TIME),
        (b"\xff\x00" + struct.pack("<d", float("-inf")) + b"xx", Reason.BAD_TIME),
    ],
)
def test_bad_frames_name_their_reason(raw: bytes, reason: Reason) -> None:
    result = decode(raw)
    assert isinstance(result, BadFrame), result
    assert result.reason is reason
    assert describe(result)["reason"] == str(reason)


def test_decode_accepts_bytearray_and_memoryview() -> None:
    assert decode(bytearray(b"0,\x04")) == AckFrame(4)
    assert decode(memoryview(b"2,uav1")) == HostnameFrame("uav1")


@pytest.mark.parametrize(
    "build",
    [
        lambda: SpecFrame(48, "a/b", "t", DIGEST),
        lambda: SpecFrame(4, "a/b", "t,u", DIGEST),
        lambda: SpecFrame(4, "a b/c", "t", DIGEST),
        lambda: SpecFrame(4, "a/b", "t", b"\x00\x01\x02"),
        lambda: SpecFrame(4, "a/b", "", DIGEST),
        lambda: AckFrame(3),
        lambda: AckFrame(256),
        lambda: AckFrame(True),
        lambda: UnknownSensorFrame(50),
        lambda: HostnameFrame("ünï"),
        lambda: HostnameFrame("x" * 65),
        lambda: DataFrame(4, 256, 0.0, b""),
        lambda: DataFrame(4, -1, 0.0, b""),
        lambda: DataFrame(4, 0, float("nan"), b""),
        lambda: DataFrame(4, 0, float("inf"), b""),
        lambda: DataFrame(4, 0, 0.0, "text"),  # type: ignore[arg-type]
        lambda: DataFrame(49, 0, 0.0, b""),
    ],
)
def test_invalid_frames_cannot_be_built(build: object) -> None:
    with pytest.raises(FrameError):
        build()  # type: ignore[operator]


def test_data_frame_gps_time_is_a_float() -> None:
    frame = DataFrame(4, 0, 12, b"")
    assert isinstance(frame.gps_time, float) and frame == decode(frame.encode())


def test_describe_json_keys(typestore: object) -> None:
    from uavmesh.codec import compile_layout

    layout = compile_layout(typestore, "environ_msgs/msg/Gas", 256)  # type: ignore[arg-type]
    payload = struct.pack(layout.fmt, 3, float("nan"))
    info = describe(DataFrame(4, 1, 2.5, payload), layout)
    assert info == {"kind": "data", "code": 4, "seq": 1, "gps_time": 2.5, "payload": payload.hex(),
                    "type": "environ_msgs/msg/Gas", "fields": {"sensor_id": 3, "ppm": "nan"}}
    assert describe(SpecFrame(4, "a/b", "t", DIGEST)) == {
        "kind": "spec", "code": 4, "type": "a/b", "topic": "t", "digest": "1a2b3c4d"}
    assert describe(AckFrame(9)) == {"kind": "ack", "code": 9}
    assert describe(UnknownSensorFrame(9)) == {"kind": "unknown_sensor", "code": 9}
    assert describe(HostnameFrame("h")) == {"kind": "hostname", "hostname": "h"}
    assert describe(UnknownHostnameFrame()) == {"kind": "unknown_hostname"}


def test_format_address() -> None:
    assert format_address(0x0013A20040A1B2C3) == "0013A20040A1B2C3"


def test_encode_with_signer_needs_source() -> None:
    from uavmesh.link import Signer

    with pytest.raises(FrameError):
        encode(AckFrame(4), signer=Signer(bytes(16)))


# -- properties ---------------------------------------------------------------------------


@given(frames)
def test_every_frame_round_trips(frame: object) -> None:
    raw = encode(frame)  # type: ignore[arg-type]
    assert decode(raw) == frame


@given(st.binary(max_size=300))
def test_decode_never_raises_and_is_canonical(raw: bytes) -> None:
    result = decode(raw)
    if not isinstance(result, BadFrame):
        assert result.encode() == raw  # strict: one byte string per frame


@given(mutated(frames.map(lambda f: f.encode())))
def test_decode_of_damaged_frames_never_raises(raw: bytes) -> None:
    result = decode(raw)
    if not isinstance(result, BadFrame):
        assert result.encode() == raw


@given(st.text(max_size=80))
def test_hostname_frames_from_any_text_never_raise(text: str) -> None:
    result = decode(b"2," + text.encode("utf-8", "surrogatepass"))
    assert isinstance(result, HostnameFrame | BadFrame)


@pytest.mark.parametrize(
    ("raw", "detail"),
    [
        (b"1", "unknown-sensor frame of 1 bytes"),
        (b"1,\x04\x05", "unknown-sensor frame of 4 bytes, expected 3"),
        (b"1,\x33", "unknown-sensor for code 51, not a sensor code"),
        (b"0,\x03", "ack for code 3, not a sensor code"),
    ],
)
def test_bad_control_frames_name_their_kind(raw: bytes, detail: str) -> None:
    result = decode(raw)
    assert isinstance(result, BadFrame) and result.detail == detail
    assert describe(result) == {"kind": "bad", "reason": str(result.reason), "detail": detail}


@pytest.mark.parametrize(
    ("value", "shown"),
    [(float("nan"), "nan"), (float("inf"), "inf"), (float("-inf"), "-inf"), (1.5, 1.5),
     (-0.0, -0.0), (7, 7), ("text", "text"), (None, None)],
)
def test_json_value_names_non_finite_floats_and_passes_the_rest(value: object,
                                                                shown: object) -> None:
    assert json_value(value) == shown


def test_bad_frame_text_is_reason_then_detail() -> None:
    assert str(BadFrame(Reason.SHORT, "3 bytes")) == "short: 3 bytes"
    assert str(BadFrame(Reason.EMPTY)) == "empty"
