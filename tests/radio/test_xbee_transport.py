"""XBeeTransport (digi-xbee underneath) against the mesh emulator."""

from __future__ import annotations

import os
import threading
import time

import pytest

from uavmesh.clock import ManualClock
from uavmesh.radio import (
    Address,
    AtCommandError,
    DeliveryError,
    DeliveryStatus,
    PayloadTooLargeError,
    RadioBusyError,
    RadioTimeoutError,
    RadioUnavailableError,
    Transport,
    TransportClosedError,
    XBeeTransport,
)

from .conftest import Harness, wait_quiet, wait_until


def transport(harness: Harness, port: str, **kwargs: object) -> XBeeTransport:
    return harness.closing(XBeeTransport(port, 115200, **kwargs))  # type: ignore[arg-type]


def inbox(t: XBeeTransport) -> list[tuple[Address, bytes, float]]:
    got: list[tuple[Address, bytes, float]] = []
    t.add_receive_callback(lambda s, p, rx: got.append((s, p, rx)))
    return got


def test_open_reads_address_node_id_and_np(harness: Harness) -> None:
    mesh = harness.mesh(max_payload=73, api_mode=2)
    info = mesh.add_node("ground", (0, 0))
    t = transport(harness, info.port)
    assert isinstance(t, Transport)
    assert t.address == info.address and isinstance(t.address, Address)
    assert t.node_id == "ground"
    assert t.max_payload == 73
    assert t.connected


def test_unicast_broadcast_and_clock(harness: Harness) -> None:
    mesh = harness.mesh()
    g, u, v = (
        mesh.add_node(n, p) for n, p in [("ground", (0, 0)), ("uav1", (900, 0)), ("uav2", (0, 900))]
    )
    ground = transport(harness, g.port, clock=ManualClock(42.5))
    uav1, uav2 = transport(harness, u.port), transport(harness, v.port)
    got, got2 = inbox(ground), inbox(uav2)
    assert uav1.send(g.address, b"\x7e\x7d\x11\x13 data") is DeliveryStatus.SUCCESS
    assert uav1.broadcast(b"everyone") is DeliveryStatus.SUCCESS
    assert wait_until(lambda: len(got) == 2 and len(got2) == 1)
    assert got[0] == (u.address, b"\x7e\x7d\x11\x13 data", 42.5)
    assert got[1][1] == b"everyone" and got2[0][1] == b"everyone"


def test_many_in_flight(harness: Harness) -> None:
    mesh = harness.mesh(time_scale=20.0)
    g, u = mesh.add_node("ground", (0, 0)), mesh.add_node("uav1", (500, 0))
    # 200 frames at once fill the pty until the emulator reads them; on a loaded host that can
    # take longer than the default 1 s write timeout, which reports the radio disconnected.
    ground, uav = transport(harness, g.port), transport(harness, u.port, write_timeout=10.0)
    got = inbox(ground)
    futures = [uav.send_async(g.address, i.to_bytes(2, "big")) for i in range(200)]
    assert [f.result(10) for f in futures] == [DeliveryStatus.SUCCESS] * 200
    # Every one was delivered; the ground's reader may still be catching up on a loaded host
    # (a 0.3 s lull is no proof the stream ended), so wait for all, then for no extra ones.
    assert wait_until(lambda: len(got) >= 200, timeout=20.0)
    assert wait_quiet(lambda: len(got)) == 200
    assert sorted(int.from_bytes(p, "big") for _, p, _ in got) == list(range(200))


def test_frame_ids_run_out_after_255_in_flight(harness: Harness) -> None:
    # Unknown destination: each status waits for route discovery, here slowed to about 10 s
    # (and the status timeout beyond it) so no frame id comes free before the 256th send, however
    # slowly a loaded host makes the 256 calls.
    mesh = harness.mesh(time_scale=0.1)
    u = mesh.add_node("uav1", (0, 0))
    uav = transport(harness, u.port, status_timeout=30.0)
    futures = [uav.send_async(0x0013A20000000001, b"x") for _ in range(256)]
    with pytest.raises(RadioBusyError) as info:
        futures[-1].result(0)
    assert info.value.status is DeliveryStatus.RESOURCE_ERROR


def test_payload_too_large_is_raised_before_sending(harness: Harness) -> None:
    mesh = harness.mesh(max_payload=73)
    g, u = mesh.add_node("ground", (0, 0)), mesh.add_node("uav1", (500, 0))
    uav = transport(harness, u.port)
    with pytest.raises(PayloadTooLargeError) as info:
        uav.send(g.address, bytes(74))
    assert info.value.status is DeliveryStatus.PAYLOAD_TOO_LARGE
    assert info.value.max_payload == 73
    assert mesh.counters().nodes["uav1"].tx_requests == 0
    assert uav.send(g.address, bytes(73)) is DeliveryStatus.SUCCESS


