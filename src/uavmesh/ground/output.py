"""Printing rows for ``uavmesh query``: a JSON array, CSV, or a readable text listing."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator
from typing import Any, TextIO

from uavmesh.ground.export import write_csv
from uavmesh.ground.schema import Row


def json_safe(obj: dict[str, Any]) -> dict[str, Any]:
    """Non-finite floats (NaN, inf) become ``null``: strict JSON for every consumer."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in obj.items()}


def _json_chunks(rows: Iterable[Row]) -> Iterator[str]:
    yield "["
    for index, row in enumerate(rows):
        yield ("\n" if index == 0 else ",\n") + json.dumps(json_safe(row.as_dict()),
                                                           allow_nan=False)
    yield "\n]\n"


def _text_line(row: Row) -> str:
    fields = " ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}"
                      for k, v in row.fields.items())
    return (f"{row.t:.3f} {row.uav} {row.topic} seq={row.seq} delay={row.delay * 1e3:.1f}ms"
            f" {fields}")


def print_rows(rows: Iterable[Row], fmt: str, out: TextIO) -> None:
    """Write ``rows`` to ``out`` as ``json``, ``csv`` or ``text``."""
    if fmt == "json":
        for chunk in _json_chunks(rows):
            out.write(chunk)
    elif fmt == "csv":
        write_csv(out, list(rows))
    else:
        for row in rows:
            out.write(_text_line(row) + "\n")
