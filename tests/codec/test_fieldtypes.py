"""Default field values: one definition for the codec, the on-board runtime and the scaffold."""

from typing import Any

import numpy as np
import pytest
from rosbags.typesys.base import Nodetype
from rosbags.typesys.store import Typestore

from uavmesh.codec import field_default, primitive_default, primitive_dtype
from uavmesh.msgs import load_typestore


@pytest.fixture(scope="module")
def typestore() -> Typestore:
    return load_typestore()


def fields_of(typestore: Typestore, type_name: str) -> dict[str, Any]:
    return dict(typestore.fielddefs[type_name][1])


@pytest.mark.parametrize(
    ("base", "default"),
    [("string", ""), ("wstring", ""), ("bool", False), ("float32", 0.0), ("float64", 0.0),
     ("uint8", 0), ("int64", 0), ("char", 0)],
)
def test_primitive_defaults(base: str, default: object) -> None:
    value = primitive_default(base)
    assert value == default and type(value) is type(default)


def test_primitive_dtypes_only_for_arrays_of_fixed_size_primitives(typestore: Typestore) -> None:
    pose = fields_of(typestore, "geometry_msgs/msg/PoseWithCovariance")
    joints = fields_of(typestore, "sensor_msgs/msg/JointState")
    assert primitive_dtype(pose["covariance"]) == "<f8"
    assert primitive_dtype(joints["position"]) == "<f8"
    assert primitive_dtype(joints["name"]) is None  # strings
    assert primitive_dtype(pose["pose"]) is None  # a nested message
    assert primitive_dtype((Nodetype.BASE, ("float32", 0))) is None  # not an array


def test_a_nested_message_defaults_every_field(typestore: Typestore) -> None:
    value = field_default(typestore, (Nodetype.NAME, "geometry_msgs/msg/PoseWithCovariance"))
    assert isinstance(value, typestore.types["geometry_msgs/msg/PoseWithCovariance"])
    assert value.pose.position.x == 0.0 and value.pose.orientation.w == 0.0
    assert value.covariance.dtype == np.dtype("<f8") and value.covariance.shape == (36,)
    assert not value.covariance.any()


def test_sequences_default_empty(typestore: Typestore) -> None:
    joints = fields_of(typestore, "sensor_msgs/msg/JointState")
    status = fields_of(typestore, "diagnostic_msgs/msg/DiagnosticStatus")
    position = field_default(typestore, joints["position"])
    assert isinstance(position, np.ndarray) and position.shape == (0,)
    assert field_default(typestore, joints["name"]) == []
    assert field_default(typestore, status["values"]) == []


def test_arrays_of_strings_and_messages_are_lists_of_defaults(typestore: Typestore) -> None:
    strings = (Nodetype.ARRAY, ((Nodetype.BASE, ("string", 0)), 3))
    assert field_default(typestore, strings) == ["", "", ""]
    point_array = (Nodetype.ARRAY, ((Nodetype.NAME, "geometry_msgs/msg/Point"), 2))
    points = field_default(typestore, point_array)
    assert [p.x for p in points] == [0.0, 0.0] and points[0] is not points[1]


def test_every_default_is_fresh(typestore: Typestore) -> None:
    desc = fields_of(typestore, "geometry_msgs/msg/PoseWithCovariance")["covariance"]
    first, second = field_default(typestore, desc), field_default(typestore, desc)
    first[0] = 1.0
    assert second[0] == 0.0


def test_bounded_sequences_default_empty_too() -> None:
    ints = (Nodetype.SEQUENCE, ((Nodetype.BASE, ("int32", 0)), 5))
    names = (Nodetype.SEQUENCE, ((Nodetype.BASE, ("string", 0)), 3))
    value = field_default(load_typestore(), ints)
    assert isinstance(value, np.ndarray) and value.shape == (0,) and value.dtype == np.dtype("<i4")
    assert field_default(load_typestore(), names) == []


def test_arrays_default_to_zeros_of_their_own_dtype(typestore: Typestore) -> None:
    uuid = fields_of(typestore, "unique_identifier_msgs/msg/UUID")["uuid"]
    value = field_default(typestore, uuid)
    assert value.dtype == np.dtype("u1") and value.shape == (16,) and not value.any()
    flags = (Nodetype.ARRAY, ((Nodetype.BASE, ("bool", 0)), 4))
    assert field_default(typestore, flags).dtype == np.dtype("?")
