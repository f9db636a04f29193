"""Codec benchmark: frame size and encode/decode rates of uavmesh layouts versus rosbags CDR and
MAVLink v2 (pymavlink), all measured in the same run.

Prints one JSON object per result line. ``--quick`` finishes in well under 20 s.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import struct
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from uavmesh.codec import HEADER_SIZE, compile_layout
from uavmesh.msgs import load_typestore

DATA_HEADER = struct.Struct("<BBd")

PTH_DIALECT = """<?xml version="1.0"?>
<mavlink><version>3</version><dialect>0</dialect><messages>
<message id="42000" name="PTH">
  <description>Pressure, temperature, humidity as uavmesh's environ_msgs/Pth.</description>
  <field type="double" name="gps_time">GPS time</field>
  <field type="float" name="pressure">hPa</field>
  <field type="float" name="temperature">degC</field>
  <field type="float" name="humidity">percent</field>
  <field type="uint16_t" name="serial">serial</field>
</message></messages></mavlink>
"""


def rate(fn: Callable[[], Any], seconds: float) -> float:
    """Calls per second of ``fn`` over about ``seconds`` of wall time (best of 3 slices)."""
    best = 0.0
    for _ in range(3):
        count, start = 0, time.perf_counter()
        deadline = start + seconds / 3
        while True:
            for _ in range(200):
                fn()
            count += 200
            now = time.perf_counter()
            if now >= deadline:
                break
        best = max(best, count / (now - start))
    return best


def emit(name: str, value: float, unit: str, baseline: str, baseline_value: float) -> None:
    print(
        json.dumps(
            {
                "name": name,
                "value": round(value, 3),
                "unit": unit,
                "baseline": baseline,
                "baseline_value": round(baseline_value, 3),
                "ratio": round(value / baseline_value, 3),
            }
        ),
        flush=True,
    )


def build_messages(typestore: Any) -> dict[str, Any]:
    header = typestore.types["std_msgs/msg/Header"]
    stamp = typestore.types["builtin_interfaces/msg/Time"]
    hdr = header(stamp(1_400_000_000, 250_000_000), "gps")
    fix = typestore.types["sensor_msgs/msg/NavSatFix"](
        hdr,
        typestore.types["sensor_msgs/msg/NavSatStatus"](0, 1),
        47.3769,
        8.5417,
        408.2,
        np.array([1.2, 0, 0, 0, 1.2, 0, 0, 0, 3.5]),
        2,
    )
    pth = typestore.types["environ_msgs/msg/Pth"](hdr, 17, 1013.25, 21.5, 40.0)
    return {"sensor_msgs/msg/NavSatFix": fix, "environ_msgs/msg/Pth": pth}


def bench_uavmesh(typestore: Any, type_name: str, msg: Any, seconds: float) -> dict[str, float]:
    layout = compile_layout(typestore, type_name)
    gps = 1_400_000_000.25

    def encode() -> bytes:
        return DATA_HEADER.pack(4, 7, gps) + layout.pack(msg)

    frame = encode()

    def decode() -> Any:
        _code, _seq, gps_time = DATA_HEADER.unpack_from(frame)
        return layout.unpack_from(frame, HEADER_SIZE, gps_time)

    return {"bytes": len(frame), "encode": rate(encode, seconds), "decode": rate(decode, seconds)}


def bench_cdr(typestore: Any, type_name: str, msg: Any, seconds: float) -> dict[str, float]:
    data = typestore.serialize_cdr(msg, type_name)
    return {
        "bytes": len(data),
        "encode": rate(lambda: typestore.serialize_cdr(msg, type_name), seconds),
        "decode": rate(lambda: typestore.deserialize_cdr(data, type_name), seconds),
    }


def bench_mavlink(module: Any, make: Callable[[], Any], seconds: float) -> dict[str, float]:
    mav = module.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = bytes(make().pack(mav))
    rx = module.MAVLink(None)
    return {
        "bytes": len(frame),
        "encode": rate(lambda: make().pack(mav), seconds),
        "decode": rate(lambda: rx.decode(bytearray(frame)), seconds),
    }


def load_pth_dialect(workdir: Path) -> Any | None:
    """A one-message MAVLink dialect carrying exactly Pth's content, generated with mavgen."""
    from pymavlink.generator import mavgen

    xml = workdir / "uavmesh_pth.xml"
    xml.write_text(PTH_DIALECT)
    out = workdir / "uavmesh_pth"
    opts = mavgen.Opts(str(out), wire_protocol="2.0", language="Python3", validate=False)
    try:
        with contextlib.redirect_stdout(sys.stderr):  # its progress lines; stdout is JSON lines
            mavgen.mavgen(opts, [str(xml)])
    except Exception as exc:  # mavgen reports failures as assorted exceptions
        print(f"mavgen failed, skipping custom PTH dialect: {exc}", file=sys.stderr)
        return None
    sys.path.insert(0, str(workdir))
    import uavmesh_pth  # type: ignore[import-not-found]

    return uavmesh_pth


