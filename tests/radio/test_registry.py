"""open_transport: URL parsing, the scheme registry and the built-in schemes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from uavmesh.radio import (
    LoopbackNetwork,
    LoopbackTransport,
    RadioConfig,
    RadioUnavailableError,
    Transport,
    TransportUrl,
    TransportUrlError,
    open_transport,
    parse_transport_url,
    register_transport,
    transport_schemes,
    unregister_transport,
)

from .conftest import Harness


def test_a_registered_scheme_opens_and_unregisters() -> None:
    network = LoopbackNetwork()
    seen: list[tuple[TransportUrl, dict[str, Any]]] = []

    def open_fake(url: TransportUrl, **options: Any) -> Transport:
        seen.append((url, options))
        return network.join(name=url.target)

    register_transport("fake", open_fake)
    try:
        assert "fake" in transport_schemes()
        transport = open_transport("fake://uav%201?x=1", flag=True)
        assert isinstance(transport, LoopbackTransport) and transport.network is network
        url, options = seen[0]
        assert (url.scheme, url.target, url.params, options) == (
            "fake", "uav 1", {"x": "1"}, {"flag": True}
        )
        with pytest.raises(ValueError, match="already registered"):
            register_transport("fake", open_fake)
    finally:
        unregister_transport("fake")
        network.close()
    assert "fake" not in transport_schemes()
    with pytest.raises(TransportUrlError, match="unknown scheme 'fake'"):
        open_transport("fake://uav1")


@pytest.mark.parametrize(
    ("url", "problem"),
    [
        ("/dev/ttyUSB0", "expected SCHEME://TARGET"),
        ("://x", "expected SCHEME://TARGET"),
        ("serial:///dev/ttyUSB0", "unknown scheme 'serial'"),
        ("xbee://", "no serial port"),
        ("xbee:///dev/ttyUSB0?baud=fast", "baud must be an integer, got 'fast'"),
        ("xbee:///dev/ttyUSB0?speed=9600", r"unknown parameter\(s\) speed \(allowed: baud\)"),
        ("xbee:///dev/ttyUSB0?baud=1&baud=2", "baud given twice"),
        ("xbee:///dev/ttyUSB0?baud", "bad query"),
        ("emulator://plane1", "expected emulator://DIR/NAME"),
        ("emulator://mesh/", "expected emulator://DIR/NAME"),
        ("loopback://lab?address=zz", "address must be 16 hex digits"),
    ],
)
def test_bad_urls_name_the_url_and_the_problem(url: str, problem: str) -> None:
    with pytest.raises(TransportUrlError, match=problem) as info:
        open_transport(url)
    assert repr(url) in str(info.value)


def test_an_unknown_scheme_lists_the_known_ones() -> None:
    with pytest.raises(TransportUrlError) as info:
        open_transport("tcp://host:1234")
    assert "known schemes: emulator, loopback, xbee" in str(info.value)


def test_targets_keep_relative_and_absolute_paths() -> None:
    assert parse_transport_url("xbee://mesh/plane1").target == "mesh/plane1"
    assert parse_transport_url("XBEE:///dev/ttyUSB0?baud=9600").target == "/dev/ttyUSB0"
    assert parse_transport_url("XBEE:///dev/ttyUSB0?baud=9600").scheme == "xbee"


def test_loopback_urls_join_a_named_network() -> None:
    a = open_transport("loopback://test-registry?name=a")
    b = open_transport("loopback://test-registry?address=0013A20000000002")
    other = open_transport("loopback://elsewhere")
    try:
        assert isinstance(a, LoopbackTransport) and isinstance(b, LoopbackTransport)
        assert a.network is b.network and isinstance(other, LoopbackTransport)
        assert other.network is not a.network
        assert int(b.address) == 0x0013A20000000002
        got: list[bytes] = []
        b.add_receive_callback(lambda _src, payload, _t: got.append(payload))
        a.send(b.address, b"hi")
        a.network.flush()
        assert got == [b"hi"]
    finally:
        for t in (a, b, other):
            t.close()


def test_loopback_url_with_an_explicit_network() -> None:
    network = LoopbackNetwork(max_payload=50)
    try:
        t = open_transport("loopback://", network=network)
        assert isinstance(t, LoopbackTransport) and t.network is network and t.max_payload == 50
    finally:
        network.close()


def test_radio_config_url_and_default_baud() -> None:
    assert RadioConfig(port="/dev/ttyUSB0").url == "xbee:///dev/ttyUSB0?baud=9600"
    assert RadioConfig(port="mesh/plane 1", baud=115200).url == "xbee://mesh/plane%201?baud=115200"
    assert parse_transport_url(RadioConfig(port="mesh/plane 1").url).target == "mesh/plane 1"


def test_xbee_url_on_a_missing_port_is_unavailable(tmp_path: Path) -> None:
    with pytest.raises(RadioUnavailableError):
        open_transport(f"xbee://{tmp_path}/nope?baud=9600")


def test_emulator_url_opens_the_node(harness: Harness) -> None:
    mesh = harness.mesh()
    info = mesh.add_node("plane1", (0, 0))
    assert info.url == f"emulator://{info.port}"
    transport = harness.closing(open_transport(info.url, reconnect_max=0.5))
    assert transport.address == info.address
    assert transport.node_id == "plane1" and transport.baud == 115200
