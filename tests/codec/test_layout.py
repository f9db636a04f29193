import hashlib
import math
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from rosbags.typesys.base import Nodetype
from rosbags.typesys.store import Typestore

from uavmesh.codec import (
    HEADER_SIZE,
    CodecError,
    PackError,
    PayloadSizeError,
    compile_layout,
    field_default,
    payload_budget,
    stamp_from_gps,
)
from uavmesh.msgs import load_typestore

COV = [f"position_covariance[{i}]" for i in range(9)]


@pytest.fixture(scope="module")
def typestore() -> Typestore:
    return load_typestore()


def expected_digest(type_name: str, fields: list[str], fmt: str) -> str:
    text = type_name + "\n" + "\n".join(f"{n} {c}" for n, c in zip(fields, fmt[1:], strict=True))
    return hashlib.sha256(text.encode()).digest()[:4].hex()


def test_navsatfix(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "sensor_msgs/msg/NavSatFix")
    assert layout.fmt == "<bH" + "d" * 12 + "B"
    assert layout.fields == (
        "status.status",
        "status.service",
        "latitude",
        "longitude",
        "altitude",
        *COV,
        "position_covariance_type",
    )
    assert layout.size == 1 + 2 + 8 * 12 + 1 == 100
    assert layout.dropped == ("header.frame_id",)
    assert layout.transmit and not layout.truncated and layout.has_header
    assert layout.digest_hex == expected_digest(layout.type, list(layout.fields), layout.fmt)


def test_imu_fits_256(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "sensor_msgs/msg/Imu")
    # 4 + 9 + 3 + 9 + 3 + 9 = 37 float64 = 296 bytes > 246-byte budget: 30 fit.
    assert layout.fmt == "<" + "d" * 30
    assert layout.size == 240
    assert len(layout.fields) == 30
    assert layout.truncated
    assert layout.fields[-1] == "linear_acceleration_covariance[1]"
    assert layout.dropped[1:] == tuple(f"linear_acceleration_covariance[{i}]" for i in range(2, 9))


def test_imu_truncated_for_xbee3(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "sensor_msgs/msg/Imu", max_payload=73)
    assert layout.size <= 73 - HEADER_SIZE
    assert layout.size == 56  # 7 float64; an 8th would need 64 > 63
    assert layout.fields == (
        "orientation.x",
        "orientation.y",
        "orientation.z",
        "orientation.w",
        "orientation_covariance[0]",
        "orientation_covariance[1]",
        "orientation_covariance[2]",
    )
    assert layout.truncated


def test_truncation_stops_at_last_whole_field(typestore: Typestore) -> None:
    # NavSatFix: b H d... ; budget 73-10-8 (signed) = 55 -> 3 + 6*8 = 51, next d would make 59.
    layout = compile_layout(typestore, "sensor_msgs/msg/NavSatFix", max_payload=73, trailer=8)
    assert layout.size == 51
    assert layout.fields[-1] == "position_covariance[2]"
    assert "position_covariance_type" in layout.dropped


def test_time_reference(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "sensor_msgs/msg/TimeReference")
    assert layout.fmt == "<iI"
    assert layout.fields == ("time_ref.sec", "time_ref.nanosec")
    assert layout.dropped == ("header.frame_id", "source")


@pytest.mark.parametrize(
    ("type_name", "fmt", "fields"),
    [
        ("environ_msgs/msg/Pth", "<Hfff", ("serial", "pressure", "temperature", "humidity")),
        ("environ_msgs/msg/Wind", "<ffff", ("u", "v", "w", "airspeed")),
        ("environ_msgs/msg/Gas", "<Bf", ("sensor_id", "ppm")),
    ],
)
def test_bundled_layouts(
    typestore: Typestore, type_name: str, fmt: str, fields: tuple[str, ...]
) -> None:
    layout = compile_layout(typestore, type_name)
    assert (layout.fmt, layout.fields) == (fmt, fields)
    assert layout.size == struct.calcsize(fmt)
    assert layout.digest_hex == expected_digest(type_name, list(fields), fmt)
    assert len(layout.digest) == 4


def test_pth_digest_is_pinned(typestore: Typestore) -> None:
    # Both ends compute it; pinning catches an accidental change of the canonical text.
    text = "environ_msgs/msg/Pth\nserial H\npressure f\ntemperature f\nhumidity f"
    assert (
        compile_layout(typestore, "environ_msgs/msg/Pth").digest
        == hashlib.sha256(text.encode()).digest()[:4]
    )


