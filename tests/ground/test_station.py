"""The live station over a loopback radio: uplink to rows, restart recovery, downlink, capture."""

from __future__ import annotations

import logging
import struct
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uavmesh.ground import LinkEvent, Row, Sample, StationError, link_stats, open_store
from uavmesh.ground.replay import replay_capture
from uavmesh.ground.station import GroundStation
from uavmesh.ground.store import Store
from uavmesh.radio import DeliveryStatus, LoopbackNetwork

from .uavsim import SimUav

PTH = "environ_msgs/msg/Pth"
PLAN = "uavmesh_msgs/msg/RollPlan"


@pytest.fixture
def network() -> Iterator[LoopbackNetwork]:
    net = LoopbackNetwork(max_payload=256)
    yield net
    net.close()


def pth_payload(i: int) -> bytes:
    return struct.pack("<Hfff", 7, 1000.0 + i, 20.0, 50.0)


def wait_until(predicate: Any, timeout: float = 10.0, pump: SimUav | None = None) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pump is not None:
            pump.pump()
        if predicate():
            return
        time.sleep(0.005)
    raise AssertionError("condition not reached")


def publish(uav: SimUav, code: int, indices: range, t0: float = 5000.0) -> int:
    sent = 0
    for i in indices:
        sent += uav.publish(code, t0 + i * 0.1, pth_payload(i))
    return sent


def test_uplink_samples_become_rows(network: LoopbackNetwork, store: Store,
                                    typestore: Any) -> None:
    ground = network.join(name="ground")
    live: list[Row] = []
    with GroundStation(ground, store, typestore, max_delay=0.01) as station:
        station.subscribe(live.append, topic="pth")
        uav = SimUav(network, "uav1", typestore, int(ground.address))
        code, _ = uav.add_sensor("pth", PTH)
        uav.wait_acked()
        assert publish(uav, code, range(300)) == 300
        network.flush()
        assert station.flush()
        status = station.status()
    assert status.uavs == 1 and status.samples == 300 and status.committed == 300
    rows = store.query(uav="uav1", topic="pth")
    assert [r.seq for r in rows] == [i % 256 for i in range(300)]
    assert rows[5].fields["pressure"] == 1005.0 and rows[5].t == pytest.approx(5000.5)
    assert len(live) == 300
    (stats,) = [s for s in link_stats(store) if s.topic == "pth"]
    assert (stats.packets, stats.drops, stats.duplicates) == (300, 0, 0)


def test_duplicates_and_unknown_frames_are_recorded(network: LoopbackNetwork, store: Store,
                                                    typestore: Any) -> None:
    ground = network.join(name="ground")
    with GroundStation(ground, store, typestore, max_delay=0.01) as station:
        uav = SimUav(network, "uav1", typestore, int(ground.address))
        code, _ = uav.add_sensor("pth", PTH)
        uav.wait_acked()
        frame = uav.session.data(code, 1.0, pth_payload(0))
        assert frame is not None
        for _ in range(3):  # a mesh retry delivering the same frame thrice
            uav.transport.send(int(ground.address), frame)
        uav.transport.send(int(ground.address), b"\x99\x00" + bytes(8) + pth_payload(0))
        uav.transport.send(int(ground.address), b"\x07")  # too short
        network.flush()
        station.flush()
    totals = store.event_totals()
    assert totals[("uav1", "pth", "duplicate")] == 2
    assert totals[("uav1", "*", "unknown_code")] == 1
    assert totals[("uav1", "*", "bad_frame")] == 1
    assert store.count() == 1


def test_restart_recovery_with_a_live_uav(network: LoopbackNetwork, store_url: str,
                                          typestore: Any) -> None:
    ground = network.join(name="ground")
    uav = SimUav(network, "uav1", typestore, int(ground.address))
    code, _ = uav.add_sensor("pth", PTH)
    with open_store(store_url) as store:
        station = GroundStation(ground, store, typestore, max_delay=0.01).start()
        uav.wait_acked()
        assert publish(uav, code, range(100)) == 100
        network.flush()
        station.flush()
        station.close()  # crash/restart: the new session knows nobody
    with open_store(store_url) as store:
        with GroundStation(ground, store, typestore, max_delay=0.01) as station:
            sent, i = 0, 100
            while station.status().samples < 100:  # '3' tells the UAV to re-register
                sent += uav.publish(code, 5000.0 + i * 0.1, pth_payload(i))
                uav.pump()
                network.flush()
                station.flush()  # one frame at a time, each fully processed
                i += 1
                assert i < 10_000, "the UAV never recovered"
        assert store.count() == 200 and station.status().uavs == 1
        # Every frame sent after the restart is either a row or a recorded unknown-host event.
        events = store.event_totals()
        unknown = events.get((str(uav.transport.address), "*", "unknown_host"), 0)
        assert unknown >= 1 and unknown + 100 == sent
        rows = store.query()
        assert [r.fields["pressure"] for r in rows[:100]] == [1000.0 + k for k in range(100)]


