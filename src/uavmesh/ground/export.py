"""Export stored rows: an MCAP file (ROS 2 CDR, opens in Foxglove) or one CSV per stream.

MCAP: one channel ``/<uav>/<topic>`` per stream, ``ros2msg`` schemas with the full message
definition, messages rebuilt from the row fields with the type's layout (dropped fields get
their defaults, ``header.stamp`` is the sample's GPS time), ``log_time`` the receive time and
``publish_time`` the sample time, both in nanoseconds. A row that cannot be written (a time
outside what a ROS 2 stamp or an MCAP timestamp holds) is skipped and counted, never fatal;
so is a stream whose type the local definitions cannot rebuild (add its ``--msg-path``).

Neither export overwrites an existing file unless told to (``overwrite=True``); a path that
cannot be written raises :class:`~uavmesh.ground.errors.ExportError` naming it.
"""

from __future__ import annotations

import csv
import hashlib
import logging
import re
import struct
from collections import Counter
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


STAMP_SECONDS = (-(2**31), 2**31 - 1)
"""The range of a ROS 2 ``builtin_interfaces/Time.sec`` (int32)."""
MAX_TIMESTAMP_S = (2**64 - 1) / 1e9
"""The largest MCAP timestamp (uint64 nanoseconds), in seconds."""


def _ns(seconds: float) -> int:
    return max(0, round(seconds * 1e9))


def unwritable_time(t: float, t_rx: float) -> str | None:
    """Why a row with sample time ``t`` and receive time ``t_rx`` cannot go into an MCAP
    message (None: it can)."""
    if not STAMP_SECONDS[0] <= t < STAMP_SECONDS[1] + 1:
        return "sample time outside the ROS 2 stamp range"
    if not t_rx <= MAX_TIMESTAMP_S:  # also refuses NaN
        return "receive time beyond the MCAP timestamp range"
    return None


def check_target(path: Path, *, overwrite: bool) -> None:
    """Refuse an output file that exists (unless ``overwrite``) or whose folder is missing."""
    if path.is_dir():
        raise ExportError(f"{path}: is a directory")
    if path.exists() and not overwrite:
        raise ExportError(f"{path}: exists (use --force to overwrite)")
    if not path.parent.is_dir():
        what = "is a file, not a directory" if path.parent.exists() else "does not exist"
        raise ExportError(f"{path}: {path.parent} {what}")


def export_mcap(store: Store, path: Path, typestore: Any, *, overwrite: bool = False,
                skipped: Counter[str] | None = None) -> int:
    """Write every stream of ``store`` to the MCAP file ``path``; return messages written.

    Rows that cannot be written are counted by reason in ``skipped`` (if given) and logged.
    """
    check_target(path, overwrite=overwrite)
    store.refresh()
    try:
        handle = open(path, "wb")  # noqa: SIM115 - closed by the with below
    except OSError as exc:
        raise ExportError(f"{path}: cannot write: {exc.strerror or exc}") from exc
    reasons = skipped if skipped is not None else Counter()
    with handle:
        written = _write_mcap(handle, store, typestore, reasons)
    for reason, count in sorted(reasons.items()):
        log.warning("%s: %d rows skipped: %s", path, count, reason)
    return written


def _write_mcap(handle: Any, store: Store, typestore: Any, skipped: Counter[str]) -> int:
    from mcap.writer import CompressionType, Writer

    written = 0
    writer = Writer(handle, compression=CompressionType.ZSTD)
    writer.start(profile="ros2", library="uavmesh")
    schemas: dict[str, int] = {}
    for stream in store.streams():
        spec = store.table_spec(stream.table)
        try:
            layout = layout_for(typestore, spec)
        except ExportError as exc:  # one stream's type must not cost the whole export
            skipped[f"/{stream.uav}/{stream.topic}: {exc}"] += len(store.stream_rows(stream))
            continue
        if spec.type not in schemas:
            text, _md5 = typestore.generate_msgdef(spec.type, ros_version=2)
            schemas[spec.type] = writer.register_schema(
                name=spec.type, encoding="ros2msg", data=text.encode("utf-8")
            )
        channel = writer.register_channel(
            topic=f"/{stream.uav}/{stream.topic}", message_encoding="cdr",
            schema_id=schemas[spec.type], metadata={"uav": stream.uav, "digest": spec.digest},
        )
        written += _write_stream(writer, channel, store, stream, layout, typestore,
                                 skipped)
    writer.finish()
    return written