def test_nested_header_is_not_elided(tmp_path: Path) -> None:
    (tmp_path / "lab_msgs" / "msg").mkdir(parents=True)
    (tmp_path / "lab_msgs" / "msg" / "Pair.msg").write_text(
        "int8 first\nstd_msgs/Header header\nstd_msgs/Header other\nstring[2] names\nint16[] dyn\n"
        "int16[<=4] bounded\nstring<=8 label\nbool[2] flags\n"
    )
    layout = compile_layout(load_typestore([tmp_path]), "lab_msgs/msg/Pair")
    assert layout.fields == (
        "first",
        "other.stamp.sec",
        "other.stamp.nanosec",
        "flags[0]",
        "flags[1]",
    )
    assert layout.fmt == "<biI??"
    assert layout.dropped == (
        "header.frame_id",
        "other.frame_id",
        "names[0]",
        "names[1]",
        "dyn",
        "bounded",
        "label",
    )


def test_dont_transmit_constant(tmp_path: Path) -> None:
    (tmp_path / "lab_msgs" / "msg").mkdir(parents=True)
    (tmp_path / "lab_msgs" / "msg" / "Secret.msg").write_text("uint8 DONT_TRANSMIT=0\nfloat32 x\n")
    layout = compile_layout(load_typestore([tmp_path]), "lab_msgs/msg/Secret")
    assert not layout.transmit
    assert layout.fields == ("x",)


def test_empty_after_dropping_is_not_transmitted(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "std_msgs/msg/String")
    assert layout.size == 0 and layout.fields == () and not layout.transmit
    assert layout.dropped == ("data",)


def test_budget_too_small_is_an_error(typestore: Typestore) -> None:
    with pytest.raises(CodecError, match="no room"):
        compile_layout(typestore, "environ_msgs/msg/Pth", max_payload=9)


def test_pack_unpack_rebuilds_header_from_gps_time(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "environ_msgs/msg/Pth")
    header = typestore.types["std_msgs/msg/Header"]
    stamp = typestore.types["builtin_interfaces/msg/Time"]
    pth = typestore.types["environ_msgs/msg/Pth"]
    msg = pth(header(stamp(7, 8), "probe"), 42, 1013.25, -5.5, 61.0)
    payload = layout.pack(msg)
    assert payload == struct.pack("<Hfff", 42, 1013.25, -5.5, 61.0)
    back = layout.unpack(payload, gps_time=1_400_000_000.25)
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (1_400_000_000, 250_000_000)
    assert back.header.frame_id == ""
    assert (back.serial, back.pressure, back.temperature, back.humidity) == (
        42,
        1013.25,
        -5.5,
        61.0,
    )
    assert layout.unpack_dict(payload) == {
        "serial": 42,
        "pressure": 1013.25,
        "temperature": -5.5,
        "humidity": 61.0,
    }


@pytest.mark.parametrize("gps_time", [12.9999999997, 0.9999999996])
def test_stamp_just_below_a_second_carries_into_sec(typestore: Typestore, gps_time: float) -> None:
    # Rounding to the nearest nanosecond can reach 1e9; a valid Time keeps nanosec < 1e9.
    layout = compile_layout(typestore, "environ_msgs/msg/Pth")
    payload = struct.pack("<Hfff", 1, 1000.0, 20.0, 50.0)
    whole = math.ceil(gps_time)
    for back in (layout.unpack(payload, gps_time), layout.unpack_from(payload, 0, gps_time)):
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == (whole, 0)


def test_unpack_truncated_fills_defaults(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "sensor_msgs/msg/Imu", max_payload=73)
    payload = struct.pack(layout.fmt, *range(1, 8))
    msg = layout.unpack(payload)
    assert msg.orientation.w == 4.0
    assert list(msg.orientation_covariance) == [5.0, 6.0, 7.0, 0, 0, 0, 0, 0, 0]
    assert msg.linear_acceleration.z == 0.0
    assert msg.orientation_covariance.dtype == np.float64


def test_wrong_payload_length_says_expected_and_got(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "environ_msgs/msg/Pth")
    with pytest.raises(PayloadSizeError, match="payload of 13 bytes, expected 14"):
        layout.unpack(b"\0" * 13)
    with pytest.raises(PayloadSizeError):
        layout.unpack_many([b"\0" * 14, b"\0" * 15])
    with pytest.raises(PayloadSizeError):
        layout.unpack_many(b"\0" * 15)


