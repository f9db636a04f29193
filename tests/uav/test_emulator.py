"""A UAV node over the mesh emulator (digi-xbee via XBeeTransport) to a ReceiverSession."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from rosbags.typesys.store import Typestore

from uavmesh.clock import ScaledClock
from uavmesh.radio import XBeeTransport
from uavmesh.radio.emulator import EmulatorConfig, MeshEmulator
from uavmesh.sim import SIMULATOR
from uavmesh.uav import UavNode, gps_to_unix, parse_config

from .helpers import GroundReceiver, node_config

GROUND_ADDR = 0x0013A20000000001
SENSORS = [
    {"kind": "sim.gps", "rate_hz": 1.0},
    {"kind": "sim.pth", "rate_hz": 2.0},
    {"kind": "sim.wind", "rate_hz": 2.0},
    {"kind": "sim.gas", "rate_hz": 2.0},
]


@pytest.fixture
def mesh(tmp_path: Path) -> Iterator[MeshEmulator]:
    (tmp_path / "mesh").mkdir()
    emulator = MeshEmulator(EmulatorConfig(seed=7), link_dir=tmp_path / "mesh")
    emulator.add_node("ground", (0.0, 0.0, 0.0), address=GROUND_ADDR)
    emulator.add_node("plane1", (600.0, 0.0, 100.0))
    emulator.start()
    yield emulator
    emulator.stop()


@pytest.fixture
def ground(mesh: MeshEmulator, typestore: Typestore) -> Iterator[GroundReceiver]:
    transport = XBeeTransport(mesh.node("ground").port, 115200)
    receiver = GroundReceiver(transport, typestore)
    yield receiver
    receiver.close()
    transport.close()


def make_node(tmp_path: Path, mesh: MeshEmulator, typestore: Typestore, **sections: Any) -> UavNode:
    port = mesh.node("plane1").port
    doc = node_config(tmp_path, sim={"seed": 5}, sensor=SENSORS, **sections)
    doc["radio"] = {"port": port, "baud": 115200, "ground": f"{GROUND_ADDR:016X}"}
    config = parse_config(doc)
    transport = XBeeTransport(port, 115200, reconnect_max=0.5)
    return UavNode(
        config, transport=transport, typestore=typestore, clock=ScaledClock(4.0),
        own_transport=True, simulator=SIMULATOR,
    )


def test_node_over_the_mesh_emulator(
    tmp_path: Path, mesh: MeshEmulator, ground: GroundReceiver, typestore: Typestore
) -> None:
    node = make_node(tmp_path, mesh, typestore)
    node.start()
    try:
        assert ground.wait_for(lambda: len(ground.topics("plane1")) == 4)
        assert ground.wait_for(lambda: len(ground.samples_of("plane1", "pth")) >= 5)
        assert ground.wait_for(lambda: len(ground.samples_of("plane1", "gps/fix")) >= 3)
    finally:
        node.stop()
    assert ground.topics("plane1") == {
        "gps/fix": "sensor_msgs/msg/NavSatFix",
        "pth": "environ_msgs/msg/Pth",
        "wind": "environ_msgs/msg/Wind",
        "gas": "environ_msgs/msg/Gas",
    }
    fix = ground.samples_of("plane1", "gps/fix")[-1].message()
    origin_lat, origin_lon, _ = node.config.sim_or_default.origin
    assert abs(fix.latitude - origin_lat) < 0.01 and abs(fix.longitude - origin_lon) < 0.01
    wind = ground.samples_of("plane1", "wind")[-1]
    assert wind.fields()["airspeed"] == pytest.approx(20.0)
    for sample in ground.samples_of("plane1", "pth"):  # GPS time: sampled on this node's clock
        assert abs(gps_to_unix(sample.gps_time) - node.clock.now()) < 120.0


@pytest.mark.slow
def test_unplugged_radio_bounds_queues_and_recovers(
    tmp_path: Path, mesh: MeshEmulator, ground: GroundReceiver, typestore: Typestore
) -> None:
    node = make_node(tmp_path, mesh, typestore, transmit={"queue": 4})
    node.start()
    transmitter = node.transmitter
    assert transmitter is not None
    try:
        assert ground.wait_for(lambda: len(ground.samples_of("plane1", "pth")) >= 3)
        mesh.unplug("plane1")
        time.sleep(3.0)  # 12 simulated seconds with the USB cable pulled
        stats = transmitter.stats()
        assert stats.radio_unavailable >= 1
        assert all(c.queue.depth <= 4 for c in stats.channels.values())
        assert stats.dropped > 0
        assert all(r.failures == 0 for r in node.runners)  # sensors never noticed
        before = len(ground.samples_of("plane1", "pth"))
        mesh.replug("plane1")
        assert ground.wait_for(lambda: len(ground.samples_of("plane1", "pth")) >= before + 5, 30.0)
    finally:
        node.stop()
    logged = node.stats()["flight_log"]
    assert logged["written"] > 0 and logged["dropped"] == 0  # the log never depended on the radio