def report(label: str, ours: dict[str, float], other: dict[str, float], baseline: str) -> None:
    emit(f"{label}.frame_bytes", ours["bytes"], "bytes", baseline, other["bytes"])
    emit(f"{label}.encode", ours["encode"], "msg/s", baseline, other["encode"])
    emit(f"{label}.decode", ours["decode"], "msg/s", baseline, other["decode"])


def bench_unpack_many(typestore: Any, msg: Any, rows: int, seconds: float) -> None:
    layout = compile_layout(typestore, "environ_msgs/msg/Pth")
    payloads = [layout.pack(msg)] * rows
    start = time.perf_counter()
    loops = 0
    while time.perf_counter() - start < seconds:
        layout.unpack_many(payloads)
        loops += 1
    bulk = loops * rows / (time.perf_counter() - start)
    single = rate(lambda: layout.unpack(payloads[0]), seconds)
    emit("pth.unpack_many", bulk, "rows/s", "uavmesh.unpack (one message at a time)", single)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="short run (well under 20 s)")
    args = parser.parse_args()
    seconds = 0.3 if args.quick else 2.0
    typestore = load_typestore()
    messages = build_messages(typestore)
    gps = 1_400_000_000.25
    for label, type_name in (
        ("navsatfix", "sensor_msgs/msg/NavSatFix"),
        ("pth", "environ_msgs/msg/Pth"),
    ):
        msg = messages[type_name]
        ours = bench_uavmesh(typestore, type_name, msg, seconds)
        report(label, ours, bench_cdr(typestore, type_name, msg, seconds), "rosbags CDR")
        if label == "navsatfix":
            make = lambda: mavlink2.MAVLink_global_position_int_message(  # noqa: E731
                1000, 473769000, 85417000, 408200, 50000, 120, -30, 5, 9000
            )
            report(
                label,
                ours,
                bench_mavlink(mavlink2, make, seconds),
                "MAVLink v2 GLOBAL_POSITION_INT (less content: no covariance)",
            )
            posint = bench_uavmesh_posint(typestore, seconds)
            report(
                "position_int_content",
                posint,
                bench_mavlink(mavlink2, make, seconds),
                "MAVLink v2 GLOBAL_POSITION_INT (same content)",
            )
        else:
            make = lambda: mavlink2.MAVLink_scaled_pressure_message(1000, 1013.25, 0.0, 2150, 0)  # noqa: E731
            report(
                label, ours, bench_mavlink(mavlink2, make, seconds), "MAVLink v2 SCALED_PRESSURE"
            )
            with tempfile.TemporaryDirectory() as tmp:
                dialect = load_pth_dialect(Path(tmp))
                if dialect is not None:
                    make_pth = functools.partial(
                        dialect.MAVLink_pth_message, gps, 1013.25, 21.5, 40.0, 17
                    )
                    report(
                        label,
                        ours,
                        bench_mavlink(dialect, make_pth, seconds),
                        "MAVLink v2 custom PTH dialect (same content, mavgen)",
                    )
    bench_unpack_many(
        typestore, messages["environ_msgs/msg/Pth"], 10_000 if args.quick else 100_000, seconds
    )


def bench_uavmesh_posint(typestore: Any, seconds: float) -> dict[str, float]:
    """A uavmesh type with exactly GLOBAL_POSITION_INT's fields, for a like-for-like frame size."""
    from rosbags.typesys import get_types_from_msg

    text = (
        "std_msgs/Header header\nint32 lat\nint32 lon\nint32 alt\nint32 relative_alt\n"
        "int16 vx\nint16 vy\nint16 vz\nuint16 hdg\n"
    )
    name = "bench_msgs/msg/PositionInt"
    if name not in typestore.fielddefs:
        typestore.register(get_types_from_msg(text, name))
    header = typestore.types["std_msgs/msg/Header"](
        typestore.types["builtin_interfaces/msg/Time"](1, 0), ""
    )
    msg = typestore.types[name](header, 473769000, 85417000, 408200, 50000, 120, -30, 5, 9000)
    return bench_uavmesh(typestore, name, msg, seconds)


if __name__ == "__main__":
    main()
