"""Export stored rows: an MCAP file (ROS 2 CDR, opens in Foxglove) or one CSV per stream.

MCAP: one channel ``/<uav>/<topic>`` per stream, ``ros2msg`` schemas with the full message
definition, messages rebuilt from the row fields with the type's layout (dropped fields get
their defaults, ``header.stamp`` is the sample's GPS time), ``log_time`` the receive time and
``publish_time`` the sample time, both in nanoseconds.
"""

from __future__ import annotations

import csv
import logging
import re
import struct
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from uavmesh.codec import HEADER_SIZE, Layout, compile_layout
from uavmesh.ground.errors import ExportError
from uavmesh.ground.schema import ROW_KEYS, Row, StreamInfo
from uavmesh.ground.store import Store, TableSpec

log = logging.getLogger(__name__)

_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]")


def layout_for(typestore: Any, spec: TableSpec) -> Layout:
    """The layout that produced ``spec``'s table (same truncation), checked by digest."""
    try:
        size = struct.calcsize("<" + "".join(spec.codes))
        layout = compile_layout(typestore, spec.type, max_payload=size + HEADER_SIZE)
    except Exception as exc:
        raise ExportError(f"cannot compile {spec.type}: {exc} (add its .msg directory?)") from exc
    if layout.digest_hex != spec.digest or layout.fields != spec.fields:
        raise ExportError(
            f"{spec.type}: the local definition (digest {layout.digest_hex}) differs from the"
            f" stored one ({spec.digest})"
        )
    return layout


def _ns(seconds: float) -> int:
    return max(0, round(seconds * 1e9))


def export_mcap(store: Store, path: Path, typestore: Any) -> int:
    """Write every stream of ``store`` to the MCAP file ``path``; return messages written."""
    from mcap.writer import CompressionType, Writer

    store.refresh()
    written = 0
    with open(path, "wb") as handle:
        writer = Writer(handle, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="uavmesh")
        schemas: dict[str, int] = {}
        for stream in store.streams():
            spec = store.table_spec(stream.table)
            layout = layout_for(typestore, spec)
            if spec.type not in schemas:
                text, _md5 = typestore.generate_msgdef(spec.type, ros_version=2)
                schemas[spec.type] = writer.register_schema(
                    name=spec.type, encoding="ros2msg", data=text.encode("utf-8")
                )
            channel = writer.register_channel(
                topic=f"/{stream.uav}/{stream.topic}", message_encoding="cdr",
                schema_id=schemas[spec.type], metadata={"uav": stream.uav, "digest": spec.digest},
            )
            written += _write_stream(writer, channel, store, stream, layout, typestore)
        writer.finish()
    return written


def _write_stream(writer: Any, channel: int, store: Store, stream: StreamInfo,
                  layout: Layout, typestore: Any) -> int:
    count = 0
    for row in store.stream_rows(stream):
        values = [row.fields[name] for name in layout.fields]
        msg = layout.unpack(struct.pack(layout.fmt, *values), row.t)
        data = bytes(typestore.serialize_cdr(msg, layout.type))
        writer.add_message(channel, log_time=_ns(row.t_rx), data=data,
                           publish_time=_ns(row.t), sequence=row.seq)
        count += 1
    return count


def _csv_name(stream: StreamInfo, clash: bool) -> str:
    base = f"{_UNSAFE.sub('_', stream.uav)}__{_UNSAFE.sub('_', stream.topic)}"
    return f"{base}__{stream.digest}.csv" if clash else f"{base}.csv"


def write_csv(handle: Any, rows: Sequence[Row]) -> None:
    """Rows as CSV: :data:`ROW_KEYS` then the union of field names, in first-seen order."""
    flat = [row.as_dict() for row in rows]
    keys: dict[str, None] = dict.fromkeys(ROW_KEYS)
    for item in flat:
        keys.update(dict.fromkeys(item))
    writer = csv.DictWriter(handle, fieldnames=list(keys), lineterminator="\n")
    writer.writeheader()
    writer.writerows(flat)


def export_csv(store: Store, directory: Path) -> list[Path]:
    """One CSV per stream in ``directory``; return the files written."""
    directory.mkdir(parents=True, exist_ok=True)
    streams = store.streams()
    pairs = [(s.uav, s.topic) for s in streams]
    paths = []
    for stream in streams:
        path = directory / _csv_name(stream, pairs.count((stream.uav, stream.topic)) > 1)
        rows = store.stream_rows(stream)
        with open(path, "w", encoding="utf-8", newline="") as handle:
            write_csv(handle, rows)
        paths.append(path)
    return paths
