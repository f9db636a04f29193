"""``uavmesh ground --config``: the live station on an emulated XBee, end to end."""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from uavmesh.ground import open_store

from .uavsim import SimUav

pytest.importorskip("digi.xbee")

BAUD = 115200


def wait_for_rows(db: Path, count: int, timeout: float = 30.0) -> bool:
    """Poll the station's store, from this process, while the station writes it."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with open_store(f"sqlite:///{db}", create=False) as store:
            if store.count() >= count:
                return True
        time.sleep(0.1)
    return False


@pytest.mark.slow
def test_live_station_on_an_emulated_xbee(tmp_path: Path, typestore: Any) -> None:
    from uavmesh.radio import XBeeTransport
    from uavmesh.radio.emulator import EmulatorConfig, MeshEmulator

    db = tmp_path / "live.sqlite"
    capture = tmp_path / "live.jsonl"
    with MeshEmulator(EmulatorConfig(seed=3)) as mesh:
        ground = mesh.add_node("ground", (0, 0))
        node = mesh.add_node("uav1", (300, 0, 100))
        config = tmp_path / "ground.toml"
        config.write_text(f'[radio]\nport = "{ground.port}"\nbaud = {BAUD}\n'
                          f'[store]\ndb = "sqlite:///{db}"\n[capture]\npath = "{capture}"\n')
        env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2] / "src")}
        proc = subprocess.Popen(
            [sys.executable, "-m", "uavmesh.cli", "ground", "--config", str(config)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        )
        try:
            with XBeeTransport(node.port, BAUD) as radio:
                uav = SimUav(radio, "uav1", typestore, int(ground.address))
                code, _ = uav.add_sensor("pth", "environ_msgs/msg/Pth")
                uav.wait_acked(timeout=60)
                sent = 0
                for i in range(40):
                    sent += uav.publish(code, 7000.0 + i, struct.pack("<Hfff", 3, i, 1.0, 2.0))
                    time.sleep(0.01)
                assert sent == 40
                assert wait_for_rows(db, 40), "rows did not arrive"
        finally:
            proc.send_signal(signal.SIGTERM)
            _out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    with open_store(f"sqlite:///{db}", create=False) as store:
        rows = store.query(uav="uav1", topic="pth")
        assert [r.fields["pressure"] for r in rows] == [float(i) for i in range(40)]
    lines = capture.read_text().splitlines()
    assert len(lines) >= 42  # hostname, spec(s) and every data frame were recorded
