"""Compile a ROS 2 message type into a compact little-endian ``struct`` layout (docs/layout.md).

The layout is compiled once per type. Packing and unpacking run generated straight-line code
(as rosbags does for CDR), so the per-message cost is one ``struct`` call plus attribute access.
"""

from __future__ import annotations

import hashlib
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from rosbags.typesys.base import Nodetype
from rosbags.typesys.store import Typestore

from uavmesh.codec.errors import CodecError, PackError, PayloadSizeError
from uavmesh.codec.fieldtypes import (
    NUMPY_DTYPES,
    STRUCT_CODES,
    primitive_default,
    primitive_dtype,
)
from uavmesh.msgs import resolve_type

HEADER_SIZE = 10
"""Bytes of the data-frame header: code (u8), seq (u8), GPS time (float64)."""

SIGNATURE_SIZE = 8
"""Bytes of the optional HMAC trailer on every frame when signing is on."""

HEADER_TYPE = "std_msgs/msg/Header"
DONT_TRANSMIT = "DONT_TRANSMIT"

@dataclass(frozen=True)
class _Slot:
    """One packed primitive: its dotted name, struct code and Python access expression."""

    name: str
    code: str
    expr: str


@dataclass
class _Walk:
    """Accumulates the result of the depth-first walk over a type's fields."""

    slots: list[_Slot] = field(default_factory=list)
    dropped: list[str] = field(default_factory=list)


def _walk(
    typestore: Typestore, fields: Sequence[tuple[str, Any]], prefix: str, expr: str, out: _Walk
) -> None:
    """Depth-first over ``fields`` in declaration order, recursing into nested messages."""
    for fname, (node, detail) in fields:
        name, access = f"{prefix}{fname}", f"{expr}.{fname}"
        if node == Nodetype.BASE:
            base, _bound = detail
            if base in STRUCT_CODES:
                out.slots.append(_Slot(name, STRUCT_CODES[base], access))
            else:  # string / wstring, bounded or not
                out.dropped.append(name)
        elif node == Nodetype.NAME:
            _walk(typestore, typestore.fielddefs[detail][1], f"{name}.", access, out)
        elif node == Nodetype.ARRAY:
            (inner_node, inner_detail), length = detail
            for index in range(length):
                element, element_access = f"{name}[{index}]", f"{access}[{index}]"
                if inner_node == Nodetype.NAME:
                    nested = typestore.fielddefs[inner_detail][1]
                    _walk(typestore, nested, f"{element}.", element_access, out)
                elif inner_detail[0] in STRUCT_CODES:
                    out.slots.append(_Slot(element, STRUCT_CODES[inner_detail[0]], element_access))
                else:
                    out.dropped.append(element)
        else:  # SEQUENCE: dynamic or bounded arrays never go on the air
            out.dropped.append(name)


def _digest(type_name: str, slots: Sequence[_Slot]) -> bytes:
    text = type_name + "\n" + "\n".join(f"{slot.name} {slot.code}" for slot in slots)
    return hashlib.sha256(text.encode("utf-8")).digest()[:4]


def _default_source(desc: tuple[Any, Any]) -> str:
    """Python source for the default of a primitive or sequence field (neither on the air)."""
    node, detail = desc
    if node == Nodetype.BASE:
        return repr(primitive_default(detail[0]))
    dtype = primitive_dtype(desc)
    return f"_np.zeros(0, dtype={dtype!r})" if dtype is not None else "[]"


@dataclass(frozen=True)
class _Packed:
    """Where the packed fields sit: value index and byte offset by dotted name."""

    index: dict[str, int]
    offset: dict[str, int]


def _construct(
    typestore: Typestore, type_name: str, prefix: str, packed: _Packed, classes: dict[str, Any]
) -> str:
    """Python source building ``type_name`` from packed values and defaults (positional args)."""
    cls_var = "_T_" + type_name.replace("/", "_")
    classes[cls_var] = typestore.types[type_name]
    args = [
        _field_source(typestore, desc, prefix + fname, packed, classes)
        for fname, desc in typestore.fielddefs[type_name][1]
    ]
    return f"{cls_var}({', '.join(args)})"