def test_pack_out_of_range_names_field(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "environ_msgs/msg/Gas")
    header = typestore.types["std_msgs/msg/Header"](
        typestore.types["builtin_interfaces/msg/Time"](0, 0), ""
    )
    msg = typestore.types["environ_msgs/msg/Gas"](header, 300, 1.0)
    with pytest.raises(PackError, match="sensor_id = 300"):
        layout.pack(msg)


def test_unpack_many_structured_array(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "environ_msgs/msg/Pth")
    rows = [struct.pack("<Hfff", i, 1000.0 + i, 20.0, 50.0) for i in range(5)]
    table = layout.unpack_many(rows)
    assert table.dtype.names == layout.fields
    assert list(table["serial"]) == [0, 1, 2, 3, 4]
    assert np.allclose(table["pressure"], [1000, 1001, 1002, 1003, 1004])
    assert np.array_equal(layout.unpack_many(b"".join(rows)), table)
    assert math.isclose(float(table["humidity"][3]), 50.0)


@pytest.mark.parametrize(
    ("gps_time", "stamp"),
    [
        (0.0, (0, 0)),
        (12.5, (12, 500_000_000)),
        (5.000000001, (5, 1)),
        (12.9999999997, (13, 0)),  # rounds up to a whole second: carried
        (12.9999999994, (12, 999_999_999)),
        (-0.25, (-1, 750_000_000)),
        (1_700_000_000.25, (1_700_000_000, 250_000_000)),
    ],
)
def test_stamp_from_gps_rounds_to_the_nanosecond(gps_time: float, stamp: tuple[int, int]) -> None:
    got = stamp_from_gps(gps_time)
    assert got == stamp and all(type(part) is int for part in got)


@given(st.floats(0.0, 2e9))
def test_stamp_from_gps_is_always_a_valid_time_close_to_the_input(gps_time: float) -> None:
    sec, nsec = stamp_from_gps(gps_time)
    assert 0 <= nsec < 1_000_000_000
    assert abs(sec + nsec * 1e-9 - gps_time) <= 5e-7


def test_every_unpacker_checks_the_length_and_says_expected_and_got(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "environ_msgs/msg/Pth")
    message = r"^environ_msgs/msg/Pth: payload of 13 bytes, expected 14$"
    for unpack in (layout.unpack, layout.unpack_values, layout.unpack_dict):
        with pytest.raises(PayloadSizeError, match=message) as refused:
            unpack(b"\0" * 13)
        assert (refused.value.expected, refused.value.got) == (14, 13)
    with pytest.raises(PayloadSizeError, match=message) as refused:
        layout.unpack_from(b"\0" * (HEADER_SIZE + 13), HEADER_SIZE)
    assert (refused.value.expected, refused.value.got) == (14, 13)
    with pytest.raises(PayloadSizeError, match=r"payload of 15 bytes, expected 14$"):
        layout.unpack_from(b"\0" * 15, 0)


def test_unpack_from_reads_the_payload_after_the_frame_header(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "sensor_msgs/msg/Imu")
    values = [float(i) / 7 for i in range(len(layout.fields))]
    payload = struct.pack(layout.fmt, *values)
    frame = b"\x07" * HEADER_SIZE + payload
    msg = layout.unpack_from(frame, HEADER_SIZE, gps_time=3.25)
    assert layout.values(msg) == layout.values(layout.unpack(payload, gps_time=3.25))
    assert list(msg.orientation_covariance) == values[4:13]  # viewed out of the frame
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (3, 250_000_000)
    assert layout.unpack_dict(payload) == dict(zip(layout.fields, values, strict=True))


def test_pack_error_says_which_field_does_not_fit_its_code(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "environ_msgs/msg/Pth")
    header = typestore.types["std_msgs/msg/Header"](
        typestore.types["builtin_interfaces/msg/Time"](0, 0), ""
    )
    msg = typestore.types["environ_msgs/msg/Pth"](header, 70000, 1.0, 2.0, 3.0)
    with pytest.raises(PackError) as refused:
        layout.pack(msg)
    assert str(refused.value).startswith(
        "environ_msgs/msg/Pth: field serial = 70000 does not fit 'H': "
    )
    assert "ushort format requires 0 <= number <= 65535" in str(refused.value)


def test_unpacked_sequences_are_empty_arrays_of_their_dtype_or_empty_lists(
    typestore: Typestore,
) -> None:
    scan_layout = compile_layout(typestore, "sensor_msgs/msg/LaserScan")
    scan = scan_layout.unpack(b"\0" * scan_layout.size, gps_time=1.0)
    assert "ranges" in scan_layout.dropped and "intensities" in scan_layout.dropped
    for values in (scan.ranges, scan.intensities):
        assert isinstance(values, np.ndarray) and values.dtype == np.dtype("<f4")
        assert values.shape == (0,)
    status_layout = compile_layout(typestore, "diagnostic_msgs/msg/DiagnosticStatus")
    status = status_layout.unpack(b"\x02")
    assert status.level == 2 and status.values == [] and status.name == ""


