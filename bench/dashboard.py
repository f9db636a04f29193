"""Live dashboard benchmark: sample-to-browser latency, and what a browser costs a mission.

1. ``latency``: a ground station on a loopback radio, one aircraft sending ``--samples``
   PTH samples at 10 Hz; the time from each sample's arrival at the station (its ``t_rx``,
   stamped by the radio) to its appearance in the page (headless chromium), median and p95.
   This includes the station's batched commit (at most 50 ms) and the WebSocket's rate limit
   (at most five updates a second).
2. ``cpu``: a 3-UAV mission (``--duration`` simulated s at a fixed ``--speed``), run in
   this process without the dashboard, with it but no browser, and with one browser
   following it; the process's CPU seconds (user + system) while the fleet flies (start-up
   and report left out: they swamp the difference; the browser's own CPU not counted), the
   least of ``--repeat`` interleaved runs each.
   ``--screenshot PATH``: one more (paced) mission with the browser, saving the page at 80 %
   of it.

Prints one JSON object per result line. Needs chromium at /usr/bin/chromium.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from playwright.sync_api import Browser, sync_playwright

from uavmesh.clock import SystemClock
from uavmesh.codec import compile_layout
from uavmesh.dashboard import Dashboard, parse_listen
from uavmesh.ground.station import GroundStation
from uavmesh.ground.store import open_store
from uavmesh.link.endpoint import LinkEndpoint
from uavmesh.link.receiver import ReceiverSession
from uavmesh.link.sender import SenderSession
from uavmesh.msgs import load_typestore
from uavmesh.radio import LoopbackNetwork
from uavmesh.timescale import gps_to_unix, unix_to_gps

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking"]
PTH = "environ_msgs/msg/Pth"


def emit(**result: Any) -> None:
    print(json.dumps(result), flush=True)


def launch(playwright: Any) -> Browser:
    return playwright.chromium.launch(executable_path=CHROMIUM, headless=True,
                                      args=CHROMIUM_ARGS)


class Uplink:
    """One aircraft's uplink: hostname, spec handshake, then data frames."""

    def __init__(self, network: LoopbackNetwork, ground: int, typestore: Any) -> None:
        self.transport = network.join(name="uav1")
        self.ground = ground
        address = int(self.transport.address)
        self.session = SenderSession("uav1", SystemClock(), max_payload=256, address=address,
                                     peer=ground)
        downlink = ReceiverSession(typestore, SystemClock(), max_payload=256, address=address)
        self.endpoint = LinkEndpoint(downlink)
        self.endpoint.add_sender(ground, self.session)
        self._lock = threading.Lock()
        self.transport.add_receive_callback(self._on_receive)
        self.code = self.session.add_sensor("pth", compile_layout(typestore, PTH, 256))

    def _on_receive(self, source: int, payload: bytes, rx_time: float) -> None:
        with self._lock:
            result = self.endpoint.receive(source, payload, rx_time)
        for reply in result.replies:
            self.transport.send(source, reply)

    def handshake(self, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while not self.session.all_acked:
            if time.monotonic() > deadline:
                raise RuntimeError("the station did not acknowledge the spec")
            with self._lock:
                due = self.endpoint.poll()
            for dest, frame in due:
                self.transport.send(dest, frame)
            time.sleep(0.01)

    def publish(self, i: int) -> None:
        payload = struct.pack("<Hfff", 7, 1000.0 + i, 20.0, 50.0)
        with self._lock:
            frame = self.session.data(self.code, unix_to_gps(time.time()), payload)
        if frame is not None:
            self.transport.send(self.ground, frame)


def latency(browser: Browser, count: int) -> None:
    typestore = load_typestore()
    with tempfile.TemporaryDirectory() as tmp, \
            open_store(f"sqlite:///{Path(tmp) / 'bench.sqlite'}") as store:
        network = LoopbackNetwork(max_payload=256)
        ground = network.join(name="ground")
        with GroundStation(ground, store, typestore, to_gps=unix_to_gps), \
                Dashboard(parse_listen("127.0.0.1:0"), store=store) as board, \
                store.feed.subscribe(board.state.on_row):
            uav = Uplink(network, int(ground.address), typestore)
            uav.handshake()
            page = browser.new_page()
            page.goto(board.url)
            page.wait_for_function("window.uavmesh && window.uavmesh.updates > 0")
            for i in range(count):
                uav.publish(i)
                time.sleep(0.1)
            time.sleep(1.5)
            rendered = page.evaluate("window.uavmesh.rendered")
            page.close()
            rows = {(r.seq, r.t): r.t_rx for r in store.query(uav="uav1", topic="pth")}
        network.close()
    delays = np.array([r["at"] / 1e3 - gps_to_unix(rows[(r["seq"], r["t"])])
                       for r in rendered if (r["seq"], r["t"]) in rows])
    emit(bench="dashboard", result="latency", samples=count, seen=int(delays.size),
         median_ms=round(float(np.median(delays)) * 1e3, 1),
         p95_ms=round(float(np.percentile(delays, 95)) * 1e3, 1),
         max_ms=round(float(delays.max()) * 1e3, 1))


def mission(browser: Browser | None, args: argparse.Namespace, *, dashboard: bool,
            screenshot: Path | None = None) -> dict[str, Any]:
    """One mission in a child process; its CPU seconds (and the wall time). The CPU runs fly
    at a fixed speed (the same work per wall second); the screenshot's run is paced."""
    scratch = tempfile.mkdtemp(prefix="uavmesh-dash-bench-")
    out = Path(scratch) / "m"
    command = [sys.executable, "-m", "uavmesh.cli", "mission", "--uavs", "3", "--quiet",
               "--duration", str(args.duration), "--speed", str(args.speed),
               "--policy", "lawnmower", "--out", str(out)]
    if screenshot is None:
        command.append("--fixed-speed")
    if dashboard:
        command += ["--dashboard", "127.0.0.1:0"]
    before = os.times()
    start = time.monotonic()
    child = subprocess.Popen(command, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                             text=True)
    assert child.stderr is not None
    page = None
    if dashboard and browser is not None:
        for line in child.stderr:
            found = re.search(r"dashboard: (http://\S+)", line)
            if found:
                page = browser.new_page(viewport={"width": 1500, "height": 900})
                page.goto(found.group(1))
                break
    if page is not None and screenshot is not None:
        page.wait_for_function(f"(window.uavmesh.progress || {{}}).t >= {0.8 * args.duration}",
                               timeout=600_000)
        page.screenshot(path=str(screenshot), full_page=True)
    child.stderr.read()
    child.wait()
    if page is not None:
        page.close()
    after = os.times()
    shutil.rmtree(scratch, ignore_errors=True)
    cpu = (after.children_user - before.children_user) + (after.children_system
                                                            - before.children_system)
    return {"cpu_s": round(cpu, 2), "wall_s": round(time.monotonic() - start, 2),
            "rc": child.returncode}


def flight_cpu(browser: Browser | None, args: argparse.Namespace, *,
               dashboard: bool) -> dict[str, Any]:
    """One mission in this process; the process's CPU seconds while the fleet flies (from
    the mission's start to the end of its simulated time: no start-up, no report)."""
    from uavmesh.mission.config import MissionConfig
    from uavmesh.mission.runner import Mission

    scratch = tempfile.mkdtemp(prefix="uavmesh-dash-bench-")
    out = Path(scratch) / "m"
    config = MissionConfig(uavs=3, duration_s=args.duration, speed=args.speed, paced=False,
                           policy="lawnmower", out_dir=out, view="off")
    board = Dashboard(parse_listen("127.0.0.1:0"), db_url=config.db).start() if dashboard else None
    page = None
    if board is not None and browser is not None:
        page = browser.new_page(viewport={"width": 1500, "height": 900})
        page.goto(board.url)
    mission = Mission(config, live=None if board is None else board.state)
    runner = threading.Thread(target=mission.run, name="bench-mission")
    runner.start()
    while mission.live is None and runner.is_alive():
        time.sleep(0.02)
    live = mission.live
    assert live is not None
    cpu0, wall0 = time.process_time(), time.monotonic()
    server_cpu0 = None if board is None else board.server.thread_cpu_s()
    while runner.is_alive() and unix_to_gps(live.clock.now()) - live.gps0 < args.duration:
        time.sleep(0.02)
    cpu1, wall1 = time.process_time(), time.monotonic()
    server_cpu = None if board is None else board.server.thread_cpu_s()
    runner.join()
    if page is not None:
        page.close()
    if board is not None:
        board.close()
    shutil.rmtree(scratch, ignore_errors=True)
    result = {"cpu_s": round(cpu1 - cpu0, 2), "wall_s": round(wall1 - wall0, 2)}
    if server_cpu is not None:
        result["server_thread_cpu_s"] = round(server_cpu - server_cpu0, 3)
    return result


def on_row_cost() -> None:
    """What the live state costs the station's commit thread per row (a NavSatFix row)."""
    from uavmesh.dashboard import LiveState
    from uavmesh.ground.schema import Row, Sample

    layout = compile_layout(load_typestore(), "sensor_msgs/msg/NavSatFix", 256)
    state = LiveState()
    rows = [Row.from_sample(Sample(layout, "uav1", "gps/fix", 1e9 + i, 1e9 + i + 0.1, i % 256,
                                   (0, 1, 45.0 + i * 1e-6, 7.0, 100.0, *[0.0] * 9, 0)))
            for i in range(20_000)]
    start = time.process_time()
    for row in rows:
        state.on_row(row)
    per_row = (time.process_time() - start) / len(rows)
    emit(bench="dashboard", result="on_row_cost", us_per_row=round(per_row * 1e6, 1))


def cpu(browser: Browser, args: argparse.Namespace) -> None:
    """Each configuration ``--repeat`` times, interleaved (the machine's load drifts); the
    least CPU of each is compared."""
    configs = {"no_dashboard": (None, False), "dashboard_no_browser": (None, True),
               "dashboard_one_browser": (browser, True)}
    runs: dict[str, list[dict[str, Any]]] = {name: [] for name in configs}
    for _ in range(args.repeat):
        for name, (with_browser, dashboard) in configs.items():
            runs[name].append(flight_cpu(with_browser, args, dashboard=dashboard))
    best = {name: min(r["cpu_s"] for r in done) for name, done in runs.items()}
    for name, done in runs.items():
        emit(bench="dashboard", result="flight_cpu", run=name, uavs=3,
             duration_s=args.duration, speed=args.speed, cpu_s=best[name],
             cpu_s_runs=[r["cpu_s"] for r in done], wall_s_runs=[r["wall_s"] for r in done],
             server_thread_cpu_s_runs=[r.get("server_thread_cpu_s") for r in done],
             vs_no_dashboard_pct=round(100.0 * (best[name] / best["no_dashboard"] - 1.0), 1))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--duration", type=float, default=60.0, help="simulated s")
    parser.add_argument("--speed", type=float, default=5.0)
    parser.add_argument("--repeat", type=int, default=2, help="missions per configuration")
    parser.add_argument("--screenshot", type=Path, metavar="PNG")
    parser.add_argument("--only", choices=["latency", "cpu", "none"],
                        help="one part (none: only the --screenshot run)")
    args = parser.parse_args()
    if not Path(CHROMIUM).is_file():
        print(f"no chromium at {CHROMIUM}", file=sys.stderr)
        return 2
    with sync_playwright() as playwright:
        browser = launch(playwright)
        if args.only in (None, "latency"):
            latency(browser, args.samples)
        if args.only in (None, "cpu"):
            on_row_cost()
            cpu(browser, args)
        if args.screenshot is not None:
            run = mission(browser, args, dashboard=True, screenshot=args.screenshot)
            emit(bench="dashboard", result="screenshot", path=str(args.screenshot), **run)
        browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
