"""LoopbackTransport / LoopbackNetwork."""

from __future__ import annotations

import threading

import pytest

from uavmesh.clock import ManualClock
from uavmesh.radio import (
    BROADCAST,
    Address,
    DeliveryError,
    DeliveryStatus,
    LoopbackNetwork,
    LoopbackTransport,
    PayloadTooLargeError,
    Transport,
    TransportClosedError,
)


@pytest.fixture
def net():
    network = LoopbackNetwork(max_payload=64, clock=ManualClock(123.0))
    yield network
    network.close()


def collect(t: LoopbackTransport) -> list[tuple[Address, bytes, float]]:
    got: list[tuple[Address, bytes, float]] = []
    t.add_receive_callback(lambda s, p, rx: got.append((s, p, rx)))
    return got


def test_is_a_transport(net: LoopbackNetwork) -> None:
    assert isinstance(net.join(), Transport)


def test_unicast(net: LoopbackNetwork) -> None:
    a, b = net.join(name="a"), net.join(name="b")
    got = collect(b)
    assert a.send(b.address, b"hello") is DeliveryStatus.SUCCESS
    assert net.flush()
    assert got == [(a.address, b"hello", 123.0)]
    assert a.address == Address.from_name("a")
    assert a.max_payload == 64


def test_broadcast_reaches_all_but_sender(net: LoopbackNetwork) -> None:
    a, b, c = net.join(), net.join(), net.join()
    ga, gb, gc = collect(a), collect(b), collect(c)
    assert a.broadcast(b"all") is DeliveryStatus.SUCCESS
    assert a.send(BROADCAST, b"all2") is DeliveryStatus.SUCCESS
    net.flush()
    assert ga == [] and [p for _, p, _ in gb] == [b"all", b"all2"] == [p for _, p, _ in gc]


def test_failure_statuses(net: LoopbackNetwork) -> None:
    a, b = net.join(), net.join()
    assert a.send(0x0013A200FFFFFFF0, b"x") is DeliveryStatus.ROUTE_NOT_FOUND
    assert a.send(a.address, b"x") is DeliveryStatus.SELF_ADDRESSED
    net.set_reachable(a.address, b.address, False)
    assert a.send(b.address, b"x") is DeliveryStatus.ROUTE_NOT_FOUND
    net.set_reachable(a.address, b.address, True)
    assert a.send(b.address, b"x") is DeliveryStatus.SUCCESS


def test_payload_too_large(net: LoopbackNetwork) -> None:
    a, b = net.join(), net.join()
    with pytest.raises(PayloadTooLargeError) as info:
        a.send(b.address, bytes(65))
    assert info.value.status is DeliveryStatus.PAYLOAD_TOO_LARGE
    assert isinstance(info.value, DeliveryError)
    assert a.send(b.address, bytes(64)).ok


def test_closed(net: LoopbackNetwork) -> None:
    a, b = net.join(), net.join()
    b.close()
    assert a.send(b.address, b"x") is DeliveryStatus.ROUTE_NOT_FOUND
    a.close()
    a.close()
    with pytest.raises(TransportClosedError) as info:
        a.send(b.address, b"x")
    assert info.value.status is DeliveryStatus.CLOSED


def test_duplicate_address_rejected(net: LoopbackNetwork) -> None:
    net.join(5)
    with pytest.raises(ValueError):
        net.join(5)


def test_seeded_loss_is_reproducible() -> None:
    def run(seed: int) -> list[DeliveryStatus]:
        network = LoopbackNetwork(loss=0.3, seed=seed)
        a, b = network.join(), network.join()
        statuses = [a.send(b.address, b"x") for _ in range(200)]
        network.close()
        return statuses

    first = run(4)
    assert first == run(4)
    lost = first.count(DeliveryStatus.NETWORK_ACK_FAILURE)
    assert 30 < lost < 90


def test_callback_runs_on_dispatcher_and_may_send(net: LoopbackNetwork) -> None:
    ground, uav = net.join(name="ground"), net.join(name="uav")
    threads: list[str] = []
    acks = collect(uav)

    def on_data(source: Address, payload: bytes, rx_time: float) -> None:
        threads.append(threading.current_thread().name)
        ground.send(source, b"ack:" + payload)

    ground.add_receive_callback(on_data)
    uav.send(ground.address, b"1")
    assert net.flush() and net.flush()
    assert threads == ["loopback-dispatch"]
    assert [p for _, p, _ in acks] == [b"ack:1"]


def test_failing_callback_does_not_stop_others(net: LoopbackNetwork) -> None:
    a, b = net.join(), net.join()

    def boom(*_: object) -> None:
        raise RuntimeError("boom")

    b.add_receive_callback(boom)
    got = collect(b)
    a.send(b.address, b"x")
    net.flush()
    assert len(got) == 1
    b.remove_receive_callback(boom)
    b.remove_receive_callback(boom)  # unknown: ignored


def test_latency_and_async(net: LoopbackNetwork) -> None:
    network = LoopbackNetwork(latency=0.05)
    a, b = network.join(), network.join()
    got = collect(b)
    future = a.send_async(b.address, b"late")
    assert future.result(0) is DeliveryStatus.SUCCESS
    assert network.flush()
    assert len(got) == 1
    network.close()


def test_context_manager(net: LoopbackNetwork) -> None:
    with net.join() as t:
        assert t.address in net.addresses
    assert t.address not in net.addresses
