"""The Cyclone DDS bus: ROS 2 names and wire format, and a sensor in a separate process."""

from __future__ import annotations

import os
import random
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys.store import Typestore

from uavmesh.clock import ManualClock
from uavmesh.radio import Address, LoopbackNetwork
from uavmesh.sim import SIMULATOR
from uavmesh.uav import UavNode, parse_config
from uavmesh.uav.bus import BusMessage, PublisherInfo
from uavmesh.uav.dds import LOOPBACK, DdsBus, IdlTypes, cyclone_config, is_loopback
from uavmesh.uav.errors import BusError
from uavmesh.uav.names import dds_topic, dds_type_name, topic_from_dds, type_from_dds
from uavmesh.uav.sensor import Publisher

from .helpers import GROUND_ADDRESS, GroundReceiver, node_config


def wait(predicate: Callable[[], bool], timeout: float = 20.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def test_ros2_names() -> None:
    assert dds_topic("pth") == "rt/pth" and dds_topic("/gps/fix") == "rt/gps/fix"
    assert topic_from_dds("rt/gps/fix") == "gps/fix" and topic_from_dds("rq/x") is None
    assert dds_type_name("environ_msgs/msg/Pth") == "environ_msgs::msg::dds_::Pth_"
    assert type_from_dds("sensor_msgs::msg::dds_::NavSatFix_") == "sensor_msgs/msg/NavSatFix"
    assert type_from_dds("Pth") is None


def test_idl_classes_speak_ros2_cdr(typestore: Typestore) -> None:
    idl = IdlTypes(typestore)
    cls = idl.get("sensor_msgs/msg/NavSatFix")
    assert cls.__idl_typename__ == "sensor_msgs::msg::dds_::NavSatFix_"
    fix: Any = typestore.types["sensor_msgs/msg/NavSatFix"](
        header=typestore.types["std_msgs/msg/Header"](
            stamp=typestore.types["builtin_interfaces/msg/Time"](sec=5, nanosec=6), frame_id="gps"
        ),
        status=typestore.types["sensor_msgs/msg/NavSatStatus"](status=0, service=1),
        latitude=46.5,
        longitude=6.5,
        altitude=400.0,
        position_covariance=np.arange(9.0),
        position_covariance_type=2,
    )
    cdr = bytes(typestore.serialize_cdr(fix, "sensor_msgs/msg/NavSatFix"))
    sample: Any = cls.deserialize(cdr)
    assert sample.header.frame_id == "gps" and sample.latitude == 46.5
    assert bytes(sample.serialize(use_version_2=False)) == cdr  # byte-identical ROS 2 CDR
    scan_cls = idl.get("sensor_msgs/msg/LaserScan")  # sequences of float32
    scan = typestore.types["sensor_msgs/msg/LaserScan"](
        header=fix.header,
        angle_min=0.0,
        angle_max=1.0,
        angle_increment=0.1,
        time_increment=0.0,
        scan_time=0.1,
        range_min=0.0,
        range_max=10.0,
        ranges=np.linspace(0, 1, 7, dtype=np.float32),
        intensities=np.zeros(0, np.float32),
    )
    raw = bytes(typestore.serialize_cdr(scan, "sensor_msgs/msg/LaserScan"))
    assert bytes(scan_cls.deserialize(raw).serialize(use_version_2=False)) == raw


@pytest.fixture
def two_buses(dds_env: int, typestore: Typestore) -> Iterator[tuple[DdsBus, DdsBus]]:
    a = DdsBus(typestore, domain_id=dds_env)
    b = DdsBus(typestore, domain_id=dds_env)
    a.start()
    b.start()
    yield a, b
    a.close()
    b.close()


def test_publishers_are_discovered_and_messages_cross(
    two_buses: tuple[DdsBus, DdsBus], typestore: Typestore
) -> None:
    a, b = two_buses
    seen: list[PublisherInfo] = []
    got: list[BusMessage] = []
    b.on_publisher(seen.append)
    b.subscribe(None, got.append)
    clock = ManualClock()
    pth = Publisher(a, clock, "environ_msgs/msg/Pth", "pth")
    raw = Publisher(a, clock, "std_msgs/msg/String", "pth/raw", local=True)
    assert wait(lambda: {i.topic for i in seen} == {"pth", "pth/raw"})
    assert {i.topic: i.local for i in seen} == {"pth": False, "pth/raw": True}
    assert all(i.origin == "dds" for i in seen)
    time.sleep(0.3)  # let the readers match the writers (reliable, keep-all from here on)
    for k in range(20):
        pth.publish(pth.new(serial=k, pressure=1000.0 + k))
        raw.publish(raw.new(data=f"line {k}"))
    assert wait(lambda: len(got) == 40)
    assert [m.msg.serial for m in got if m.topic == "pth"] == list(range(20))
    assert [m.msg.data for m in got if m.topic == "pth/raw"][-1] == "line 19"
    assert all(m.local == (m.topic == "pth/raw") for m in got)


@pytest.mark.slow
def test_a_sensor_in_another_process_reaches_the_transmitter(
    dds_env: int, tmp_path: Path, typestore: Typestore
) -> None:
    """``uavmesh uav`` without a radio runs sim sensors on DDS; this node transmits them."""
    sensor_config = tmp_path / "sensors.toml"
    sensor_config.write_text(
        f'hostname = "plane1-sensors"\n'
        f'[bus]\nkind = "dds"\ndomain_id = {dds_env}\n'
        f"[log]\nenabled = false\n"
        f"[sim]\nseed = 2\n"
        f'[[sensor]]\nkind = "sim.pth"\nrate_hz = 5.0\n'
        f'[[sensor]]\nkind = "sim.gps"\nrate_hz = 2.0\n'
    )
    network = LoopbackNetwork(latency=0.001)
    ground = GroundReceiver(network.join(int(Address(GROUND_ADDRESS))), typestore)
    doc = node_config(tmp_path, bus={"kind": "dds", "domain_id": dds_env})
    node = UavNode(
        parse_config(doc), transport=network.join(name="plane1"), typestore=typestore,
        simulator=SIMULATOR,
    )
    node.start()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uavmesh.cli",
            "uav",
            "--config",
            str(sensor_config),
            "--duration",
            "60",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert ground.wait_for(lambda: len(ground.samples_of("plane1", "pth")) >= 5, 40.0)
        assert ground.topics("plane1") == {
            "pth": "environ_msgs/msg/Pth",
            "gps/fix": "sensor_msgs/msg/NavSatFix",
        }
        assert wait(lambda: node.gps.accepted >= 1)  # PPS references from the other process
    finally:
        proc.terminate()
        _out, err = proc.communicate(timeout=30)
        node.stop()
        ground.close()
        network.close()
    assert proc.returncode == 0, err
    assert node.transmitter is not None
    assert node.transmitter.stats().local_topics == {"gps/time_ref": "local publisher"}
    sample = ground.samples_of("plane1", "pth")[0]
    assert sample.fields()["serial"] == 1 and 900 < sample.fields()["pressure"] < 1013
    assert node.flight_log is not None and node.flight_log.written >= 5  # DDS messages logged


def test_dds_is_bound_to_loopback_by_default(tmp_path: Path) -> None:
    bus = parse_config(node_config(tmp_path, bus={"kind": "dds"})).bus
    assert bus.interface == LOOPBACK == "127.0.0.1"
    xml = cyclone_config(bus.interface)
    assert '<NetworkInterface address="127.0.0.1"/>' in xml
    assert "<AllowMulticast>false</AllowMulticast>" in xml
    assert '<Peer address="127.0.0.1"/>' in xml
    assert cyclone_config() == xml


def test_another_dds_interface_only_when_configured() -> None:
    assert '<NetworkInterface name="eth0"/>' in cyclone_config("eth0")
    assert '<NetworkInterface address="192.168.1.5"/>' in cyclone_config("192.168.1.5")
    assert "AllowMulticast" not in cyclone_config("eth0")
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("lo")
    assert not is_loopback("eth0") and not is_loopback("10.0.0.1")
    assert '"\'&lt;x&gt;"' in cyclone_config("'<x>")  # an odd name cannot break the XML


def test_a_dds_bus_off_loopback_warns_that_dds_is_unauthenticated(
    typestore: Typestore, caplog: pytest.LogCaptureFixture
) -> None:
    bus = DdsBus(typestore, domain_id=231, interface="no-such-interface0")
    with pytest.raises(BusError, match="no-such-interface0"):
        bus.start()
    bus.close()
    assert "unauthenticated" in caplog.text


def test_two_buses_meet_on_loopback_without_environment(
    typestore: Typestore, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.delenv("CYCLONEDDS_URI", raising=False)
    domain = random.Random(os.getpid() + 1).randrange(1, 200)
    a, b = DdsBus(typestore, domain_id=domain), DdsBus(typestore, domain_id=domain)
    a.start()
    b.start()
    try:
        got: list[BusMessage] = []
        b.subscribe(None, got.append)
        pth = Publisher(a, ManualClock(), "environ_msgs/msg/Pth", "pth")
        time.sleep(0.3)
        assert wait(lambda: (pth.publish(pth.new(serial=1)), bool(got))[1], 20.0)
    finally:
        a.close()
        b.close()
    assert "unauthenticated" not in caplog.text