def test_fixed_arrays_of_messages_pack_each_element(tmp_path: Path) -> None:
    (tmp_path / "lab_msgs" / "msg").mkdir(parents=True)
    (tmp_path / "lab_msgs" / "msg" / "Corners.msg").write_text(
        "geometry_msgs/Point32[2] corners\nuint8[3] tags\nstring[1] notes\n"
        "geometry_msgs/Pose[1] pose\n"
    )
    typestore = load_typestore([tmp_path])
    layout = compile_layout(typestore, "lab_msgs/msg/Corners")
    assert layout.fields == (
        "corners[0].x", "corners[0].y", "corners[0].z",
        "corners[1].x", "corners[1].y", "corners[1].z",
        "tags[0]", "tags[1]", "tags[2]",
        "pose[0].position.x", "pose[0].position.y", "pose[0].position.z",
        "pose[0].orientation.x", "pose[0].orientation.y", "pose[0].orientation.z",
        "pose[0].orientation.w",
    )
    assert layout.fmt == "<ffffffBBBddddddd" and layout.dropped == ("notes[0]",)
    point = typestore.types["geometry_msgs/msg/Point32"]
    pose = field_default(typestore, (Nodetype.NAME, "geometry_msgs/msg/Pose"))
    pose.orientation.w = 1.0
    msg = typestore.types["lab_msgs/msg/Corners"](
        [point(1.0, 2.0, 3.0), point(4.0, 5.0, 6.0)], np.array([7, 8, 9], np.uint8), ["x"], [pose]
    )
    back = layout.unpack(layout.pack(msg))
    assert [(p.x, p.y, p.z) for p in back.corners] == [(1.0, 2.0, 3.0), (4.0, 5.0, 6.0)]
    assert list(back.tags) == [7, 8, 9] and back.tags.dtype == np.uint8
    assert back.notes == [""] and back.pose[0].orientation.w == 1.0


def test_the_default_budget_is_a_256_byte_payload_without_trailer(tmp_path: Path) -> None:
    (tmp_path / "lab_msgs" / "msg").mkdir(parents=True)
    (tmp_path / "lab_msgs" / "msg" / "Blob.msg").write_text("uint8[247] data\n")
    assert payload_budget(256) == 256 - HEADER_SIZE == 246
    assert payload_budget(256, 8) == 238
    layout = compile_layout(load_typestore([tmp_path]), "lab_msgs/msg/Blob")
    assert layout.size == 246 and layout.truncated and layout.dropped == ("data[246]",)


def test_unpack_many_checks_every_length_and_takes_one_byte_layouts(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "environ_msgs/msg/Pth")
    message = r"^environ_msgs/msg/Pth: payload of 15 bytes, expected 14$"
    with pytest.raises(PayloadSizeError, match=message):
        layout.unpack_many([b"\0" * 14, b"\0" * 15])
    with pytest.raises(PayloadSizeError, match=message):
        layout.unpack_many(b"\0" * 15)
    flag = compile_layout(typestore, "std_msgs/msg/Bool")
    assert list(flag.unpack_many(b"\x01\x00")["data"]) == [True, False]
    assert len(flag.unpack_many(b"")) == 0
    empty = compile_layout(typestore, "sensor_msgs/msg/JointState")  # only sequences: size 0
    assert empty.size == 0
    with pytest.raises(PayloadSizeError, match="payload of 0 bytes, expected 0"):
        empty.unpack_many(b"")


def test_a_budget_of_exactly_the_header_compiles_to_nothing(typestore: Typestore) -> None:
    layout = compile_layout(typestore, "environ_msgs/msg/Pth", max_payload=HEADER_SIZE)
    assert layout.size == 0 and layout.truncated and not layout.transmit
    assert layout.has_header is True
    assert compile_layout(typestore, "std_msgs/msg/Bool").has_header is False
    with pytest.raises(CodecError, match=r"^max payload 9 leaves no room for the 10-byte header$"):
        compile_layout(typestore, "environ_msgs/msg/Pth", max_payload=9)
    with pytest.raises(
        CodecError,
        match=r"^max payload 17 leaves no room for the 10-byte header and 8-byte trailer$",
    ):
        compile_layout(typestore, "environ_msgs/msg/Pth", max_payload=17, trailer=8)
