"""Ingest throughput: frames/s from a capture into each store backend, durability on.

For each backend the capture is replayed exactly as ``uavmesh ground --replay`` does
(capture parsing, ground session, decoding, batched commits of at most 500 rows / 50 ms) and
compared, in the same run, with one commit per frame (the 2022 pattern: one write per packet).
SQLite runs in WAL mode with ``synchronous=NORMAL`` (a commit survives any process crash)
and ``FULL`` (it also survives power loss); PostgreSQL is a temporary server started like the
test fixture, with ``fsync`` and ``synchronous_commit`` on.

Prints one JSON object per result (docs/CONVENTIONS.md). ``--quick`` finishes in under 20 s.
"""

from __future__ import annotations

import argparse
import json
import logging
import struct
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from uavmesh.codec import compile_layout
from uavmesh.ground.capture import format_line
from uavmesh.ground.replay import replay_capture
from uavmesh.ground.store import open_store
from uavmesh.ground.testing import TempPostgres, find_bindir
from uavmesh.link import DataFrame, HostnameFrame, SpecFrame
from uavmesh.msgs import load_typestore

UAVS = 3
SOURCES = [0x0013A20040000000 + n for n in range(1, UAVS + 1)]


def build_capture(path: Path, typestore: Any, frames: int) -> int:
    """A flight of ``UAVS`` UAVs, each with a PTH probe (3 of 4 frames) and a GPS fix."""
    pth = compile_layout(typestore, "environ_msgs/msg/Pth")
    fix = compile_layout(typestore, "sensor_msgs/msg/NavSatFix")
    lines, t = [], 0.0
    for src in SOURCES:
        for raw in (HostnameFrame(f"uav{src & 0xFF}").encode(),
                    SpecFrame.for_layout(4, "pth", pth).encode(),
                    SpecFrame.for_layout(5, "fix", fix).encode()):
            lines.append(format_line(t, src, raw))
    fix_payload = struct.pack(fix.fmt, 0, 1, 47.1, 8.5, 500.0, *([0.0] * 9), 2)
    count = [0] * UAVS
    for i in range(frames):
        uav = i % UAVS
        n = count[uav]
        count[uav] += 1
        gps = 1.4e9 + n * 0.05
        if n % 4 == 3:
            raw = DataFrame(5, (n // 4) % 256, gps, fix_payload).encode()
        else:
            raw = DataFrame(4, n % 256, gps, struct.pack("<Hfff", 1, 1013.0, 20.0, 50.0)).encode()
        t = gps + 0.03
        lines.append(format_line(t, SOURCES[uav], raw))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return len(lines)


def measure(url: str, capture: Path, typestore: Any, *, max_rows: int,
            synchronous: str | None) -> tuple[float, float]:
    """(frames per wall second, frames per CPU second of this process) replaying ``capture``."""
    with open_store(url, synchronous=synchronous) as store:
        cpu = time.process_time()
        result = replay_capture(capture, store, typestore, max_rows=max_rows)
        cpu = time.process_time() - cpu
        if store.count() != result.samples:
            raise RuntimeError(f"{url}: stored {store.count()} rows of {result.samples} samples")
    return result.frames_per_second, result.frames / cpu


def emit(name: str, value: float, baseline: str, baseline_value: float, unit: str) -> None:
    print(json.dumps({"name": name, "value": round(value, 1), "unit": unit,
                      "baseline": baseline, "baseline_value": round(baseline_value, 1),
                      "ratio": round(value / baseline_value, 2)}), flush=True)


def compare(label: str, make_url: Callable[[str], str], captures: tuple[Path, Path],
            typestore: Any, synchronous: str | None = None, cpu: bool = True) -> None:
    """Batched versus one commit per frame; with ``cpu``, also per CPU second (in-process
    backends only: a shared machine's other load does not count there)."""
    batched = measure(make_url("batched"), captures[0], typestore, max_rows=500,
                      synchronous=synchronous)
    single = measure(make_url("single"), captures[1], typestore, max_rows=1,
                     synchronous=synchronous)
    name, base = f"ingest_{label}_batched", f"ingest_{label}_commit_per_frame"
    emit(name, batched[0], base, single[0], "frames/s")
    if cpu:
        emit(f"{name}_cpu", batched[1], f"{base}_cpu", single[1], "frames/cpu-s")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small captures (< 20 s)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    frames, single_frames = (20_000, 300) if args.quick else (200_000, 3_000)
    typestore = load_typestore()
    with tempfile.TemporaryDirectory(prefix="uavmesh-bench-") as tmp:
        root = Path(tmp)
        big, small = root / "big.jsonl", root / "small.jsonl"
        build_capture(big, typestore, frames)
        build_capture(small, typestore, single_frames)
        for mode in ("NORMAL", "FULL"):
            compare(f"sqlite_wal_{mode.lower()}",
                    lambda tag, mode=mode: f"sqlite:///{root}/{mode}-{tag}.sqlite",
                    (big, small), typestore, synchronous=mode)
        if find_bindir() is None:
            print("no PostgreSQL server binaries: PostgreSQL skipped", file=sys.stderr)
            return 0
        started = time.perf_counter()
        with TempPostgres() as server:
            logging.getLogger(__name__).info("PostgreSQL up in %.1f s",
                                             time.perf_counter() - started)
            compare("postgresql", lambda _tag: server.create_database(), (big, small), typestore,
                    cpu=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
