"""``uavmesh ground --plan``: the closed loop with every part in its own process, as on hardware.

``uavmesh mesh`` stands in for the radios (each XBee a pseudo-terminal), two ``uavmesh uav
--config`` nodes fly simulated aircraft at real time, and ``uavmesh ground --config ...
--plan lawnmower`` stores their samples and plans for them. Nothing is shared but the ptys.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import pytest

from uavmesh.ground import link_stats, open_store
from uavmesh.mission.picture import FIX_TYPE, WIND_TYPE
from uavmesh.mission.tracks import GeoFrame
from uavmesh.msgs import ROLL_PLAN_TYPE, load_typestore
from uavmesh.timescale import unix_to_gps
from uavmesh.world.sensors import GeoOrigin

pytest.importorskip("digi.xbee")

ORIGIN = (46.5191, 6.5668, 400.0)
MAP = (100, 50)
STARTS = {"uav1": (30.0, 25.0, 0.0), "uav2": (70.0, 25.0, math.pi)}
FLIGHT_S = 40.0
"""How long each aircraft flies (real seconds)."""
ROUND_S = 2.0
BAUD = 115200
ENV = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2] / "src")}


def uavmesh(*args: str, err: TextIO | int = subprocess.PIPE) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "uavmesh.cli", *args],
                            stdout=subprocess.PIPE, stderr=err, text=True, env=ENV)


def stop(proc: subprocess.Popen[str], timeout: float = 30.0) -> tuple[str, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()


def start_mesh(directory: Path) -> tuple[subprocess.Popen[str], dict[str, dict[str, str]]]:
    """``uavmesh mesh`` with the ground 1 km south of the map and both aircraft over it."""
    nodes = ["ground:500,-1000,2"] + [f"{h}:{x * 10},{y * 10},100"
                                      for h, (x, y, _psi) in STARTS.items()]
    proc = uavmesh("mesh", "--dir", str(directory), "--seed", "5",
                   *[arg for node in nodes for arg in ("--node", node)])
    assert proc.stdout is not None
    info = {}
    for _ in nodes:
        line = json.loads(proc.stdout.readline())
        info[line["name"]] = line
    return proc, info


def uav_toml(hostname: str, port: str, ground: str, flights: Path) -> str:
    x, y, psi = STARTS[hostname]
    sensors = "".join(f'\n[[sensor]]\nkind = "sim.{kind}"\nrate_hz = {hz}\n'
                      for kind, hz in (("gps", 2.0), ("wind", 2.0), ("gas", 2.0), ("pth", 0.5)))
    return (f'hostname = "{hostname}"\n[radio]\nport = "{port}"\nbaud = {BAUD}\n'
            f'ground = "{ground}"\n[log]\ndir = "{flights}"\n[gps]\nrequire_fix = true\n'
            f"[sim]\nseed = {len(hostname) + int(hostname[-1])}\nstart = [{x}, {y}, {psi}]\n"
            f"origin = [{ORIGIN[0]}, {ORIGIN[1]}, {ORIGIN[2]}]\naltitude = 100.0\n"
            f"clock_rate = 1.0\nloiter_roll_deg = 30.0\nmap_size = [{MAP[0]}, {MAP[1]}]\n"
            + sensors)


def ground_toml(port: str, db: Path) -> str:
    return (f'[radio]\nport = "{port}"\nbaud = {BAUD}\n[store]\ndb = "sqlite:///{db}"\n'
            f'[plan]\nuavs = ["uav1", "uav2"]\nloiter_roll_deg = 30.0\n'
            f"[map]\norigin_latitude = {ORIGIN[0]}\norigin_longitude = {ORIGIN[1]}\n"
            f"origin_altitude_m = {ORIGIN[2]}\ncell_m = 10.0\nwidth = {MAP[0]}\n"
            f"height = {MAP[1]}\n")


def plan_arrivals(flights: Path, hostname: str) -> list[float]:
    """Each plan in ``hostname``'s flight log, as it first arrived: seconds before its start
    (negative: it arrived late)."""
    from rosbags.highlevel import AnyReader

    first: dict[int, float] = {}
    paths = sorted((flights / hostname).glob("*.mcap"))
    assert paths, f"no flight log of {hostname}"
    with AnyReader(paths, default_typestore=load_typestore()) as reader:
        for conn, logged_ns, raw in reader.messages():
            if conn.msgtype == ROLL_PLAN_TYPE:
                msg = reader.deserialize(raw, conn.msgtype)
                start = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                first.setdefault(int(msg.round_id), start - unix_to_gps(1e-9 * logged_ns))
    return list(first.values())


def wait_for(condition: Any, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.5)


def fix_spans(db: Path) -> dict[str, float]:
    """Seconds between the first and the last stored fix of each aircraft (0: none yet)."""
    if not db.exists():
        return dict.fromkeys(STARTS, 0.0)
    with open_store(f"sqlite:///{db}", create=False) as store:
        times = {h: [r.t for r in store.query(uav=h) if r.type == FIX_TYPE] for h in STARTS}
    return {h: max(t) - min(t) if t else 0.0 for h, t in times.items()}


@pytest.fixture
def closed_loop(tmp_path: Path) -> Iterator[dict[str, Any]]:
    """Run mesh, ground --plan and two uavs until both have flown FLIGHT_S seconds (start-up
    on a loaded machine takes a while, and the GPS needs its fix first); what each printed."""
    db, flights, log = tmp_path / "ground.sqlite", tmp_path / "flights", tmp_path / "ground.log"
    with ExitStack() as stack:
        mesh, info = start_mesh(tmp_path / "mesh")
        stack.callback(stop, mesh)
        config = tmp_path / "ground.toml"
        config.write_text(ground_toml(info["ground"]["port"], db))
        err = stack.enter_context(log.open("w"))
        ground = uavmesh("--log-level", "INFO", "ground", "--config", str(config), "--plan",
                         "lawnmower", "--quiet", err=err)
        stack.callback(stop, ground)
        wait_for(lambda: "planning for" in log.read_text(), 120.0, "the ground's planner")
        uavs = {}
        for h in STARTS:
            path = tmp_path / f"{h}.toml"
            path.write_text(uav_toml(h, info[h]["port"], info["ground"]["address"], flights))
            uavs[h] = uavmesh("uav", "--config", str(path))
            stack.callback(stop, uavs[h])
        wait_for(lambda: min(fix_spans(db).values()) >= FLIGHT_S, 240.0, "both flights")
        outs = {h: stop(p) for h, p in uavs.items()}
        time.sleep(1.0)  # the last rows reach the store
        ground_out, _ = stop(ground)
        yield {"ground": (ground.returncode, ground_out, log.read_text()),
               "uavs": {h: (uavs[h].returncode, *outs[h]) for h in uavs},
               "db": db, "flights": flights, "out": tmp_path}


def measure(closed_loop: dict[str, Any], summary: dict[str, Any]) -> dict[str, Any]:
    """Per aircraft: plans sent and applied (first arrivals; late: after their start), fixes
    stored, fixes off the map, how far it flew (cells) and its samples' delays (s)."""
    frame = GeoFrame(GeoOrigin(*ORIGIN))
    measured: dict[str, Any] = {"rounds": summary["rounds"], "late_rounds": summary["late_rounds"]}
    with open_store(f"sqlite:///{closed_loop['db']}", create=False) as store:
        stats = {s.uav: s for s in link_stats(store) if s.topic == "*"}
        for h in STARTS:
            rows = store.query(uav=h)
            fixes = [r for r in rows if r.type == FIX_TYPE]
            cells = np.array([frame.to_cells(r.fields["latitude"], r.fields["longitude"])
                              for r in fixes]).reshape(-1, 2)
            cell = np.rint(cells)
            off = ((cell[:, 0] < 0) | (cell[:, 0] >= MAP[0])
                   | (cell[:, 1] < 0) | (cell[:, 1] >= MAP[1]))
            plans = plan_arrivals(closed_loop["flights"], h)
            line = stats.get(h)
            measured[h] = {
                "plans_sent": summary["plans_sent"].get(h, 0), "plans_applied": len(plans),
                "plans_late": sum(1 for lead in plans if lead < 0),
                "fixes": len(fixes), "winds": sum(1 for r in rows if r.type == WIND_TYPE),
                "off_map_fixes": int(off.sum()),
                "spread_cells": float(np.ptp(cells, axis=0).max()) if len(cells) else 0.0,
                "delay_p50": line.delay_median if line else None,
                "delay_p95": line.delay_p95 if line else None,
            }
    return measured


@pytest.mark.slow
def test_both_aircraft_fly_the_ground_stations_plans(closed_loop: dict[str, Any]) -> None:
    code, out, log = closed_loop["ground"]
    assert code == 0, log
    summary = json.loads(out.strip().splitlines()[-1])
    measured = measure(closed_loop, summary)
    (closed_loop["out"] / "measured.json").write_text(json.dumps(measured, indent=1))
    print(json.dumps(measured))
    assert summary["error"] is None
    for h in STARTS:
        uav_code, _out, uav_err = closed_loop["uavs"][h]
        assert uav_code == 0, uav_err
        m = measured[h]
        assert m["fixes"] >= FLIGHT_S and m["winds"] >= FLIGHT_S, f"{h}: samples not stored"
        assert m["off_map_fixes"] == 0, f"{h} left the map"
        assert m["plans_applied"] >= 0.5 * FLIGHT_S / ROUND_S, f"{h}: {m}"
        # the loiter circles within ~1.5 cells: an aircraft that flew the plans went further
        assert m["spread_cells"] > 15.0, f"{h} did not fly the plans: {m}"
