"""Ingest an endless synthetic flight into STORE_URL, printing each committed batch.

Run by ``test_crash.py`` and killed with SIGKILL mid-stream. Output lines:
``committed <batch number> <samples committed so far>``, flushed right after each commit.
Sample ``i`` has seq ``i % 256`` and GPS time ``1000 + i / 100``.
"""

from __future__ import annotations

import struct
import sys

from uavmesh.clock import ManualClock
from uavmesh.codec import compile_layout
from uavmesh.ground import open_store
from uavmesh.ground.replay import make_ingestor
from uavmesh.ground.writer import Commit
from uavmesh.link import DataFrame, HostnameFrame, SpecFrame
from uavmesh.msgs import load_typestore

UAV = 0x0013A20040000001


def report(commit: Commit) -> None:
    sys.stdout.write(f"committed {commit.number} {commit.total_samples}\n")
    sys.stdout.flush()


def main(url: str) -> None:
    typestore = load_typestore()
    layout = compile_layout(typestore, "environ_msgs/msg/Pth")
    clock = ManualClock(0.0)
    with open_store(url) as store:
        # Batches by size only (500 rows), so the test can tell whole batches from torn ones.
        ingestor = make_ingestor(store, typestore, clock, on_commit=report, max_delay=3600.0)
        ingestor.receive(UAV, HostnameFrame("uav1").encode(), 0.0)
        ingestor.receive(UAV, SpecFrame.for_layout(4, "pth", layout).encode(), 0.0)
        i = 0
        while True:
            gps = 1000 + i / 100
            clock.set(gps + 0.05)
            payload = struct.pack("<Hfff", 1, float(i), 20.0, 50.0)
            ingestor.receive(UAV, DataFrame(4, i % 256, gps, payload).encode(), clock.now())
            i += 1


if __name__ == "__main__":
    main(sys.argv[1])
