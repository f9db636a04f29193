"""Layout compiler: a ROS 2 message type -> a compact little-endian ``struct`` layout."""

from __future__ import annotations

from typing import TYPE_CHECKING

from uavmesh._exports import lazy_exports
from uavmesh.codec.errors import CodecError, PackError, PayloadSizeError

if TYPE_CHECKING:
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

_WHERE = {
    "NUMPY_DTYPES": "fieldtypes",
    "STRUCT_CODES": "fieldtypes",
    "field_default": "fieldtypes",
    "primitive_default": "fieldtypes",
    "primitive_dtype": "fieldtypes",
    "HEADER_SIZE": "layout",
    "SIGNATURE_SIZE": "layout",
    "Layout": "layout",
    "compile_layout": "layout",
    "payload_budget": "layout",
    "stamp_from_gps": "layout",
}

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

__getattr__, __dir__ = lazy_exports(globals(), _WHERE)
