"""Layout compiler: a ROS 2 message type -> a compact little-endian ``struct`` layout."""

from uavmesh.codec.errors import CodecError, PackError, PayloadSizeError
from uavmesh.codec.fieldtypes import (
    NUMPY_DTYPES,
    STRUCT_CODES,
    field_default,
    primitive_default,
    primitive_dtype,
)
from uavmesh.codec.layout import (
    HEADER_SIZE,
    SIGNATURE_SIZE,
    Layout,
    compile_layout,
    payload_budget,
    stamp_from_gps,
)

__all__ = [
    "HEADER_SIZE",
    "NUMPY_DTYPES",
    "SIGNATURE_SIZE",
    "STRUCT_CODES",
    "CodecError",
    "Layout",
    "PackError",
    "PayloadSizeError",
    "compile_layout",
    "field_default",
    "payload_budget",
    "primitive_default",
    "primitive_dtype",
    "stamp_from_gps",
]