def _field_source(
    typestore: Typestore, desc: tuple[Any, Any], name: str, packed: _Packed, classes: dict[str, Any]
) -> str:
    node, detail = desc
    if node == Nodetype.BASE:
        return (
            f"_v[{packed.index[name]}]" if name in packed.index else _default_source(desc)
        )
    if node == Nodetype.NAME:
        return _construct(typestore, detail, f"{name}.", packed, classes)
    if node == Nodetype.SEQUENCE:
        return _default_source(desc)
    (inner_node, inner_detail), length = detail
    if inner_node == Nodetype.NAME:
        items = [
            _construct(typestore, inner_detail, f"{name}[{i}].", packed, classes)
            for i in range(length)
        ]
        return "[" + ", ".join(items) + "]"
    dtype = primitive_dtype(desc)
    if dtype is None:  # strings
        return "[" + ", ".join([_default_source(detail[0])] * length) + "]"
    names = [f"{name}[{i}]" for i in range(length)]
    if all(n in packed.index for n in names):
        # The whole array is on the wire, contiguous: view it straight out of the payload.
        return f"_np.frombuffer(_p, {dtype!r}, {length}, _o + {packed.offset[names[0]]})"
    zero = repr(primitive_default(inner_detail[0]))
    items = [f"_v[{packed.index[n]}]" if n in packed.index else zero for n in names]
    return f"_np.array([{', '.join(items)}], dtype={dtype!r})"


def _header_source(classes: dict[str, Any], typestore: Typestore) -> str:
    classes["_Header"] = typestore.types[HEADER_TYPE]
    classes["_Time"] = typestore.types["builtin_interfaces/msg/Time"]
    return "_Header(_Time(_sec, _nsec), '')"


_STAMP_SOURCE = """    if _g is None:
        _sec = _nsec = 0
    else:
        _sec = int(_g // 1.0)
        _nsec = int((_g - _sec) * 1e9 + 0.5)
        if _nsec >= 1000000000:
            _sec += 1
            _nsec -= 1000000000
"""


def _compile(source: str, namespace: dict[str, Any], name: str) -> Any:
    code = compile(source, f"<uavmesh layout {name}>", "exec")
    exec(code, namespace)
    return namespace[name]


def stamp_from_gps(gps_time: float) -> tuple[int, int]:
    """Split a GPS time in seconds into ``(sec, nanosec)`` with ``0 <= nanosec < 1e9``."""
    sec = math.floor(gps_time)
    nsec = int((gps_time - sec) * 1e9 + 0.5)
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return int(sec), int(nsec)