def test_radio_failures_are_returned_as_statuses(harness: Harness) -> None:
    mesh = harness.mesh(time_scale=10.0)
    g, u = mesh.add_node("ground", (0, 0)), mesh.add_node("uav1", (6000, 0))
    uav = transport(harness, u.port)
    assert uav.send(g.address, b"x") is DeliveryStatus.ROUTE_NOT_FOUND
    assert uav.send(uav.address, b"x") is DeliveryStatus.SELF_ADDRESSED


def test_status_timeout(harness: Harness) -> None:
    # An unknown destination takes 2 x 0.5 s of route discovery: longer than we wait.
    mesh = harness.mesh()
    u = mesh.add_node("uav1", (0, 0))
    uav = transport(harness, u.port, status_timeout=0.2)
    with pytest.raises(RadioTimeoutError) as info:
        uav.send(0x0013A20000000001, b"x")
    assert info.value.status is DeliveryStatus.TIMEOUT
    with pytest.raises(RadioTimeoutError):
        uav.send(0x0013A20000000001, b"x", timeout=0.05)


def test_callback_may_send(harness: Harness) -> None:
    mesh = harness.mesh()
    g, u = mesh.add_node("ground", (0, 0)), mesh.add_node("uav1", (500, 0))
    ground, uav = transport(harness, g.port), transport(harness, u.port)
    statuses: list[DeliveryStatus] = []

    def echo(source: Address, payload: bytes, rx_time: float) -> None:
        statuses.append(ground.send(source, b"ack:" + payload))

    ground.add_receive_callback(echo)
    acks = inbox(uav)
    for i in range(5):
        assert uav.send(g.address, bytes([i])) is DeliveryStatus.SUCCESS
    # An ack can reach the UAV before the ground's send() returns its status: wait for both.
    assert wait_until(lambda: len(acks) == 5 and len(statuses) == 5)
    assert statuses == [DeliveryStatus.SUCCESS] * 5
    assert [p for _, p, _ in acks] == [b"ack:" + bytes([i]) for i in range(5)]


def test_port_disappears_and_comes_back(harness: Harness) -> None:
    mesh = harness.mesh()
    g, u = mesh.add_node("ground", (0, 0)), mesh.add_node("uav1", (500, 0))
    ground = transport(harness, g.port)
    uav = transport(harness, u.port, reconnect_min=0.05, reconnect_max=0.2)
    got = inbox(ground)
    assert uav.send(g.address, b"before") is DeliveryStatus.SUCCESS
    mesh.unplug("uav1")
    assert not os.path.lexists(u.port)
    assert wait_until(lambda: not uav.connected, 3)
    start = time.monotonic()
    with pytest.raises(RadioUnavailableError) as info:
        uav.send(g.address, b"during")
    assert time.monotonic() - start < 0.5  # never blocked by the reconnect loop
    assert info.value.status is DeliveryStatus.NOT_CONNECTED
    assert isinstance(info.value, DeliveryError)
    time.sleep(0.3)  # a few failed reconnect attempts
    mesh.replug("uav1")
    assert uav.wait_connected(5)
    assert uav.reconnects == 1
    assert uav.send(g.address, b"after") is DeliveryStatus.SUCCESS
    assert wait_until(lambda: [p for _, p, _ in got] == [b"before", b"after"])


def test_transmissions_waiting_when_the_port_dies_fail_fast(harness: Harness) -> None:
    mesh = harness.mesh()
    u = mesh.add_node("uav1", (0, 0))
    uav = transport(harness, u.port, reconnect_min=0.05)
    # Unknown destination: the status would take about a second.
    future = uav.send_async(0x0013A20000000001, b"x")
    mesh.unplug("uav1")
    with pytest.raises(RadioUnavailableError):
        future.result(3)


def test_at_commands(harness: Harness) -> None:
    mesh = harness.mesh()
    g, u = mesh.add_node("ground", (0, 0)), mesh.add_node("uav1", (2000, 0))
    ground, uav = transport(harness, g.port), transport(harness, u.port)
    assert ground.at_command("NI") == b"ground"
    assert ground.at_command("NP") == b"\x01\x00"
    ground.at_command("MR", b"\x02")
    assert ground.at_command("MR") == b"\x02"
    with pytest.raises(AtCommandError) as info:
        ground.at_command("Q9")
    assert info.value.at_status == 0x02
    with pytest.raises(AtCommandError):
        ground.at_command("MR", b"\x09")
    with pytest.raises(ValueError):
        ground.at_command("NIX")
    uav.send(g.address, b"x")
    assert wait_until(lambda: ground.at_command("DB") != b"\x00")
    assert ground.at_command("DB")[0] > 80  # -dBm at 2 km: weak but heard
    assert ground.connected


def test_missing_port(tmp_path) -> None:
    with pytest.raises(RadioUnavailableError) as info:
        XBeeTransport(str(tmp_path / "nope"), 9600)
    assert info.value.__cause__ is not None


def test_close(harness: Harness) -> None:
    mesh = harness.mesh()
    g = mesh.add_node("ground", (0, 0))
    t = XBeeTransport(g.port, 115200)
    threads_before = threading.active_count()
    t.close()
    t.close()
    with pytest.raises(TransportClosedError):
        t.send(g.address, b"x")
    assert threading.active_count() <= threads_before