def test_downlink_plan_reaches_the_uav(network: LoopbackNetwork, store: Store,
                                       typestore: Any, caplog: pytest.LogCaptureFixture) -> None:
    ground = network.join(name="ground")
    plan_type = typestore.types[PLAN]
    header = typestore.types["std_msgs/msg/Header"]
    stamp = typestore.types["builtin_interfaces/msg/Time"]
    with GroundStation(ground, store, typestore, max_delay=0.01) as station:
        with pytest.raises(StationError, match="uav1"):
            station.send("uav1", "plan", PLAN, None)
        uav = SimUav(network, "uav1", typestore, int(ground.address))
        uav.add_sensor("pth", PTH)
        uav.wait_acked()
        wait_until(lambda: station.status().uavs == 1)

        def plan(round_id: int) -> Any:
            return plan_type(header=header(stamp=stamp(sec=6000 + round_id, nanosec=5 * 10**8),
                                           frame_id=""), round_id=round_id, dt=0.2,
                             roll=np.linspace(-0.5, 0.5, 10, dtype=np.float32))

        statuses: list[tuple[int, DeliveryStatus | None]] = []
        held = station.send("uav1", "plan", PLAN, plan(1),
                            on_status=lambda s: statuses.append((1, s)))
        wait_until(lambda: len(uav.received) == 1, pump=uav)
        assert station.send("uav1", "plan", PLAN, plan(2),
                            on_status=lambda s: statuses.append((2, s))) is True
        wait_until(lambda: len(uav.received) == 2, pump=uav)

        def broken(status: DeliveryStatus | None) -> None:
            raise RuntimeError("the sender's callback broke")

        with caplog.at_level(logging.ERROR, logger="uavmesh.ground.station"):
            station.send("uav1", "plan", PLAN, plan(3), on_status=broken)  # logged, no harm
        assert "the transmit status callback" in caplog.text
        network.set_reachable(int(ground.address), int(uav.transport.address), False)
        station.send("uav1", "plan", PLAN, plan(4), on_status=lambda s: statuses.append((4, s)))
        with pytest.raises(StationError, match="carries"):
            station.send("uav1", "plan", PTH, None)
    assert held is False  # the spec had to be acknowledged first
    # each frame's transmit status reaches its sender, the held one's once it went out
    assert statuses == [(1, DeliveryStatus.SUCCESS), (2, DeliveryStatus.SUCCESS),
                        (4, DeliveryStatus.ROUTE_NOT_FOUND)]
    first, second, _third = uav.received
    assert (first.topic, first.hostname, first.gps_time) == ("plan", "ground", 6001.5)
    msg = second.message()
    assert msg.round_id == 2 and msg.roll[9] == pytest.approx(0.5)
    assert msg.header.stamp.sec == 6002


class BlockedStore:
    """A store whose writes wait until released: the radio thread must not wait with them."""

    def __init__(self, inner: Store) -> None:
        self.inner = inner
        self.feed = inner.feed
        self.release = threading.Event()
        self.writes = 0

    def write(self, samples: Sequence[Sample], events: Sequence[LinkEvent] = ()) -> int:
        self.writes += 1
        self.release.wait()
        return self.inner.write(samples, events)


def test_receive_callback_never_waits_for_the_store(network: LoopbackNetwork, store: Store,
                                                    typestore: Any) -> None:
    ground = network.join(name="ground")
    blocked = BlockedStore(store)
    station = GroundStation(ground, blocked, typestore, max_rows=1).start()  # type: ignore[arg-type]
    source = 0x0013A20012345678
    try:
        station._on_receive(source, b"2,uav1", 0.5)
        station._on_receive(source, b"\x07", 0.5)
        wait_until(lambda: blocked.writes > 0)  # the ingest thread is stuck in a commit
        for i in range(2000):  # all of these return while the writer is stuck
            station._on_receive(source, b"\x07" + bytes([i % 256]), 1.0 + i * 1e-3)
        assert not blocked.release.is_set() and station.status().queued > 0
    finally:
        station.ingestor.writer.max_rows = 500
        blocked.release.set()
        assert station.flush(timeout=60)
        station.close()
    assert store.event_totals()[("uav1", "*", "bad_frame")] == 2001


def test_capture_replays_to_the_same_rows(network: LoopbackNetwork, tmp_path: Path,
                                          typestore: Any) -> None:
    ground = network.join(name="ground")
    capture = tmp_path / "live.jsonl"
    with open_store(f"sqlite:///{tmp_path}/live.sqlite") as live_store:
        with GroundStation(ground, live_store, typestore, capture=capture, max_delay=0.01) as st:
            uav = SimUav(network, "uav1", typestore, int(ground.address))
            code, _ = uav.add_sensor("pth", PTH)
            uav.wait_acked()
            publish(uav, code, range(50))
            network.flush()
            st.flush()
        live_rows = live_store.query()
    with open_store(f"sqlite:///{tmp_path}/replayed.sqlite") as replayed:
        result = replay_capture(capture, replayed, typestore)
        assert result.samples == 50 and result.bad_lines == 0
        assert replayed.query() == live_rows