class Layout:
    """The compact wire layout of one message type. Build it with :func:`compile_layout`."""

    def __init__(
        self,
        typestore: Typestore,
        type_name: str,
        slots: Sequence[_Slot],
        dropped: Sequence[str],
        truncated: bool,
        transmit: bool,
        has_header: bool,
    ) -> None:
        self.type = type_name
        self.fmt = "<" + "".join(slot.code for slot in slots)
        self.fields: tuple[str, ...] = tuple(slot.name for slot in slots)
        self.codes: tuple[str, ...] = tuple(slot.code for slot in slots)
        self.dropped: tuple[str, ...] = tuple(dropped)
        self.truncated = truncated
        self.transmit = transmit
        self.has_header = has_header
        self.digest = _digest(type_name, slots)
        self._struct = struct.Struct(self.fmt)
        self.size = self._struct.size
        self.dtype = np.dtype(
            [(name, NUMPY_DTYPES[code]) for name, code in zip(self.fields, self.codes, strict=True)]
        )
        self._getter = self._build_getter(slots)
        self._builder = self._build_builder(typestore, slots)

    @property
    def digest_hex(self) -> str:
        return self.digest.hex()

    def _build_getter(self, slots: Sequence[_Slot]) -> Any:
        items = "".join(f"{slot.expr}, " for slot in slots)
        return _compile(f"def _get(msg):\n    return ({items})\n", {}, "_get")

    def _build_builder(self, typestore: Typestore, slots: Sequence[_Slot]) -> Any:
        classes: dict[str, Any] = {"_np": np}
        offsets, position = {}, 0
        for slot in slots:
            offsets[slot.name] = position
            position += struct.calcsize("<" + slot.code)
        packed = _Packed({slot.name: i for i, slot in enumerate(slots)}, offsets)
        args = []
        for fname, desc in typestore.fielddefs[self.type][1]:
            if self.has_header and fname == "header":
                args.append(_header_source(classes, typestore))
            else:
                args.append(_field_source(typestore, desc, fname, packed, classes))
        cls_var = "_T_" + self.type.replace("/", "_")
        classes[cls_var] = typestore.types[self.type]
        stamp = _STAMP_SOURCE if self.has_header else ""
        body = f"def _build(_v, _p, _o, _g):\n{stamp}    return {cls_var}({', '.join(args)})\n"
        return _compile(body, classes, "_build")

    def values(self, msg: Any) -> tuple[Any, ...]:
        """The packed fields of ``msg`` in packing order."""
        result: tuple[Any, ...] = self._getter(msg)
        return result

    def pack(self, msg: Any) -> bytes:
        """The payload for ``msg`` (an instance of the typestore's class for this type)."""
        values = self.values(msg)
        try:
            return self._struct.pack(*values)
        except (struct.error, TypeError, OverflowError) as exc:
            raise PackError(f"{self.type}: {self._culprit(values)}") from exc

    def _culprit(self, values: Sequence[Any]) -> str:
        for name, code, value in zip(self.fields, self.codes, values, strict=True):
            try:
                struct.pack("<" + code, value)
            except (struct.error, TypeError, OverflowError) as exc:
                return f"field {name} = {value!r} does not fit {code!r}: {exc}"
        return "values do not match the layout"

    def unpack_values(self, payload: bytes) -> tuple[Any, ...]:
        """The packed field values of ``payload`` in packing order."""
        if len(payload) != self.size:
            raise PayloadSizeError(self.type, self.size, len(payload))
        return self._struct.unpack(payload)

    def unpack_dict(self, payload: bytes) -> dict[str, Any]:
        """``{dotted field name: value}`` for ``payload``."""
        return dict(zip(self.fields, self.unpack_values(payload), strict=True))

    def unpack(self, payload: bytes, gps_time: float | None = None) -> Any:
        """Rebuild the message: dropped fields get defaults, ``header.stamp`` is ``gps_time``.

        Fixed arrays that travelled whole are read-only numpy views of ``payload``, as rosbags'
        own deserializers return them.
        """
        if len(payload) != self.size:
            raise PayloadSizeError(self.type, self.size, len(payload))
        return self._builder(self._struct.unpack(payload), payload, 0, gps_time)

    def unpack_from(self, frame: bytes, offset: int, gps_time: float | None = None) -> Any:
        """Like :meth:`unpack` for the payload that fills ``frame`` from ``offset`` to its end."""
        if len(frame) - offset != self.size:
            raise PayloadSizeError(self.type, self.size, len(frame) - offset)
        return self._builder(self._struct.unpack_from(frame, offset), frame, offset, gps_time)

    def unpack_many(self, payloads: Sequence[bytes] | bytes) -> np.ndarray:
        """Decode many payloads at once into a numpy structured array (one row per payload)."""
        if isinstance(payloads, bytes | bytearray | memoryview):
            buffer = bytes(payloads)
            if self.size == 0 or len(buffer) % self.size:
                raise PayloadSizeError(self.type, self.size, len(buffer))
            return np.frombuffer(buffer, dtype=self.dtype)
        for payload in payloads:
            if len(payload) != self.size:
                raise PayloadSizeError(self.type, self.size, len(payload))
        return np.frombuffer(b"".join(payloads), dtype=self.dtype)

    def describe(self) -> dict[str, Any]:
        """The JSON form printed by ``uavmesh layout --json``."""
        return {
            "type": self.type,
            "fmt": self.fmt,
            "size": self.size,
            "fields": list(self.fields),
            "dropped": list(self.dropped),
            "truncated": self.truncated,
            "transmit": self.transmit,
            "digest": self.digest_hex,
        }

    def __repr__(self) -> str:
        return (
            f"Layout({self.type!r}, fmt={self.fmt!r}, size={self.size}, digest={self.digest_hex})"
        )


def payload_budget(max_payload: int, trailer: int = 0) -> int:
    """Bytes left for packed fields in one radio payload."""
    return max_payload - HEADER_SIZE - trailer


def compile_layout(
    typestore: Typestore, type_name: str, max_payload: int = 256, trailer: int = 0
) -> Layout:
    """Compile ``type_name`` into its wire layout for a radio payload of ``max_payload`` bytes.

    ``trailer`` is the signature trailer's size when signing is on (8), else 0.
    """
    full_name = resolve_type(typestore, type_name)
    budget = payload_budget(max_payload, trailer)
    if budget < 0:
        raise CodecError(
            f"max payload {max_payload} leaves no room for the {HEADER_SIZE}-byte header"
            f"{f' and {trailer}-byte trailer' if trailer else ''}"
        )
    consts, fields = typestore.fielddefs[full_name]
    walk = _Walk()
    has_header = False
    for fname, (node, detail) in fields:
        if not has_header and fname == "header" and node == Nodetype.NAME and detail == HEADER_TYPE:
            has_header = True
            walk.dropped.append("header.frame_id")
            continue
        _walk(typestore, [(fname, (node, detail))], "", "msg", walk)
    kept, size, truncated = [], 0, False
    for slot in walk.slots:
        width = struct.calcsize("<" + slot.code)
        if truncated or size + width > budget:
            truncated = True
            walk.dropped.append(slot.name)
            continue
        kept.append(slot)
        size += width
    transmit = bool(kept) and not any(name == DONT_TRANSMIT for name, _t, _v in consts)
    return Layout(typestore, full_name, kept, walk.dropped, truncated, transmit, has_header)
