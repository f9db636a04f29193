"""The ingest pipeline on its own thread-free path: frames -> rows, link events, capture."""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from uavmesh.clock import ManualClock
from uavmesh.codec import Layout
from uavmesh.ground import LinkEvent, open_store
from uavmesh.ground.capture import CaptureReader, CaptureWriter
from uavmesh.ground.ingest import UNREGISTERED, Ingestor
from uavmesh.ground.store import Store
from uavmesh.ground.writer import BatchWriter
from uavmesh.link import (
    DataFrame,
    HostnameFrame,
    LinkEndpoint,
    ReceiverSession,
    SessionLimits,
    SpecFrame,
    encode,
)
from uavmesh.link.frames import decode

UAV1 = 0x0013A20040000001
STRANGER = 0x0013A2004000FFFE
PTH_CODE = 4


@pytest.fixture
def sqlite_store(tmp_path: Path) -> Iterator[Store]:
    with open_store(f"sqlite:///{tmp_path / 'ingest.sqlite'}") as store:
        yield store


class Ground:
    """An ingestor on a manual clock, its batch writer not live (a failed commit raises)."""

    def __init__(self, store: Store, typestore: Any, *, capture: CaptureWriter | None = None,
                 max_sources: int | None = None, limits: SessionLimits | None = None) -> None:
        self.clock = ManualClock(0.0)
        session = ReceiverSession(typestore, self.clock, max_sources=max_sources, limits=limits)
        self.ingestor = Ingestor(LinkEndpoint(session), BatchWriter(store), capture=capture)

    def receive(self, source: int, raw: bytes, t_rx: float) -> None:
        self.clock.set(t_rx)
        self.ingestor.receive(source, raw, t_rx)

    def hello(self, source: int, hostname: str, layout: Layout, t_rx: float) -> None:
        self.receive(source, HostnameFrame(hostname).encode(), t_rx)
        self.receive(source, SpecFrame.for_layout(PTH_CODE, "pth", layout).encode(), t_rx)

    def data(self, source: int, code: int, seq: int, gps: float, t_rx: float) -> bytes:
        raw = encode(DataFrame(code, seq, gps, pth_payload(seq)))
        self.receive(source, raw, t_rx)
        return raw


def pth_payload(i: int) -> bytes:
    return struct.pack("<Hfff", 7, 1000.0 + i, 20.0, 50.0)


def test_samples_become_rows_with_their_source_and_code(sqlite_store: Store, typestore: Any,
                                                       pth: Layout) -> None:
    ground = Ground(sqlite_store, typestore)
    ground.hello(UAV1, "uav1", pth, 100.0)
    for seq in range(3):
        ground.data(UAV1, PTH_CODE, seq, 99.0 + seq, 100.5 + seq)
    ground.ingestor.close()
    rows = sqlite_store.query()
    assert [(r.uav, r.topic, r.seq, r.t, r.t_rx, r.src) for r in rows] == [
        ("uav1", "pth", seq, 99.0 + seq, 100.5 + seq, "0013A20040000001") for seq in range(3)]
    assert rows[2].fields == {"serial": 7, "pressure": 1002.0, "temperature": 20.0,
                              "humidity": 50.0}
    # The (src, code) mark is what a restarted station resumes from.
    assert sqlite_store.replay_marks() == {("0013A20040000001", PTH_CODE): (101.0, 2)}
    assert ground.ingestor.frames == 5 and ground.ingestor.samples == 3
    assert ground.ingestor.outcomes == {"sample": 3, "hostname": 1, "registered": 1}


def test_a_source_address_is_right_whatever_the_cache_holds(
    sqlite_store: Store, typestore: Any, pth: Layout
) -> None:
    ground = Ground(sqlite_store, typestore, max_sources=2)
    sources = [UAV1 + i for i in range(2)]
    for i, source in enumerate(sources):
        ground.hello(source, f"uav{i}", pth, 10.0)
    for seq in range(4):
        for source in sources:
            ground.data(source, PTH_CODE, seq, 10.0 + seq, 10.5 + seq)
    ground.ingestor.close()
    assert {(r.uav, r.src) for r in sqlite_store.query()} == {
        ("uav0", "0013A20040000001"), ("uav1", "0013A20040000002")}


