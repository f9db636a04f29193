"""Closed-loop mission benchmark: the paced clock against a fixed one, idle and loaded.

For 3 and 10 UAVs, ``--duration`` simulated seconds (default 120) at ``--speed`` (default 5),
on an idle machine and with two busy-loop processes beside it, runs the mission twice: paced
(the default: the clock slows while the pipeline falls behind) and with ``--fixed-speed``
(the baseline, measured in the same run). Prints one JSON object per mission: speed
achieved, wall time, uplink delay p50/p95 (worst aircraft), plans applied, aircraft that left
the map, the machine's load average as it ended (``load_avg``, 1 min) and the share of its
CPU time the hypervisor took while the mission ran (``cpu_steal_pct``, from ``/proc/stat``;
None elsewhere): wall times on a shared or virtual machine mean little without them (on this
project's VM the same 300-s mission took 38 s at 0 % steal and 75 s at 22 %). ``--quick``:
3 UAVs, 40 simulated s, paced and fixed, idle and loaded.

Each mission runs with the fleet in the mission's process and as processes (``--processes``:
``uavmesh mesh`` and one ``uavmesh uav`` per aircraft), the ``fleet`` column; ``--fleet``
picks one. ``total_wall_s`` includes the start-up (the processes' imports) and the report.
``--targets``: the issue's targets instead, idle, in both fleets: 3 UAVs for 300 simulated s
as fast as the machine keeps up (``--speed max``), and 10 UAVs at ``--realtime``;
``--targets --uavs 3`` runs one of them.
"""

from __future__ import annotations

import argparse
import json
import logging
import multiprocessing as mp
import os
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from uavmesh.mission.config import MAX_SPEED, MissionConfig
from uavmesh.mission.runner import Mission


def _spin() -> None:
    while True:
        pass


@contextmanager
def busy_loops(n: int) -> Iterator[None]:
    """``n`` processes spinning on the CPU for as long as the block runs."""
    procs = [mp.Process(target=_spin, daemon=True) for _ in range(n)]
    for p in procs:
        p.start()
    try:
        yield
    finally:
        for p in procs:
            p.terminate()
            p.join()


FLEETS = {"in-process": False, "processes": True}


def cpu_ticks() -> list[int] | None:
    """The machine's CPU time counters (``/proc/stat``'s first line), None where there are
    none."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
    except OSError:
        return None
    return [int(v) for v in fields[1:9]] if fields and fields[0] == "cpu" else None


def steal_pct(before: list[int] | None, after: list[int] | None) -> float | None:
    """The hypervisor's share (steal, the 8th counter) of all CPU time between two reads."""
    if before is None or after is None:
        return None
    total = sum(after) - sum(before)
    return round(100.0 * (after[7] - before[7]) / total, 1) if total > 0 else None


def fly(uavs: int, duration: float, speed: float, paced: bool, seed: int,
        processes: bool = False, realtime: bool = False) -> dict[str, Any]:
    started = time.monotonic()
    ticks = cpu_ticks()
    with tempfile.TemporaryDirectory(prefix="uavmesh-bench-mission-") as tmp:
        config = MissionConfig(uavs=uavs, duration_s=duration, speed=speed, seed=seed,
                               out_dir=Path(tmp) / "run", view="off", paced=paced,
                               processes=processes, realtime=realtime)
        result = Mission(config).run()
    total = time.monotonic() - started
    summary = result.summary()
    per_uav = summary["per_uav"].values()
    p50 = [u["delay_median"] for u in per_uav if u["delay_median"] is not None]
    p95 = [u["delay_p95"] for u in per_uav if u["delay_p95"] is not None]
    return {
        "speed_achieved": round(result.speed_achieved or 0.0, 2), "wall_s": round(result.wall_s, 1),
        "total_wall_s": round(total, 1),
        "delay_p50_s": round(max(p50), 2) if p50 else None,
        "delay_p95_s": round(max(p95), 2) if p95 else None,
        "plans_sent": summary["plans"]["sent"], "plans_applied": summary["plans"]["applied"],
        "plans_resent": summary["plans"]["resent"],
        "left_map": sum(1 for u in per_uav if u["left_map_at"] is not None),
        "information_gain": round(result.information_gain, 4),
        "load_avg": round(os.getloadavg()[0], 2),  # the machine's, as the mission ends
        "cpu_steal_pct": steal_pct(ticks, cpu_ticks()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 UAVs, 40 simulated s")
    parser.add_argument("--duration", type=float, default=120.0)
    parser.add_argument("--speed", type=float, default=5.0)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--fleet", choices=(*FLEETS, "both"), default="both")
    parser.add_argument("--targets", action="store_true",
                        help="3 UAVs 300 s at --speed max, 10 UAVs at --realtime (idle)")
    parser.add_argument("--uavs", type=int, choices=(3, 10), default=None,
                        help="with --targets: only the target of this many UAVs")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    fleets = list(FLEETS) if args.fleet == "both" else [args.fleet]
    if args.targets:
        targets(fleets, args.duration, args.seed, args.uavs)
        return
    sizes = (3,) if args.quick else (3, 10)
    duration = 40.0 if args.quick else args.duration
    for load in (0, 2):
        for uavs in sizes:
            for paced in (True, False):
                for fleet in fleets:
                    with busy_loops(load):
                        row = fly(uavs, duration, args.speed, paced, args.seed, FLEETS[fleet])
                    print(json.dumps({"bench": "mission", "uavs": uavs, "duration_s": duration,
                                      "speed": args.speed, "busy_loops": load, "fleet": fleet,
                                      "clock": "paced" if paced else "fixed (baseline)", **row}),
                          flush=True)


def targets(fleets: list[str], realtime_duration: float, seed: int,
            only: int | None = None) -> None:
    """The issue's idle targets, each fleet in turn (same run); ``only``: the one of that
    many UAVs."""
    runs = [(3, 300.0, MAX_SPEED, False), (10, realtime_duration, 1.0, True)]
    for uavs, duration, speed, realtime in runs:
        if only is not None and uavs != only:
            continue
        for fleet in fleets:
            row = fly(uavs, duration, speed, True, seed, FLEETS[fleet], realtime=realtime)
            print(json.dumps({"bench": "mission-targets", "uavs": uavs, "duration_s": duration,
                              "speed": "realtime" if realtime else "max", "fleet": fleet,
                              **row}), flush=True)


if __name__ == "__main__":
    main()
