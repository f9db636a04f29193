"""pack -> unpack round trips, bit-exact, for every transmittable type in the typestore."""

from __future__ import annotations

import struct
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rosbags.typesys.store import Typestore

from tests.codec.strategies import message
from uavmesh.codec import Layout, compile_layout
from uavmesh.msgs import load_typestore

TYPESTORE = load_typestore()
LAYOUTS = {name: compile_layout(TYPESTORE, name) for name in sorted(TYPESTORE.fielddefs)}
TRANSMITTABLE = [name for name, layout in LAYOUTS.items() if layout.transmit]


def test_typestore_has_many_transmittable_types() -> None:
    assert len(TRANSMITTABLE) > 50
    assert "environ_msgs/msg/Pth" in TRANSMITTABLE


def bits(code: str, value: Any) -> bytes:
    return struct.pack("<" + code, value)


def check_roundtrip(typestore: Typestore, layout: Layout, msg: Any, gps_time: float) -> None:
    payload = layout.pack(msg)
    assert len(payload) == layout.size
    back = layout.unpack(payload, gps_time=gps_time)
    assert layout.pack(back) == payload  # bit-exact, NaN payloads included
    for code, sent, got in zip(layout.codes, layout.values(msg), layout.values(back), strict=True):
        assert bits(code, sent) == bits(code, got)
    row = layout.unpack_many([payload])[0]
    for name, code, sent in zip(layout.fields, layout.codes, layout.values(msg), strict=True):
        assert bits(code, row[name].item()) == bits(code, sent)
    if layout.has_header:
        stamp = back.header.stamp
        assert abs(stamp.sec + stamp.nanosec * 1e-9 - gps_time) < 1e-6
        assert 0 <= stamp.nanosec < 1_000_000_000


@pytest.mark.parametrize("type_name", TRANSMITTABLE)
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), gps_time=st.floats(0, 2e9))
def test_roundtrip_every_type(type_name: str, data: st.DataObject, gps_time: float) -> None:
    msg = data.draw(message(TYPESTORE, type_name))
    check_roundtrip(TYPESTORE, LAYOUTS[type_name], msg, gps_time)


@pytest.mark.parametrize("max_payload", [73, 100])
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_roundtrip_truncated_imu(max_payload: int, data: st.DataObject) -> None:
    layout = compile_layout(TYPESTORE, "sensor_msgs/msg/Imu", max_payload=max_payload)
    check_roundtrip(TYPESTORE, layout, data.draw(message(TYPESTORE, "sensor_msgs/msg/Imu")), 12.5)
