"""Helpers shared by the on-board runtime tests."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rosbags.typesys.store import Typestore

from uavmesh.clock import MonotonicClock
from uavmesh.codec import compile_layout
from uavmesh.link import LinkEndpoint, ReceiverSession, Sample, SenderSession

GROUND_ADDRESS = "0013A20000000001"


def node_config(tmp_path: Path, hostname: str = "plane1", **sections: object) -> dict[str, object]:
    """A node configuration document (as parsed TOML) logging under ``tmp_path``."""
    doc: dict[str, object] = {
        "hostname": hostname,
        "radio": {"port": "unused", "ground": GROUND_ADDRESS},
        "log": {"dir": str(tmp_path / "flights")},
    }
    doc.update(sections)
    return doc


class GroundReceiver:
    """A minimal ground station on ``ReceiverSession``: registers UAVs, acks specs, keeps samples,
    and sends downlink messages (plans) to a UAV through a ``SenderSession`` named ``ground``."""

    def __init__(self, transport: Any, typestore: Typestore, *, signer: Any = None) -> None:
        self.transport = transport
        self.typestore = typestore
        address = int(transport.address)
        self.session = ReceiverSession(
            typestore,
            MonotonicClock(),
            max_payload=transport.max_payload,
            signer=signer,
            address=address,
        )
        self.endpoint = LinkEndpoint(self.session, signer=signer)
        self.signer = signer
        self.samples: list[Sample] = []
        self._cond = threading.Condition()
        self._stop = threading.Event()
        transport.add_receive_callback(self._on_receive)
        self._thread = threading.Thread(target=self._poll, daemon=True)
        self._thread.start()

    def _on_receive(self, source: int, payload: bytes, rx_time: float) -> None:
        with self._cond:
            results = self.endpoint.receive_payload(source, payload, rx_time)
            self.samples.extend(r.sample for r in results if r.sample is not None)
            self._cond.notify_all()
        for reply in (reply for r in results for reply in r.replies):
            with contextlib.suppress(Exception):
                self.transport.send_async(source, reply)

    def _poll(self) -> None:
        while not self._stop.wait(0.02):
            with self._cond:
                due = self.endpoint.poll()
            for dest, frame in due:
                with contextlib.suppress(Exception):
                    self.transport.send(dest, frame)

    def wait_for(self, predicate: Callable[[], bool], timeout: float = 20.0) -> bool:
        deadline = time.monotonic() + timeout
        with self._cond:
            while not predicate():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._cond.wait(min(remaining, 0.1))
            return True

    def topics(self, hostname: str) -> dict[str, str]:
        address = self.session.address_of(hostname)
        if address is None:
            return {}
        return {r.topic: r.type_name for r in self.session.registrations(address).values()}

    def samples_of(self, hostname: str, topic: str) -> list[Sample]:
        with self._cond:
            return [s for s in self.samples if s.hostname == hostname and s.topic == topic]

    def add_downlink(self, uav: int, topic: str, type_name: str) -> int:
        """Start the downlink handshake for ``topic`` towards ``uav``; returns its code."""
        with self._cond:
            sender = self.endpoint.sender(uav)
            if sender is None:
                sender = SenderSession(
                    "ground",
                    MonotonicClock(),
                    max_payload=self.transport.max_payload,
                    signer=self.signer,
                    address=int(self.transport.address),
                    peer=uav,
                )
                self.endpoint.add_sender(uav, sender)
            layout = compile_layout(
                self.typestore, type_name, self.transport.max_payload, sender.trailer
            )
            return sender.add_sensor(topic, layout)

    def downlink_acked(self, uav: int, code: int) -> bool:
        with self._cond:
            sender = self.endpoint.sender(uav)
            return sender is not None and sender.acked(code)

    def send_downlink(self, uav: int, code: int, gps_time: float, msg: Any) -> bool:
        with self._cond:
            sender = self.endpoint.sender(uav)
            assert sender is not None
            frame = sender.pack(code, gps_time, msg)
        if frame is None:
            return False
        return bool(self.transport.send(uav, frame).ok)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.transport.remove_receive_callback(self._on_receive)
