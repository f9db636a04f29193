"""A UAV node with simulated sensors to a ReceiverSession-based receiver, over loopback radios."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys.store import Typestore

from uavmesh.clock import ManualClock, ScaledClock
from uavmesh.link import generate_key, load_signer
from uavmesh.msgs import ROLL_PLAN_TYPE
from uavmesh.radio import (
    Address,
    DeliveryStatus,
    LoopbackNetwork,
    LoopbackTransport,
    RadioUnavailableError,
)
from uavmesh.sim import SIMULATOR
from uavmesh.uav import UavNode, gps_to_unix, parse_config, step_nodes
from uavmesh.uav.messages import new_message

from .helpers import GROUND_ADDRESS, GroundReceiver, node_config

SIM_SENSORS = [
    {"kind": "sim.gps", "rate_hz": 1.0},
    {"kind": "sim.pth", "rate_hz": 1.0},
    {"kind": "sim.wind", "rate_hz": 2.0},
    {"kind": "sim.gas", "rate_hz": 1.0},
]
UPLINK_TOPICS = {
    "gps/fix": "sensor_msgs/msg/NavSatFix",
    "pth": "environ_msgs/msg/Pth",
    "wind": "environ_msgs/msg/Wind",
    "gas": "environ_msgs/msg/Gas",
}


@pytest.fixture
def net() -> Iterator[LoopbackNetwork]:
    network = LoopbackNetwork(latency=0.001, seed=1)
    yield network
    network.close()


@pytest.fixture
def ground(net: LoopbackNetwork, typestore: Typestore) -> Iterator[GroundReceiver]:
    receiver = GroundReceiver(net.join(int(Address(GROUND_ADDRESS))), typestore)
    yield receiver
    receiver.close()


def sim_node(
    tmp_path: Path, transport: Any, typestore: Typestore, clock: Any = None, **sections: Any
) -> UavNode:
    doc = node_config(tmp_path, sim={"seed": 3}, sensor=SIM_SENSORS, **sections)
    config = parse_config(doc)
    return UavNode(
        config, transport=transport, typestore=typestore, clock=clock or ScaledClock(20.0),
        simulator=SIMULATOR,
    )


def log_messages(node: UavNode) -> dict[str, list[Any]]:
    assert node.flight_log is not None
    out: dict[str, list[Any]] = {}
    for path in node.flight_log.files:
        with AnyReader([path]) as reader:
            for conn, _ts, raw in reader.messages():
                out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out


def acked(node: UavNode) -> bool:
    return node.transmitter is not None and node.transmitter.all_acked


def stamp(msg: Any) -> float:
    return float(msg.header.stamp.sec) + msg.header.stamp.nanosec * 1e-9


def test_sim_node_to_ground_receiver(
    tmp_path: Path, net: LoopbackNetwork, ground: GroundReceiver, typestore: Typestore
) -> None:
    node = sim_node(tmp_path, net.join(name="plane1"), typestore)
    node.start()
    try:
        assert ground.wait_for(lambda: ground.topics("plane1") == UPLINK_TOPICS)
        assert ground.wait_for(
            lambda: all(len(ground.samples_of("plane1", t)) >= 5 for t in UPLINK_TOPICS)
        )
    finally:
        node.stop()
    assert node.transmitter is not None
    stats = node.transmitter.stats()
    assert all(c.acked for c in stats.channels.values())
    assert stats.local_topics == {"gps/time_ref": "local publisher"}
    logged = log_messages(node)
    assert "/gps/time_ref" in logged  # the local topic is in the flight log
    assert set(logged) == {"/gps/fix", "/gps/time_ref", "/pth", "/wind", "/gas"}
    by_stamp = {(t.lstrip("/"), round(stamp(m), 6)): m for t, ms in logged.items() for m in ms}
    checked = 0
    for topic in UPLINK_TOPICS:
        for sample in ground.samples_of("plane1", topic):
            original = by_stamp[(topic, round(gps_to_unix(sample.gps_time), 6))]
            received = sample.message()
            for name in sample.layout.fields:
                if name.startswith("header."):
                    continue
                want, got = _field(original, name), _field(received, name)
                assert got == pytest.approx(
                    np.float32(want) if isinstance(got, float) else want, rel=1e-6
                )
            checked += 1
    assert checked >= 20
    pth = ground.samples_of("plane1", "pth")[0].fields()
    assert 950 < pth["pressure"] < 1013 and pth["serial"] == 1  # ISA at 500 m


def _field(msg: Any, dotted: str) -> Any:
    value = msg
    for part in dotted.replace("]", "").split("."):
        name, _, index = part.partition("[")
        value = getattr(value, name)
        if index:
            value = value[int(index)]
    return value.item() if hasattr(value, "item") else value


def test_codes_survive_a_restart(
    tmp_path: Path, net: LoopbackNetwork, ground: GroundReceiver, typestore: Typestore
) -> None:
    codes = []
    for _ in range(2):
        transport = net.join(name="plane1")
        node = sim_node(tmp_path, transport, typestore)
        node.start()
        try:
            assert ground.wait_for(lambda: ground.topics("plane1") == UPLINK_TOPICS)
            assert ground.wait_for(lambda n=node: acked(n))  # type: ignore[misc]
            assert node.transmitter is not None
            codes.append({t: c.code for t, c in node.transmitter.stats().channels.items()})
        finally:
            node.stop()
            transport.close()
    assert codes[0] == codes[1]
    assert (tmp_path / "flights" / "plane1" / "codes.json").exists()
    assert len(list((tmp_path / "flights" / "plane1").glob("*.mcap"))) == 2


def test_downlink_roll_plan_reaches_the_sim_flight(
    tmp_path: Path, net: LoopbackNetwork, ground: GroundReceiver, typestore: Typestore
) -> None:
    transport = net.join(name="plane1")
    node = sim_node(tmp_path, transport, typestore, clock=ScaledClock(5.0))
    plans: list[Any] = []
    node.bus.subscribe("plan", lambda m: plans.append(m))
    node.start()
    try:
        code = ground.add_downlink(int(transport.address), "plan", ROLL_PLAN_TYPE)
        assert ground.wait_for(lambda: ground.downlink_acked(int(transport.address), code))
        start = node.gps.to_gps_or_nominal(node.clock.now()) + 0.5
        roll = new_message(typestore, ROLL_PLAN_TYPE, round_id=7, dt=0.5, roll=[-0.3] * 10)
        assert ground.send_downlink(int(transport.address), code, start, roll)
        assert ground.wait_for(lambda: node.sim.flight.plans_received == 1)
        time.sleep(1.5)  # 7.5 simulated seconds: the 5 s plan has been flown
    finally:
        node.stop()
    [message] = plans
    assert message.local and message.origin == "downlink" and message.msg.round_id == 7
    assert stamp(message.msg) == pytest.approx(start, abs=1e-6)
    rolls = {round(s.roll, 4) for s in node.sim.flight.trajectory}
    assert round(-0.3, 4) in {round(float(np.float32(r)), 4) for r in rolls}
    assert round(math.radians(20.0), 4) in rolls  # loitered before and after the plan
    assert "/plan" in log_messages(node)


class PluggableTransport(LoopbackTransport):
    """A loopback radio whose USB cable can be pulled: sends then raise at once."""

    def __init__(self, network: LoopbackNetwork, name: str) -> None:
        super().__init__(network, name=name)
        self.plugged = threading.Event()
        self.plugged.set()
        self.refused = 0
        self.sending_threads: set[int] = set()

    def send(self, dest: int, payload: bytes, *, timeout: float | None = None) -> DeliveryStatus:
        self.sending_threads.add(threading.get_ident())
        if not self.plugged.is_set():
            self.refused += 1
            raise RadioUnavailableError("unplugged", DeliveryStatus.NOT_CONNECTED)
        return super().send(dest, payload, timeout=timeout)

    def send_async(self, dest: int, payload: bytes) -> Future[DeliveryStatus]:
        self.sending_threads.add(threading.get_ident())
        return super().send_async(dest, payload) if self.plugged.is_set() else _failed_future()


def _failed_future() -> Future[DeliveryStatus]:
    future: Future[DeliveryStatus] = Future()
    future.set_exception(RadioUnavailableError("unplugged", DeliveryStatus.NOT_CONNECTED))
    return future


def test_dead_radio_bounds_queues_and_recovers(
    tmp_path: Path, net: LoopbackNetwork, ground: GroundReceiver, typestore: Typestore
) -> None:
    transport = PluggableTransport(net, "plane1")
    clock = ManualClock(1_700_000_000.0)
    node = sim_node(tmp_path, transport, typestore, clock=clock, transmit={"queue": 8})
    node.start(threaded=False)
    try:
        step_nodes(clock, [node], clock.now() + 1.0)
        assert ground.wait_for(lambda: acked(node))
        transport.plugged.clear()
        started = time.monotonic()
        step_nodes(clock, [node], clock.now() + 120.0)  # 2 minutes of samples, radio dead
        # Sensors never wait for the radio: they never call it, and the two simulated minutes
        # run faster than real time even on a loaded machine (a sensor waiting out the radio's
        # back-off would take longer than the minutes it simulates).
        assert threading.get_ident() not in transport.sending_threads
        assert time.monotonic() - started < 120.0
        assert node.transmitter is not None
        stats = node.transmitter.stats()
        assert all(c.queue.depth <= 8 for c in stats.channels.values())
        assert stats.channels["wind"].queue.dropped >= 200
        assert all(r.failures == 0 for r in node.runners)
        before = len(ground.samples_of("plane1", "wind"))
        transport.plugged.set()  # the 8 newest samples of each topic are still queued
        assert ground.wait_for(lambda: len(ground.samples_of("plane1", "wind")) >= before + 8)
        step_nodes(clock, [node], clock.now() + 5.0)  # and new samples flow again
        assert ground.wait_for(lambda: len(ground.samples_of("plane1", "wind")) >= before + 18)
        assert node.transmitter.stats().radio_unavailable >= 1
    finally:
        node.stop()


def test_rate_limit_and_transmit_false(
    tmp_path: Path, net: LoopbackNetwork, ground: GroundReceiver, typestore: Typestore
) -> None:
    clock = ManualClock(1_700_000_000.0)
    node = sim_node(
        tmp_path,
        net.join(name="plane1"),
        typestore,
        clock=clock,
        topic={"wind": {"rate_hz": 0.5}, "gas": {"transmit": False}},
    )
    node.start(threaded=False)
    try:
        step_nodes(clock, [node], clock.now() + 1.0)
        assert ground.wait_for(lambda: "wind" in ground.topics("plane1"))
        assert ground.wait_for(lambda: acked(node))
        step_nodes(clock, [node], clock.now() + 20.0)
        assert node.transmitter is not None
        wind = node.transmitter.stats().channels["wind"].queue
        assert wind.rate_limited >= 25 and wind.enqueued <= 12
    finally:
        node.stop()
    assert "gas" not in ground.topics("plane1")
    assert node.transmitter.stats().local_topics["gas"] == "transmit = false in [topic]"


def test_signed_link(tmp_path: Path, net: LoopbackNetwork, typestore: Typestore) -> None:
    key_file = tmp_path / "key.hex"
    key_file.write_text(generate_key())
    key_file.chmod(0o600)
    signer = load_signer(key_file)
    receiver = GroundReceiver(net.join(int(Address(GROUND_ADDRESS))), typestore, signer=signer)
    radio = node_config(tmp_path)["radio"]
    assert isinstance(radio, dict)
    node = sim_node(
        tmp_path,
        net.join(name="plane1"),
        typestore,
        radio={**radio, "signing_key_file": str(key_file)},
    )
    node.start()
    try:
        assert receiver.wait_for(lambda: len(receiver.samples_of("plane1", "pth")) >= 3)
        assert receiver.session.trailer == 8
    finally:
        node.stop()
        receiver.close()


@pytest.mark.parametrize(("budget", "packs"), [(1.0, True), (0.0, False)])
def test_samples_share_payloads_within_the_pack_budget(
    tmp_path: Path, net: LoopbackNetwork, ground: GroundReceiver, typestore: Typestore,
    budget: float, packs: bool,
) -> None:
    node = sim_node(tmp_path, net.join(name="plane1"), typestore,
                    transmit={"pack_budget_s": budget})
    node.start()
    try:
        assert ground.wait_for(
            lambda: all(len(ground.samples_of("plane1", t)) >= 4 for t in UPLINK_TOPICS)
        )
    finally:
        node.stop()
    assert node.transmitter is not None
    stats = node.transmitter.stats()
    assert stats.data_sent == len(ground.samples) >= 16  # every sample, none lost in a payload
    assert (stats.data_payloads < stats.data_sent) is packs
    assert stats.data_payloads <= stats.data_sent
