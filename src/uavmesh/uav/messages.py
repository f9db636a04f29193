"""Build rosbags message instances with defaults, and read or set their stamps."""

from __future__ import annotations

from typing import Any

import numpy as np
from rosbags.typesys.base import Nodetype
from rosbags.typesys.store import Typestore

from uavmesh.codec import field_default, primitive_dtype, stamp_from_gps
from uavmesh.uav.errors import PublishError

HEADER_TYPE = "std_msgs/msg/Header"
TIME_TYPE = "builtin_interfaces/msg/Time"
TIME_REFERENCE_TYPE = "sensor_msgs/msg/TimeReference"


def time_msg(typestore: Typestore, seconds: float) -> Any:
    """A ``builtin_interfaces/msg/Time`` for ``seconds``."""
    sec, nsec = stamp_from_gps(seconds)
    return typestore.types[TIME_TYPE](sec=sec, nanosec=nsec)


def time_seconds(stamp: Any) -> float:
    """Seconds of a ``builtin_interfaces/msg/Time``."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def has_header(typestore: Typestore, type_name: str) -> bool:
    """Whether ``type_name``'s first field is a ``std_msgs/Header header`` (docs/layout.md)."""
    fields = typestore.fielddefs[type_name][1]
    return any(
        name == "header" and node == Nodetype.NAME and detail == HEADER_TYPE
        for name, (node, detail) in fields
    )


def header_stamp(msg: Any) -> float | None:
    """The header stamp of ``msg`` in seconds, or None without a header or with a zero stamp."""
    header = getattr(msg, "header", None)
    stamp = getattr(header, "stamp", None)
    if stamp is None:
        return None
    seconds = time_seconds(stamp)
    return seconds if seconds != 0.0 else None


def _coerce(desc: tuple[Any, Any], value: Any) -> Any:
    """Lists for primitive arrays become numpy arrays of the field's dtype."""
    dtype = primitive_dtype(desc)
    if dtype is not None and not isinstance(value, np.ndarray):
        return np.asarray(value, dtype=dtype)
    return value


def new_message(typestore: Typestore, type_name: str, **fields: Any) -> Any:
    """An instance of ``type_name`` with ``fields`` set and every other field at its default.

    Primitive-array fields accept lists. Unknown field names raise :class:`PublishError`.
    """
    try:
        fielddefs = dict(typestore.fielddefs[type_name][1])
    except KeyError as exc:
        raise PublishError(f"unknown message type {type_name!r}") from exc
    unknown = set(fields) - set(fielddefs)
    if unknown:
        raise PublishError(f"{type_name} has no field(s) {', '.join(sorted(unknown))}")
    values = {
        name: _coerce(desc, fields[name]) if name in fields else field_default(typestore, desc)
        for name, desc in fielddefs.items()
    }
    return typestore.types[type_name](**values)


def stamped(typestore: Typestore, type_name: str, stamp: float, **fields: Any) -> Any:
    """:func:`new_message` with ``header.stamp`` = ``stamp`` unless a header is given."""
    if "header" not in fields and has_header(typestore, type_name):
        header = typestore.types[HEADER_TYPE]
        fields["header"] = header(stamp=time_msg(typestore, stamp), frame_id="")
    return new_message(typestore, type_name, **fields)
