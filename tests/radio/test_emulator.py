"""The mesh emulator driven by Digi's own digi-xbee library."""

from __future__ import annotations

import threading
import time

import pytest
import serial
from digi.xbee.devices import RemoteDigiMeshDevice
from digi.xbee.exception import ATCommandException, TransmitException
from digi.xbee.models.address import XBee64BitAddress
from digi.xbee.models.mode import OperatingMode
from digi.xbee.models.protocol import XBeeProtocol
from digi.xbee.models.status import TransmitStatus

from uavmesh.radio.emulator import EmulatorConfig, MeshEmulator
from uavmesh.radio.errors import EmulatorError
from uavmesh.radio.frames import FrameParser, encode_frame

from .conftest import Harness, wait_quiet, wait_until

ESCAPED = bytes([0x7E, 0x7D, 0x11, 0x13])


def read_frames(port: serial.Serial, parser: FrameParser, count: int = 1) -> list[bytes]:
    """Read from a raw serial port until ``count`` frames arrived (or 3 s passed)."""
    out: list[bytes] = []
    deadline = time.monotonic() + 3.0
    while len(out) < count and time.monotonic() < deadline:
        out += parser.feed(port.read(port.in_waiting or 1))
    return out


def remote(local, address: int) -> RemoteDigiMeshDevice:
    return RemoteDigiMeshDevice(local, XBee64BitAddress(address.to_bytes(8, "big")))


def collector(device) -> list:
    got: list = []
    device.add_data_received_callback(got.append)
    return got


@pytest.mark.parametrize("api_mode", [1, 2])
def test_open_reads_module_parameters(harness: Harness, api_mode: int) -> None:
    mesh = harness.mesh(api_mode=api_mode)
    info = mesh.add_node("ground", (0, 0))
    device = harness.device(info.port)
    assert device.get_64bit_addr() == XBee64BitAddress(info.address.packed)
    assert device.get_node_id() == "ground"
    assert device.get_protocol() is XBeeProtocol.DIGI_MESH
    expected = OperatingMode.API_MODE if api_mode == 1 else OperatingMode.ESCAPED_API_MODE
    assert device.operating_mode is expected
    assert device.get_parameter("NP") == bytearray(b"\x01\x00")
    assert info.port == str(harness.tmp_path / "mesh1" / "ground")


@pytest.mark.parametrize("api_mode", [1, 2])
def test_unicast_with_every_escaped_byte(harness: Harness, api_mode: int) -> None:
    mesh = harness.mesh(api_mode=api_mode)
    g, u = mesh.add_node("ground", (0, 0)), mesh.add_node("uav1", (800, 0, 100))
    ground, uav = harness.device(g.port), harness.device(u.port)
    got = collector(ground)
    payloads = [ESCAPED, ESCAPED * 64, bytes(range(256)), b"\x7e", b"plain"]
    for payload in payloads:
        status = uav.send_data(remote(uav, g.address), payload)
        assert status.transmit_status is TransmitStatus.SUCCESS
    assert wait_until(lambda: len(got) == len(payloads))
    assert [bytes(m.data) for m in got] == payloads
    assert all(m.remote_device.get_64bit_addr() == XBee64BitAddress(u.address.packed) for m in got)
    assert not any(m.is_broadcast for m in got)


def test_broadcast_reaches_every_node_in_range(harness: Harness) -> None:
    mesh = harness.mesh()
    infos = [mesh.add_node(n, p) for n, p in [("a", (0, 0)), ("b", (500, 0)), ("c", (0, 700))]]
    devices = [harness.device(i.port) for i in infos]
    got = [collector(d) for d in devices]
    devices[0].send_data_broadcast(b"to all" + ESCAPED)
    assert wait_until(lambda: len(got[1]) == 1 and len(got[2]) == 1)
    assert bytes(got[1][0].data) == b"to all" + ESCAPED and got[1][0].is_broadcast
    time.sleep(0.05)
    assert got[0] == []  # a module does not hear its own broadcast


def test_payload_limit_np(harness: Harness) -> None:
    mesh = harness.mesh(max_payload=73)  # XBee 3, 2.4 GHz
    g, u = mesh.add_node("ground", (0, 0)), mesh.add_node("uav1", (100, 0))
    ground, uav = harness.device(g.port), harness.device(u.port)
    assert ground.get_parameter("NP") == bytearray(b"\x00\x49")
    got = collector(ground)
    assert (
        uav.send_data(remote(uav, g.address), bytes(73)).transmit_status is TransmitStatus.SUCCESS
    )
    with pytest.raises(TransmitException) as info:
        uav.send_data(remote(uav, g.address), bytes(74))
    assert info.value.status is TransmitStatus.PAYLOAD_TOO_LARGE
    assert info.value.status.code == 0x74
    assert wait_quiet(lambda: len(got)) == 1


