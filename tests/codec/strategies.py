"""Hypothesis strategies building random instances of any rosbags message type."""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import strategies as st
from rosbags.typesys.base import Nodetype
from rosbags.typesys.store import Typestore

INT_RANGES = {
    "byte": (0, 255),
    "octet": (0, 255),
    "char": (0, 255),
    "uint8": (0, 255),
    "int8": (-128, 127),
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
}
NUMPY = {
    "bool": np.bool_,
    "byte": np.uint8,
    "octet": np.uint8,
    "char": np.uint8,
    "uint8": np.uint8,
    "int8": np.int8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}


def base_value(base: str) -> st.SearchStrategy[Any]:
    if base in ("string", "wstring"):
        return st.text(max_size=8)
    if base == "bool":
        return st.booleans()
    if base == "float32":
        return st.floats(width=32, allow_nan=True, allow_infinity=True)
    if base == "float64":
        return st.floats(allow_nan=True, allow_infinity=True)
    low, high = INT_RANGES[base]
    return st.one_of(st.sampled_from([low, high, 0]), st.integers(low, high))


def field_value(typestore: Typestore, desc: tuple[Any, Any]) -> st.SearchStrategy[Any]:
    node, detail = desc
    if node == Nodetype.BASE:
        return base_value(detail[0])
    if node == Nodetype.NAME:
        return message(typestore, detail)
    (inner_node, inner_detail), length = detail
    if node == Nodetype.ARRAY:
        sizes = st.just(length)
    else:
        sizes = st.integers(0, min(length, 3) if length else 3)
    element = field_value(typestore, (inner_node, inner_detail))
    as_numpy = inner_node == Nodetype.BASE and inner_detail[0] in NUMPY
    return sizes.flatmap(
        lambda n: st.lists(element, min_size=n, max_size=n).map(
            (lambda items: np.array(items, dtype=NUMPY[inner_detail[0]])) if as_numpy else list
        )
    )


def message(typestore: Typestore, type_name: str) -> st.SearchStrategy[Any]:
    cls = typestore.types[type_name]
    fields = typestore.fielddefs[type_name][1]
    return st.deferred(
        lambda: st.fixed_dictionaries({name: field_value(typestore, desc) for name, desc in fields})
    ).map(lambda kwargs: cls(**kwargs))
