"""A small TOML writer for the configuration files a mission leaves behind.

Enough for node and ground configurations: tables, arrays of tables, strings, numbers,
booleans and arrays of those. ``tomllib.loads(dumps(doc)) == doc`` for such documents.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["dumps"]


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"TOML has no {value}")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid TOML basic string
    if isinstance(value, Sequence):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def _is_table_array(value: Any) -> bool:
    return (isinstance(value, Sequence) and not isinstance(value, str) and bool(value)
            and all(isinstance(v, Mapping) for v in value))


def _table(doc: Mapping[str, Any], prefix: str, out: list[str]) -> None:
    tables = []
    for key, value in doc.items():
        if isinstance(value, Mapping) or _is_table_array(value):
            tables.append((key, value))
        else:
            out.append(f"{key} = {_value(value)}")
    for key, value in tables:
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.append(f"\n[{name}]")
            _table(value, f"{name}.", out)
        else:
            for item in value:
                out.append(f"\n[[{name}]]")
                _table(item, f"{name}.", out)


def dumps(doc: Mapping[str, Any], header: str = "") -> str:
    """``doc`` as TOML text (``header`` lines become comments at the top)."""
    out = [f"# {line}".rstrip() for line in header.splitlines()]
    _table(doc, "", out)
    return "\n".join(out).lstrip("\n") + "\n"