def test_out_of_range_node_gets_nothing(harness: Harness) -> None:
    mesh = harness.mesh(time_scale=10.0)
    g, u = mesh.add_node("ground", (0, 0)), mesh.add_node("uav1", (4500, 0, 100))
    ground, uav = harness.device(g.port), harness.device(u.port)
    got = collector(ground)
    with pytest.raises(TransmitException) as info:
        uav.send_data(remote(uav, g.address), b"hello?")
    assert info.value.status is TransmitStatus.ROUTE_NOT_FOUND
    uav.send_data_broadcast(b"anyone?")
    time.sleep(0.1)
    assert got == []
    assert mesh.counters().flows[("uav1", "ground")].lost == 1
    assert mesh.route("uav1", "ground") is None


def test_multi_hop_chain_and_move(harness: Harness) -> None:
    mesh = harness.mesh(time_scale=10.0)
    g = mesh.add_node("ground", (0, 0))
    for i in range(1, 4):
        mesh.add_node(f"relay{i}", (i * 1500.0, 0))
    u = mesh.add_node("uav1", (6000, 0))
    assert mesh.route("uav1", "ground") == ["uav1", "relay3", "relay2", "relay1", "ground"]
    ground, uav = harness.device(g.port), harness.device(u.port)
    got = collector(ground)
    ok = 0
    for i in range(10):  # expected loss over four 1.5 km hops: 3 %
        try:
            uav.send_data_64(XBee64BitAddress(g.address.packed), bytes([i]))
            ok += 1
        except TransmitException as exc:
            assert exc.status is TransmitStatus.NETWORK_ACK_FAILURE
    assert ok >= 8
    assert wait_quiet(lambda: len(got)) >= 8
    counters = mesh.counters()
    assert counters.nodes["relay2"].relayed >= 8
    assert counters.links[("relay1", "ground")].frames >= 8
    # Fly out of everyone's range: the cached route breaks, rediscovery finds nothing.
    mesh.move("uav1", (20_000, 0))
    with pytest.raises(TransmitException) as info:
        uav.send_data_64(XBee64BitAddress(g.address.packed), b"lost")
    assert info.value.status in (
        TransmitStatus.NETWORK_ACK_FAILURE,
        TransmitStatus.ROUTE_NOT_FOUND,
    )
    mesh.move("uav1", (300, 0))
    assert uav.send_data_64(XBee64BitAddress(g.address.packed), b"back").transmit_status is (
        TransmitStatus.SUCCESS
    )
    assert mesh.route("uav1", "ground") == ["uav1", "ground"]


def _loss_run(seed: int, relay: bool, n: int, harness: Harness) -> tuple[float, set[int], dict]:
    # All sends are queued at once: a queue limit would refuse most (status 0x32).
    mesh = harness.mesh(seed=seed, time_scale=50.0, tx_queue_s=1e9)
    g, u = mesh.add_node("ground", (0, 0)), mesh.add_node("uav1", (3000, 0, 0))
    if relay:
        mesh.add_node("relay", (1500, 0, 0))
    ground, uav = harness.device(g.port), harness.device(u.port)
    received: set[int] = set()
    lock = threading.Lock()

    def on_data(message) -> None:
        with lock:
            received.add(int.from_bytes(message.data[:2], "big"))

    ground.add_data_received_callback(on_data)
    dest = XBee64BitAddress(g.address.packed)
    for i in range(n):
        uav.send_data_async_64(dest, i.to_bytes(2, "big") + b"m" * 30)
    flows = lambda: mesh.counters().flows.get(("uav1", "ground"))  # noqa: E731
    settled = wait_until(lambda: (f := flows()) is not None and f.delivered + f.lost == n, 60)
    assert settled, f"not every send settled in 60 s: {mesh.counters().as_dict()}"
    flow = flows()
    assert flow is not None
    wait_until(lambda: len(received) == flow.delivered, 30)
    counters = mesh.counters()
    ground.close()
    uav.close()
    mesh.stop()
    lost = set(range(n)) - received
    # Every loss is the link model's: nothing is lost between emulator and digi-xbee.
    assert len(lost) == flow.lost
    assert counters.nodes["ground"].host_drops == 0
    return len(lost) / n, lost, counters.as_dict()


