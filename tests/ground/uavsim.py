"""A minimal UAV for station tests: link's SenderSession (uplink) and ReceiverSession (downlink)
on a radio transport (loopback or an emulated XBee), pumped by the test."""

from __future__ import annotations

import threading
import time
from typing import Any

from uavmesh.clock import SystemClock
from uavmesh.codec import Layout, compile_layout
from uavmesh.link.endpoint import LinkEndpoint
from uavmesh.link.receiver import ReceiverSession
from uavmesh.link.receiver import Sample as LinkSample
from uavmesh.link.sender import Backoff, SenderSession
from uavmesh.radio import LoopbackNetwork, Transport

FAST = Backoff(base=0.02, factor=2.0, cap=0.1, jitter=0.0)


class SimUav:
    """A UAV named ``hostname`` that publishes to ``ground`` and collects downlink samples."""

    def __init__(self, network: LoopbackNetwork | Transport, hostname: str, typestore: Any,
                 ground: int) -> None:
        transport = network.join(name=hostname) if isinstance(network, LoopbackNetwork) else network
        self.transport: Transport = transport
        self.ground = ground
        self.typestore = typestore
        address = int(transport.address)
        self.session = SenderSession(hostname, SystemClock(), max_payload=transport.max_payload,
                                  address=address, peer=ground, backoff=FAST)
        self.downlink = ReceiverSession(typestore, SystemClock(), max_payload=transport.max_payload,
                                      address=address)
        self.endpoint = LinkEndpoint(self.downlink)
        self.endpoint.add_sender(ground, self.session)
        self.received: list[LinkSample] = []
        self._lock = threading.Lock()
        self.transport.add_receive_callback(self._on_receive)

    def add_sensor(self, topic: str, type_name: str) -> tuple[int, Layout]:
        layout = compile_layout(self.typestore, type_name, self.transport.max_payload)
        return self.session.add_sensor(topic, layout), layout

    def _on_receive(self, source: int, payload: bytes, rx_time: float) -> None:
        with self._lock:
            results = self.endpoint.receive_payload(source, payload, rx_time)
            self.received.extend(r.sample for r in results if r.sample is not None)
        for reply in (reply for r in results for reply in r.replies):
            self.transport.send(source, reply)

    def pump(self) -> None:
        """Send whatever the handshake has due (hostname, specs, re-sends)."""
        with self._lock:
            due = self.endpoint.poll()
        for dest, frame in due:
            self.transport.send(dest, frame)

    def publish(self, code: int, gps_time: float, payload: bytes) -> bool:
        """Send one sample; False while its code is not acknowledged (nothing sent)."""
        with self._lock:
            frame = self.session.data(code, gps_time, payload)
        if frame is not None:
            self.transport.send(self.ground, frame)
        return frame is not None

    def wait_acked(self, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.pump()
            with self._lock:
                if self.session.all_acked:
                    return
            time.sleep(0.005)
        raise AssertionError(f"{self.session.hostname}: specs not acknowledged in {timeout} s")
