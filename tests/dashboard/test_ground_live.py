"""``uavmesh ground --config ... --dashboard --foxglove``: the live views on an emulated XBee."""

from __future__ import annotations

import os
import re
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from ..ground.uavsim import SimUav
from .test_api import get

pytest.importorskip("digi.xbee")

BAUD = 115200


def _addresses(proc: subprocess.Popen[str]) -> dict[str, str]:
    assert proc.stderr is not None
    found: dict[str, str] = {}
    while len(found) < 2:
        line = proc.stderr.readline()
        if not line:
            raise AssertionError("the station ended before its live views were up")
        match = re.match(r"(dashboard|foxglove): (\S+)", line)
        if match:
            found[match.group(1)] = match.group(2)
    return found


def _fleet_packets(url: str, count: int, timeout: float = 30.0) -> int:
    deadline = time.monotonic() + timeout
    packets = 0
    while time.monotonic() < deadline:
        fleet = get(url + "api/fleet")[1]
        packets = fleet[0]["packets"] if fleet else 0
        if packets >= count:
            break
        time.sleep(0.1)
    return packets


@pytest.mark.slow
def test_the_station_serves_its_rows_live(tmp_path: Path, typestore: Any) -> None:
    import websockets.sync.client

    from uavmesh.radio import XBeeTransport
    from uavmesh.radio.emulator import EmulatorConfig, MeshEmulator

    with MeshEmulator(EmulatorConfig(seed=3)) as mesh:
        ground = mesh.add_node("ground", (0, 0))
        node = mesh.add_node("uav1", (300, 0, 100))
        config = tmp_path / "ground.toml"
        config.write_text(f'[radio]\nport = "{ground.port}"\nbaud = {BAUD}\n'
                          f'[store]\ndb = "sqlite:///{tmp_path / "live.sqlite"}"\n')
        env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2] / "src")}
        proc = subprocess.Popen(
            [sys.executable, "-m", "uavmesh.cli", "ground", "--config", str(config), "--quiet",
             "--dashboard", "127.0.0.1:0", "--foxglove", "127.0.0.1:0"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
        )
        try:
            views = _addresses(proc)
            with XBeeTransport(node.port, BAUD) as radio:
                uav = SimUav(radio, "uav1", typestore, int(ground.address))
                code, _ = uav.add_sensor("pth", "environ_msgs/msg/Pth")
                uav.wait_acked(timeout=60)
                for i in range(10):
                    uav.publish(code, 7000.0 + i, struct.pack("<Hfff", 3, i, 1.0, 2.0))
                    time.sleep(0.01)
                assert _fleet_packets(views["dashboard"], 10) == 10
            with websockets.sync.client.connect(
                    views["foxglove"], subprotocols=["foxglove.sdk.v1"], open_timeout=10) as ws:
                advertised = ""
                while "/uav1/pth" not in advertised:
                    advertised += str(ws.recv(timeout=10))
        finally:
            proc.send_signal(signal.SIGTERM)
            _out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