def test_relay_restores_delivery(harness: Harness) -> None:
    direct, _, _ = _loss_run(11, False, 600, harness)
    relayed, _, counters = _loss_run(11, True, 600, harness)
    # Expected 7.3 % and 0.8 % (sd about 1.1 % and 0.4 % at n = 600).
    assert 0.03 < direct < 0.13
    assert relayed < 0.03
    assert relayed < direct
    assert counters["nodes"]["relay"]["relayed"] > 500


@pytest.mark.slow
def test_relay_restores_delivery_statistics(harness: Harness) -> None:
    n = 4000
    direct, _, _ = _loss_run(21, False, n, harness)
    relayed, _, _ = _loss_run(21, True, n, harness)
    # sd: 0.41 % direct, 0.14 % relayed.
    assert direct == pytest.approx(0.073, abs=0.017)
    assert relayed == pytest.approx(0.008, abs=0.006)


def test_same_seed_same_losses(harness: Harness) -> None:
    a = _loss_run(5, False, 300, harness)[1]
    b = _loss_run(5, False, 300, harness)[1]
    c = _loss_run(6, False, 300, harness)[1]
    assert a and a == b
    assert a != c


def test_at_commands_and_remote_at(harness: Harness) -> None:
    mesh = harness.mesh()
    g, u = mesh.add_node("ground", (0, 0)), mesh.add_node("uav1", (1000, 0))
    ground = harness.device(g.port)
    harness.device(u.port)
    ground.set_parameter("NI", bytearray(b"base"))
    assert ground.get_parameter("NI") == bytearray(b"base")
    with pytest.raises(ATCommandException):
        ground.get_parameter("Q9")
    assert ground.get_parameter("MR") == bytearray(b"\x01")
    rem = remote(ground, u.address)
    assert rem.get_parameter("NI") == bytearray(b"uav1")
    rem.set_parameter("NH", bytearray(b"\x03"))
    assert rem.get_parameter("NH") == bytearray(b"\x03")


def test_garbage_on_the_serial_line_is_counted_and_ignored(harness: Harness) -> None:
    mesh = harness.mesh()
    info = mesh.add_node("n1", (0, 0))
    port = harness.closing(serial.Serial(info.port, 115200, timeout=2))
    assert wait_until(lambda: mesh.counters().nodes["n1"].frames_in == 0)
    bad = bytearray(encode_frame(b"\x08\x01NP"))
    bad[-1] ^= 0x55
    port.write(b"\x00\x13garbage" + bytes(bad) + encode_frame(b"\x08\x02SL"))
    frames = read_frames(port, FrameParser(1))
    assert frames[0] == b"\x88\x02SL\x00" + info.address.packed[4:]
    counters = mesh.counters().nodes["n1"]
    assert counters.bad_frames == 1 and counters.garbage_bytes >= 9


def test_explicit_frames_with_ao1(harness: Harness) -> None:
    mesh = harness.mesh()
    a, b = mesh.add_node("a", (0, 0)), mesh.add_node("b", (10, 0))
    pa = harness.closing(serial.Serial(a.port, 115200, timeout=2))
    pb = harness.closing(serial.Serial(b.port, 115200, timeout=2))
    parser_a, parser_b = FrameParser(1), FrameParser(1)
    pb.write(encode_frame(b"\x08\x01AO\x01"))
    assert read_frames(pb, parser_b) == [b"\x88\x01AO\x00"]
    # Explicit Addressing Command (0x11): src ep E8, dst ep E8, cluster 0011, profile C105.
    frame = (
        b"\x11\x07" + b.address.packed + b"\xff\xfe" + bytes.fromhex("E8E80011C105") + b"\x00\x00hi"
    )
    pa.write(encode_frame(frame))
    assert read_frames(pa, parser_a) == [b"\x8b\x07\xff\xfe\x00\x00\x02"]
    rx = read_frames(pb, parser_b)
    assert rx == [
        b"\x91" + a.address.packed + b"\xff\xfe" + bytes.fromhex("E8E80011C105") + b"\xc1hi"
    ]


def test_status_latency_floor_and_time_scale(harness: Harness) -> None:
    """Replies are never faster than 1 ms wall time, whatever the time scale."""
    for scale in (1.0, 1000.0):
        mesh = harness.mesh(time_scale=scale)
        g, u = mesh.add_node("ground", (0, 0)), mesh.add_node("uav1", (100, 0))
        port = harness.closing(serial.Serial(u.port, 115200, timeout=2))
        parser = FrameParser(1)
        time.sleep(0.05)
        start = time.monotonic()
        port.write(encode_frame(b"\x10\x01" + g.address.packed + b"\xff\xfe\x00\x00x"))
        frames = read_frames(port, parser)
        elapsed = time.monotonic() - start
        assert frames[0][0] == 0x8B
        floor = 0.001 if scale > 1 else 0.006  # 1 hop there and back: >= 2 hop delays
        assert elapsed >= floor


