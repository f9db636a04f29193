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


# -- exact texts: what a refused frame or field says, and where -----------------------------


@pytest.mark.parametrize(
    ("raw", "detail"),
    [
        (b"\x02", "byte 0 is 2, reserved"),
        (b"3\x00", "unknown-hostname frame of 2 bytes, expected 1"),
        (b"0", "ack/spec frame of 1 bytes"),
        (b"0;\x04", "ack/spec frame: byte 1 is 0x3b, expected ','"),  # byte 2 is 0x04
        (b"1.\x04", "unknown-sensor frame: byte 1 is 0x2e, expected ','"),
        (b"0,4,a/b,p\xfft,1a2b3c4d", "spec is not ASCII"),
        (b"0,4,a/b,t,1a2b3c4d,x", "spec has 5 fields, expected 4"),
        (b"0,123456789,a/b,t,1a2b3c4d", "spec code '12345678' is not a decimal 4-255"),
        (b"0,48,a/b,t,1a2b3c4d", "spec for code 48, not a sensor code"),
        (b"0,4,Pth,t,1a2b3c4d", "spec type 'Pth' is not a type name"),
        (b"0,4,a/b,,1a2b3c4d", "spec topic '' is not valid"),
        (b"0,4,a/b,t,0123456789abcdef01",
         "spec digest '0123456789abcdef' is not 8 lower-case hex"),
        (b"2", "hostname frame of 1 byte"),
        (b"2x", "hostname frame: byte 1 is 0x78, expected ','"),
        (b"2,\xc3\xa9", "hostname is not ASCII"),
        (b"2,uav 1", "hostname 'uav 1' is not valid"),
        (b"\x04\x00" + struct.pack("<d", float("inf")), "data frame GPS time is inf"),
    ],
)
def test_bad_frames_say_what_and_where(raw: bytes, detail: str) -> None:
    result = decode(raw)
    assert isinstance(result, BadFrame) and result.detail == detail


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: AckFrame(3), r"^3 is not a sensor code \(4-255 except 48-51\)$"),
        (lambda: AckFrame(4.0), r"^4\.0 is not a sensor code \(4-255 except 48-51\)$"),
        (lambda: UnknownSensorFrame("4"), r"^'4' is not a sensor code \(4-255 except 48-51\)$"),
        (lambda: AckFrame(True), r"^True is not a sensor code \(4-255 except 48-51\)$"),
        (lambda: SpecFrame(4, "a b/c", "t", DIGEST), r"^type 'a b/c' is not a ROS 2 type name$"),
        (lambda: SpecFrame(4, "a/b", "t,u", DIGEST),
         r"^topic 't,u' must match \[A-Za-z0-9_\./-\]\{1,64\}$"),
        (lambda: SpecFrame(4, "a/b", "t", b"\x00\x01\x02"),
         r"^digest must be 4 bytes, got b'\\x00\\x01\\x02'$"),
        (lambda: HostnameFrame("uav 1"),
         r"^hostname 'uav 1' must match \[A-Za-z0-9_\./-\]\{1,64\}$"),
        (lambda: DataFrame(4, 256, 0.0, b""), r"^seq 256 must be an integer in 0-255$"),
        (lambda: DataFrame(4, True, 0.0, b""), r"^seq True must be an integer in 0-255$"),
        (lambda: DataFrame(4, 7.0, 0.0, b""), r"^seq 7\.0 must be an integer in 0-255$"),
        (lambda: DataFrame(4, 0, True, b""), r"^GPS time True must be a number of seconds$"),
        (lambda: DataFrame(4, 0, "1.0", b""), r"^GPS time '1\.0' must be a number of seconds$"),
        (lambda: DataFrame(4, 0, float("nan"), b""), r"^GPS time nan must be finite$"),
        (lambda: DataFrame(4, 0, 0.0, "text"), r"^payload must be bytes$"),
    ],
)
def test_invalid_fields_are_named_exactly(build: object, message: str) -> None:
    with pytest.raises(FrameError, match=message):
        build()  # type: ignore[operator]


def test_type_names_up_to_128_characters_are_valid() -> None:
    from uavmesh.link.frames import MAX_TYPE, valid_type_name

    name = "p/" + "T" * (MAX_TYPE - 2)
    assert len(name) == 128 and valid_type_name(name)
    assert SpecFrame(4, name, "t", DIGEST).type_name == name
    assert not valid_type_name(name + "x")


def test_signing_without_an_address_is_refused_with_its_reason() -> None:
    from uavmesh.link import Signer

    signer = Signer(bytes(16))
    with pytest.raises(FrameError,
                       match=r"^signing needs the sender's own 64-bit address \(source\)$"):
        encode(AckFrame(4), signer=signer)
    with pytest.raises(FrameError,
                       match=r"^verifying a signature needs the radio's source address$"):
        decode(b"0,\x04" + bytes(8), signer=signer)