def _write_stream(writer: Any, channel: int, store: Store, stream: StreamInfo,
                  layout: Layout, typestore: Any, skipped: Counter[str]) -> int:
    count = 0
    for row in store.stream_rows(stream):
        reason = unwritable_time(row.t, row.t_rx)
        if reason is not None:
            skipped[reason] += 1
            continue
        try:
            values = [row.fields[name] for name in layout.fields]
            msg = layout.unpack(struct.pack(layout.fmt, *values), row.t)
            data = bytes(typestore.serialize_cdr(msg, layout.type))
        except (struct.error, OverflowError, ValueError, KeyError) as exc:
            skipped[f"fields do not fit {layout.type}: {exc}"] += 1
            continue
        writer.add_message(channel, log_time=_ns(row.t_rx), data=data,
                           publish_time=_ns(row.t), sequence=row.seq)
        count += 1
    return count


def _csv_base(stream: StreamInfo, clash: bool) -> str:
    base = f"{_UNSAFE.sub('_', stream.uav)}__{_UNSAFE.sub('_', stream.topic)}"
    return f"{base}__{stream.digest}" if clash else base


def csv_names(streams: Sequence[StreamInfo]) -> list[str]:
    """One distinct file name per stream: ``<uav>__<topic>.csv`` with unsafe characters as
    ``_``, the layout digest added where one (uav, topic) has several tables, and a hash of
    the exact names added where two streams would still share a file (``gps/fix``,
    ``gps_fix``)."""
    pairs = Counter((s.uav, s.topic) for s in streams)
    bases = [_csv_base(s, pairs[s.uav, s.topic] > 1) for s in streams]
    taken = Counter(bases)
    names = []
    for stream, base in zip(streams, bases, strict=True):
        if taken[base] > 1:
            exact = f"{stream.uav}\0{stream.topic}\0{stream.digest}".encode()
            base = f"{base}__{hashlib.blake2b(exact, digest_size=4).hexdigest()}"
        names.append(f"{base}.csv")
    return names


def write_csv(handle: Any, rows: Sequence[Row]) -> None:
    """Rows as CSV: :data:`ROW_KEYS` then the union of field names, in first-seen order."""
    flat = [row.as_dict() for row in rows]
    keys: dict[str, None] = dict.fromkeys(ROW_KEYS)
    for item in flat:
        keys.update(dict.fromkeys(item))
    writer = csv.DictWriter(handle, fieldnames=list(keys), lineterminator="\n")
    writer.writeheader()
    writer.writerows(flat)


def export_csv(store: Store, directory: Path, *, overwrite: bool = False) -> list[Path]:
    """One CSV per stream in ``directory`` (created if missing); return the files written."""
    above = next((p for p in (directory, *directory.parents) if p.exists()), None)
    if above is not None and not above.is_dir():
        raise ExportError(f"cannot create {directory}: {above} is a file, not a directory")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ExportError(f"{directory}: cannot create the directory: {exc.strerror or exc}"
                          ) from exc
    streams = store.streams()
    paths = [directory / name for name in csv_names(streams)]
    for path in paths:
        check_target(path, overwrite=overwrite)
    for stream, path in zip(streams, paths, strict=True):
        rows = store.stream_rows(stream)
        try:
            with open(path, "w", encoding="utf-8", newline="") as handle:
                write_csv(handle, rows)
        except OSError as exc:
            raise ExportError(f"{path}: cannot write: {exc.strerror or exc}") from exc
    return paths
