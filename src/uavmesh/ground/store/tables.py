"""The data tables of the SQL backends: one per (message type, layout digest).

Its columns are the fixed ones (:data:`FIXED_COLUMNS`) plus one typed column per dotted field
of the layout. A field whose name collides with a fixed column, or is too long for PostgreSQL
(63 bytes), gets a derived column name; the mapping is kept in the ``layouts`` table, so
readers never guess.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from uavmesh.codec import Layout

FIXED_COLUMNS: tuple[str, ...] = ("uav", "topic", "t", "t_rx", "delay", "seq", "src")
"""Columns of every data table, before the message fields (``src``: the radio source
address, added by schema version 2)."""

MAX_IDENTIFIER = 63
"""PostgreSQL's identifier limit in bytes; SQLite has none, but both backends share names."""

_UINT64_WRAP = 1 << 64
_INT64_MAX = (1 << 63) - 1
_SAFE = re.compile(r"[^A-Za-z0-9_]")


def _table_name(type_name: str, digest_hex: str) -> str:
    return f"{_SAFE.sub('_', type_name)[:50]}_{digest_hex}"


def _column_name(field_name: str) -> str:
    if field_name in FIXED_COLUMNS:
        field_name = "f." + field_name
    if len(field_name.encode("utf-8")) <= MAX_IDENTIFIER:
        return field_name
    tag = hashlib.sha256(field_name.encode("utf-8")).hexdigest()[:8]
    return field_name.encode("utf-8")[: MAX_IDENTIFIER - 9].decode("utf-8", "ignore") + "~" + tag


def quote(identifier: str) -> str:
    """``identifier`` as an SQL quoted identifier (both backends)."""
    return '"' + identifier.replace('"', '""') + '"'


def _from_wrapped_u64(value: Any) -> Any:
    return value + _UINT64_WRAP if isinstance(value, int) and value < 0 else value


def _nan_if_null(value: Any) -> Any:
    return math.nan if value is None else value


def _to_bool(value: Any) -> Any:
    return bool(value) if value is not None else value


def _to_int(value: Any) -> Any:
    return int(value) if value is not None else value


@dataclass(frozen=True)
class TableSpec:
    """The data table of one layout: names, codes and column names in field order."""

    table: str
    type: str
    digest: str
    fields: tuple[str, ...]
    codes: tuple[str, ...]
    columns: tuple[str, ...]
    _readers: tuple[Callable[[Any], Any] | None, ...] = field(default=(), repr=False, compare=False)

    @classmethod
    def for_layout(cls, layout: Layout) -> TableSpec:
        return cls.build(layout.type, layout.digest_hex, layout.fields, layout.codes)

    @classmethod
    def build(
        cls, type_name: str, digest: str, fields: Sequence[str], codes: Sequence[str],
        columns: Sequence[str] | None = None,
    ) -> TableSpec:
        cols = tuple(columns) if columns is not None else tuple(_column_name(f) for f in fields)
        return cls(
            _table_name(type_name, digest), type_name, digest, tuple(fields), tuple(codes), cols,
            tuple(_reader(code) for code in codes),
        )

    def convert_out(self, values: Sequence[Any]) -> dict[str, Any]:
        """Database values (in column order) -> ``{dotted field: Python value}``."""
        out: dict[str, Any] = {}
        for name, reader, value in zip(self.fields, self._readers, values, strict=True):
            out[name] = reader(value) if reader is not None else value
        return out


def _reader(code: str) -> Callable[[Any], Any] | None:
    """How a column of struct ``code`` reads back into the Python type ``struct`` unpacks."""
    if code == "?":
        return _to_bool
    if code == "Q":
        return _uint64_reader
    if code in "fd":
        return _nan_if_null  # SQLite stores NaN as NULL; the fields are never NULL otherwise
    return None


def _uint64_reader(value: Any) -> Any:
    return _from_wrapped_u64(_to_int(value))


def wrap_u64(value: int) -> int:
    """A uint64 in SQLite's signed 64-bit INTEGER (two's complement); read back unwraps it."""
    return value - _UINT64_WRAP if value > _INT64_MAX else value
