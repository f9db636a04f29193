"""A spec flood beside a genuine UAV: how late do the genuine samples reach the store?

A live :class:`~uavmesh.ground.GroundStation` on a loopback radio with a SQLite store (WAL,
``synchronous=NORMAL``). A genuine UAV sends a PTH sample at 50 Hz; a hostile neighbour with a
registered hostname sends 100 specs/s, each naming a fresh unknown type. The delay of a
genuine sample is the wall time from its GPS stamp (its send time) to its row being committed
and published on the station's feed.

Three runs in one process: ``flood`` (this code: no suggestions on the radio path, refusals
rate-limited), ``no_flood`` (the baseline: the UAV alone) and ``flood_suggest_every_spec``
(the old cost: a typestore search for "did you mean" on every spec and no refusal limit).
Prints one JSON object per result (docs/CONVENTIONS.md); ``--quick`` runs 3 s each.
"""

from __future__ import annotations

import argparse
import json
import logging
import struct
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import uavmesh.link.refusals as refusals
from uavmesh.codec import compile_layout
from uavmesh.ground.schema import Row
from uavmesh.ground.station import DEFAULT_LIMITS, GroundStation
from uavmesh.ground.store import open_store
from uavmesh.link import DataFrame, HostnameFrame, SessionLimits, SpecFrame
from uavmesh.link.frames import SENSOR_CODES
from uavmesh.msgs import load_typestore
from uavmesh.radio import LoopbackNetwork

UAV_HZ = 50.0
FLOOD_HZ = 100.0


def run(typestore: Any, seconds: float, *, flood: bool, limits: SessionLimits,
        workdir: Path, label: str) -> dict[str, float]:
    network = LoopbackNetwork(max_payload=256)
    ground = network.join(name="ground")
    uav, hostile = network.join(name="uav1"), network.join(name="nasty")
    dest = int(ground.address)
    layout = compile_layout(typestore, "environ_msgs/msg/Pth")
    delays: list[float] = []

    def committed(row: Row) -> None:
        delays.append(time.time() - row.t)

    with open_store(f"sqlite:///{workdir / (label + '.sqlite')}") as store:
        station = GroundStation(ground, store, typestore, limits=limits).start()
        station.subscribe(committed, uav="uav1")
        uav.send(dest, HostnameFrame("uav1").encode())
        uav.send(dest, SpecFrame.for_layout(4, "pth", layout).encode())
        hostile.send(dest, HostnameFrame("nasty").encode())
        network.flush()
        station.flush()
        start = time.monotonic()
        sent = specs = 0
        payload = struct.pack("<Hfff", 7, 1013.0, 20.0, 50.0)
        while (now := time.monotonic() - start) < seconds:
            if sent <= now * UAV_HZ:
                uav.send(dest, DataFrame(4, sent % 256, time.time(), payload).encode())
                sent += 1
            if flood and specs <= now * FLOOD_HZ:
                code = SENSOR_CODES[1 + specs % (len(SENSOR_CODES) - 1)]
                spec = SpecFrame(code, f"environ_msgs/msg/Flood{specs}", "x", bytes(4))
                hostile.send(dest, spec.encode())
                specs += 1
            time.sleep(0.001)
        network.flush()
        station.flush(30.0)
        station.close()
        stored = store.count()
    network.close()
    array = np.array(delays) if delays else np.array([np.nan])
    return {"p95": float(np.percentile(array, 95)), "sent": sent, "stored": stored,
            "specs": specs, "max": float(np.max(array))}


def emit(name: str, value: float, unit: str, baseline: str, baseline_value: float) -> None:
    print(json.dumps({"name": name, "value": round(value, 4), "unit": unit,
                      "baseline": baseline, "baseline_value": round(baseline_value, 4),
                      "ratio": round(value / baseline_value, 2) if baseline_value else None}),
          flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 s per run (< 20 s)")
    parser.add_argument("--seconds", type=float, default=30.0)
    args = parser.parse_args(argv)
    seconds = 3.0 if args.quick else args.seconds
    logging.disable(logging.WARNING)  # the refusals would flood the terminal
    typestore = load_typestore()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        base = run(typestore, seconds, flood=False, limits=DEFAULT_LIMITS, workdir=work,
                   label="base")
        flood = run(typestore, seconds, flood=True, limits=DEFAULT_LIMITS, workdir=work,
                    label="flood")
        refusals.SUGGESTION_INTERVAL_S = 0.0  # the old radio path: a search per spec ...
        unlimited = SessionLimits(refusal_burst=10**9, refusal_rate=1e9)  # ... no limit
        old = run(typestore, seconds, flood=True, limits=unlimited, workdir=work, label="old")
    emit("spec_flood_genuine_delay_p95", flood["p95"], "s", "no_flood", base["p95"])
    emit("spec_flood_genuine_stored", flood["stored"], "rows", "sent", flood["sent"])
    emit("spec_flood_suggest_every_spec_delay_p95", old["p95"], "s", "no_flood", base["p95"])
    emit("spec_flood_suggest_every_spec_stored", old["stored"], "rows", "sent", old["sent"])
    return 0 if flood["p95"] < 1.0 and flood["stored"] == flood["sent"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
