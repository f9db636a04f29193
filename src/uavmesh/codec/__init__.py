"""Layout compiler: a ROS 2 message type -> a compact little-endian ``struct`` layout."""

from uavmesh.codec.errors import CodecError, PackError, PayloadSizeError
from uavmesh.codec.layout import (
    HEADER_SIZE,
    NUMPY_DTYPES,
    SIGNATURE_SIZE,
    STRUCT_CODES,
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
    "payload_budget",
    "stamp_from_gps",
]
