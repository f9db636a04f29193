from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys.store import Typestore

from uavmesh.clock import ManualClock
from uavmesh.uav import FlightLog, InProcessBus
from uavmesh.uav.flightlog import open_exclusive, utc_name
from uavmesh.uav.messages import time_msg
from uavmesh.uav.sensor import Publisher


def read_all(paths: list[Path]) -> list[tuple[str, str, int, Any]]:
    out: list[tuple[str, str, int, Any]] = []
    for path in paths:
        with AnyReader([path]) as reader:
            for conn, timestamp, raw in reader.messages():
                out.append(
                    (conn.topic, conn.msgtype, timestamp, reader.deserialize(raw, conn.msgtype))
                )
    return out


def test_every_message_round_trips_through_rosbags(typestore: Typestore, tmp_path: Path) -> None:
    clock = ManualClock(1_700_000_000.0)
    bus = InProcessBus(typestore)
    log = FlightLog(tmp_path / "plane1", typestore, hostname="plane1", clock=clock)
    log.start()
    log.attach(bus)
    fix = Publisher(bus, clock, "sensor_msgs/msg/NavSatFix", "gps/fix")
    ref = Publisher(bus, clock, "sensor_msgs/msg/TimeReference", "gps/time_ref", local=True)
    scan = Publisher(bus, clock, "sensor_msgs/msg/LaserScan", "scan", local=True)
    for k in range(5):
        clock.advance(1.0)
        fix.publish(fix.new(latitude=46.5 + k, position_covariance=np.arange(9.0)))
        msg = ref.new(time_ref=time_msg(typestore, 1.4e9 + k), source="sim.gps")
        ref.publish(msg)
        scan.publish(scan.new(ranges=np.linspace(0, 1, 100 + k, dtype=np.float32)))
    log.close()
    assert log.written == 15 and log.dropped == 0
    [path] = log.files
    assert path.parent == tmp_path / "plane1" and path.name == utc_name(1_700_000_000.0) + ".mcap"
    rows = read_all(log.files)
    topics = {topic for topic, *_ in rows}
    assert topics == {"/gps/fix", "/gps/time_ref", "/scan"}
    scans = [m for t, _, _, m in rows if t == "/scan"]
    assert [len(s.ranges) for s in scans] == [100, 101, 102, 103, 104]  # arrays kept in full
    refs = [m for t, _, _, m in rows if t == "/gps/time_ref"]
    assert refs[0].source == "sim.gps" and refs[2].time_ref.sec == 1_400_000_002  # strings too
    fixes = [(ts, m) for t, _, ts, m in rows if t == "/gps/fix"]
    assert fixes[0][0] == 1_700_000_001_000_000_000  # log time: the node's system time
    assert fixes[3][1].latitude == 49.5
    assert np.array_equal(fixes[0][1].position_covariance, np.arange(9.0))
    with Reader(path) as plain:  # the plain rosbag2 reader of a bare .mcap file, too
        assert plain.message_count == 15


def test_rotation_never_overwrites(typestore: Typestore, tmp_path: Path) -> None:
    clock = ManualClock(1_700_000_000.0)
    bus = InProcessBus(typestore)
    log = FlightLog(tmp_path, typestore, clock=clock, rotate_bytes=8192)
    (tmp_path / f"{utc_name(clock.now())}.mcap").write_bytes(b"an older flight")
    log.start()
    log.attach(bus)
    pub = Publisher(bus, clock, "std_msgs/msg/String", "text")
    for k in range(600):
        pub.publish(pub.new(data=f"message {k} " + "x" * 64))
    log.close()
    assert len(log.files) > 2
    assert (tmp_path / f"{utc_name(clock.now())}.mcap").read_bytes() == b"an older flight"
    assert len(set(log.files)) == len(log.files)
    rows = read_all(log.files)
    assert [m.data.split()[1] for *_, m in rows] == [str(k) for k in range(600)]


def test_open_exclusive_picks_a_free_name(tmp_path: Path) -> None:
    first, handle = open_exclusive(tmp_path, "stem")
    handle.close()
    second, handle = open_exclusive(tmp_path, "stem")
    handle.close()
    assert (first.name, second.name) == ("stem.mcap", "stem-1.mcap")


def test_a_full_queue_drops_and_counts(typestore: Typestore, tmp_path: Path) -> None:
    bus = InProcessBus(typestore)
    log = FlightLog(tmp_path, typestore, queue_size=3)
    log.attach(bus)  # not started: nothing drains the queue
    pub = Publisher(bus, ManualClock(), "std_msgs/msg/String", "text")
    for _ in range(5):
        pub.publish(pub.new(data="x"))
    assert log.dropped == 2
    log.start()
    log.close()
    assert log.written == 3


def test_close_is_idempotent(typestore: Typestore, tmp_path: Path) -> None:
    log = FlightLog(tmp_path, typestore)
    log.start()
    log.close()
    log.close()
    with AnyReader([log.files[0]]) as reader:
        assert reader.message_count == 0


@pytest.mark.parametrize("when", [0.0, 1_700_000_000.5])
def test_utc_name(when: float) -> None:
    assert len(utc_name(when)) == 16 and utc_name(when).endswith("Z")