def test_unplug_and_replug_keep_the_symlink(harness: Harness) -> None:
    import os
    import stat

    mesh = harness.mesh()
    info = mesh.add_node("n1", (0, 0))
    # The symlink points at the node's pty slave, a character device under /dev/pts.
    assert info.device.startswith("/dev/pts/") and os.path.realpath(info.port) == info.device
    assert stat.S_ISCHR(os.stat(info.device).st_mode)
    mesh.unplug("n1")
    assert not os.path.lexists(info.port)
    assert mesh.node("n1").device == info.device  # remembered until re-plugged
    again = mesh.replug("n1")
    # A new pty (its number may be the old one, reused); the symlink path is what stays.
    assert again.port == info.port and os.path.realpath(info.port) == again.device
    assert again.device.startswith("/dev/pts/") and stat.S_ISCHR(os.stat(again.device).st_mode)
    assert harness.device(again.port).get_node_id() == "n1"


def test_refuses_to_overwrite_and_bad_names(harness: Harness) -> None:
    mesh = harness.mesh()
    (mesh.link_dir / "taken").write_text("mine")  # type: ignore[operator]
    with pytest.raises(EmulatorError):
        mesh.add_node("taken", (0, 0))
    assert (mesh.link_dir / "taken").read_text() == "mine"  # type: ignore[operator]
    with pytest.raises(EmulatorError):
        mesh.add_node("bad name", (0, 0))
    mesh.add_node("ok", (0, 0))
    with pytest.raises(EmulatorError):
        mesh.add_node("ok", (1, 1))


def test_stop_removes_symlinks(tmp_path) -> None:
    with MeshEmulator(EmulatorConfig(seed=1), link_dir=tmp_path) as mesh:
        mesh.add_node("a", (0, 0))
        assert (tmp_path / "a").is_symlink()
    assert list(tmp_path.iterdir()) == []


def test_no_pseudo_terminals_fails_cleanly(harness: Harness, monkeypatch) -> None:
    mesh = harness.mesh()

    def no_pty() -> tuple[int, int]:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("uavmesh.radio.emulator.ptyhost.os.openpty", no_pty)
    with pytest.raises(EmulatorError, match="pseudo-terminal"):
        mesh.add_node("n1", (0, 0))
    assert mesh.nodes() == []


def test_broadcast_is_flooded_over_relays(harness: Harness) -> None:
    mesh = harness.mesh()
    src = mesh.add_node("src", (0, 0))
    for i in range(1, 4):
        mesh.add_node(f"r{i}", (0, i * 1000.0))
    far = mesh.add_node("far", (0, 4100))  # out of range of src, 1.1 km from r3
    sender, receiver = harness.device(src.port), harness.device(far.port)
    got = collector(receiver)
    sender.send_data_broadcast(b"flood")
    assert wait_until(lambda: len(got) == 1)
    assert bytes(got[0].data) == b"flood" and got[0].is_broadcast
    counters = mesh.counters()
    assert counters.nodes["far"].rx_broadcast == 1
    assert ("src", "far") not in counters.links  # never heard directly
    assert sum(counters.nodes[f"r{i}"].relayed for i in range(1, 4)) >= 2


def test_radio_queue_limit_refuses_a_flood(harness: Harness) -> None:
    mesh = harness.mesh(tx_queue_s=0.05)
    g, u = mesh.add_node("ground", (0, 0)), mesh.add_node("uav1", (500, 0))
    uav = harness.device(u.port)
    harness.device(g.port)
    statuses: list[int] = []
    uav.add_packet_received_callback(
        lambda p: (
            statuses.append(p.transmit_status.code) if p.get_frame_type().code == 0x8B else None
        )
    )
    for _ in range(60):  # about 7 ms of air time each: far more than 50 ms of queue
        uav.send_data_async_64(XBee64BitAddress(g.address.packed), bytes(200))
    assert wait_until(lambda: len(statuses) == 60)
    assert statuses.count(0x32) > 20 and statuses.count(0x00) >= 1
    assert mesh.counters().nodes["uav1"].queue_drops == statuses.count(0x32)
