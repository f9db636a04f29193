"""Field types of ROS 2 messages: struct codes and numpy dtypes of the primitives, and defaults.

The defaults are what a field holds when nobody set it, defined once for every layer: the
codec fills the fields a layout drops, the on-board runtime the fields a sensor leaves out,
and the sensor scaffold writes them as literals.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rosbags.typesys.base import Nodetype
from rosbags.typesys.store import Typestore

__all__ = [
    "NUMPY_DTYPES",
    "STRUCT_CODES",
    "field_default",
    "primitive_default",
    "primitive_dtype",
]

STRUCT_CODES: dict[str, str] = {
    "bool": "?",
    "byte": "B",
    "octet": "B",
    "uint8": "B",
    "char": "B",
    "int8": "b",
    "int16": "h",
    "uint16": "H",
    "int32": "i",
    "uint32": "I",
    "int64": "q",
    "uint64": "Q",
    "float32": "f",
    "float64": "d",
}

NUMPY_DTYPES: dict[str, str] = {
    "?": "?",
    "B": "u1",
    "b": "i1",
    "h": "<i2",
    "H": "<u2",
    "i": "<i4",
    "I": "<u4",
    "q": "<i8",
    "Q": "<u8",
    "f": "<f4",
    "d": "<f8",
}


Primitive = str | bool | int | float


def primitive_default(base: str) -> Primitive:
    """The default of a primitive field type: ``""`` (strings), ``False``, ``0.0`` or ``0``."""
    if base in ("string", "wstring"):
        return ""
    if base == "bool":
        return False
    return 0.0 if base.startswith("float") else 0


def primitive_dtype(desc: tuple[Any, Any]) -> str | None:
    """The numpy dtype of an array or sequence field of fixed-size primitives, else None."""
    node, detail = desc
    if node not in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return None
    inner_node, inner_detail = detail[0]
    if inner_node == Nodetype.BASE and inner_detail[0] in STRUCT_CODES:
        return NUMPY_DTYPES[STRUCT_CODES[inner_detail[0]]]
    return None


def field_default(typestore: Typestore, desc: tuple[Any, Any]) -> Any:
    """A fresh default value for the field described by ``desc`` (a rosbags field description).

    Primitives: :func:`primitive_default`; nested messages: every field at its default;
    arrays of fixed-size primitives: numpy zeros of the field's dtype (empty for sequences);
    other arrays: a list of defaults (empty for sequences).
    """
    node, detail = desc
    if node == Nodetype.BASE:
        return primitive_default(detail[0])
    if node == Nodetype.NAME:
        fields = typestore.fielddefs[detail][1]
        return typestore.types[detail](**{name: field_default(typestore, d) for name, d in fields})
    count = detail[1] if node == Nodetype.ARRAY else 0
    dtype = primitive_dtype(desc)
    if dtype is not None:
        return np.zeros(count, dtype=dtype)
    return [field_default(typestore, detail[0]) for _ in range(count)]