def test_link_events_name_the_uav_topic_and_frame(sqlite_store: Store, typestore: Any,
                                                 pth: Layout) -> None:
    ground = Ground(sqlite_store, typestore)
    ground.hello(UAV1, "uav1", pth, 100.0)
    twice = ground.data(UAV1, PTH_CODE, 0, 99.5, 100.1)
    ground.receive(UAV1, twice, 100.2)  # a mesh retry: the same frame again
    ground.data(UAV1, 99, 1, 99.75, 100.3)  # a code never announced
    truncated = b"\x04\x00\x01"
    ground.receive(UAV1, truncated, 100.4)
    ground.receive(UAV1, b"0,6,environ_msgs/msg/Pth,other,deadbeef", 100.5)  # digest mismatch
    ground.data(STRANGER, PTH_CODE, 2, 99.9, 100.6)  # data from a source without a hostname
    ground.ingestor.close()
    tag = hashlib.blake2b(truncated, digest_size=4).hexdigest()
    assert sqlite_store.events() == [
        LinkEvent("duplicate", 100.2, "uav1", "pth", 0, 99.5),
        LinkEvent("unknown_code", 100.3, "uav1", "*", 1, 99.75, "code 99"),
        # The detail is part of the event's key: the same frame replayed is the same event.
        LinkEvent("bad_frame", 100.4, "uav1", detail=f"{decode(truncated)} [{tag}]"),
        LinkEvent("refused", 100.5, "uav1", "other",
                  detail="environ_msgs/msg/Pth deadbeef code 6"),
        LinkEvent("unknown_host", 100.6, "0013A2004000FFFE", "*", 2, 99.9, "code 4"),
    ]


def test_a_refused_hostname_is_an_event_of_its_address(sqlite_store: Store,
                                                       typestore: Any) -> None:
    fleet = SessionLimits(fleet_hostnames=frozenset({"uav1"}))
    ground = Ground(sqlite_store, typestore, limits=fleet)
    ground.receive(STRANGER, HostnameFrame("intruder").encode(), 5.0)
    ground.ingestor.close()
    assert sqlite_store.events() == [
        LinkEvent("refused", 5.0, "0013A2004000FFFE", detail="hostname")]


def test_two_bad_frames_at_one_time_are_two_events(sqlite_store: Store, typestore: Any,
                                                   pth: Layout) -> None:
    ground = Ground(sqlite_store, typestore)
    ground.hello(UAV1, "uav1", pth, 100.0)
    for raw in (b"\x04\x00\x01", b"\x04\x00\x02"):  # the same reason, other bytes
        ground.receive(UAV1, raw, 100.5)
    ground.ingestor.close()
    assert sqlite_store.event_totals() == {("uav1", "*", "bad_frame"): 2}


def test_strangers_bad_frames_are_counted_once_a_second(sqlite_store: Store,
                                                        typestore: Any) -> None:
    ground = Ground(sqlite_store, typestore)
    for t_rx in (10.0, 10.2, 10.5, 11.0, 11.3):
        ground.receive(STRANGER, b"\x04\x00\x01", t_rx)
    ground.ingestor.close()  # the pending count is not lost
    assert [(e.uav, e.kind, e.t_rx, e.seq, e.count) for e in sqlite_store.events()] == [
        (UNREGISTERED, "bad_frame", 10.0, 1, 1),
        (UNREGISTERED, "bad_frame", 11.0, 2, 3),  # exactly one second later: due
        (UNREGISTERED, "bad_frame", 11.3, 3, 1),
    ]
    assert sqlite_store.events()[0].detail == "from sources without an accepted hostname"
    assert ground.ingestor.outcomes == {"bad": 5}


def test_the_capture_holds_every_payload_and_reaches_the_os_with_each_batch(
    sqlite_store: Store, typestore: Any, pth: Layout, tmp_path: Path
) -> None:
    path = tmp_path / "capture.jsonl"
    capture = CaptureWriter(path)
    ground = Ground(sqlite_store, typestore, capture=capture)
    ground.hello(UAV1, "uav1", pth, 100.0)
    raw = ground.data(UAV1, PTH_CODE, 0, 99.5, 100.1)
    ground.ingestor.writer.flush()  # a batch handed to the committer
    frames = list(CaptureReader(path))
    assert [(f.t, f.src) for f in frames] == [(100.0, UAV1)] * 2 + [(100.1, UAV1)]
    assert frames[-1].frame == raw
    ground.ingestor.close()
    with pytest.raises(ValueError, match="closed"):
        capture.write(101.0, UAV1, raw)


def test_an_endpoint_without_a_receiver_is_refused(sqlite_store: Store) -> None:
    with pytest.raises(ValueError, match=r"^the ingest endpoint needs a ReceiverSession$"):
        Ingestor(LinkEndpoint(), BatchWriter(sqlite_store))
