"""The source table (DESIGN §2: bounded, the idlest evicted): an evicted source's counters fold
into the unregistered-sources bucket, nothing counted is lost, hostnames stay findable."""

from __future__ import annotations

from typing import Any

from uavmesh.clock import ManualClock
from uavmesh.codec import compile_layout
from uavmesh.link import DataFrame, Outcome, ReceiverSession, SessionLimits, SpecFrame
from uavmesh.link.sources import STRANGERS, SourceState

UAV, OTHER, NEWCOMER = 0x0013A20040000001, 0x0013A20040000002, 0x0013A20040000003
PTH = "environ_msgs/msg/Pth"


def registered_uav(typestore: Any, clock: ManualClock, **kwargs: Any) -> ReceiverSession:
    ground = ReceiverSession(typestore, clock, **kwargs)
    ground.receive(UAV, b"2,uav1")
    layout = compile_layout(typestore, PTH, 256)
    assert ground.receive(UAV, SpecFrame.for_layout(4, "pth", layout).encode()).outcome is (
        Outcome.REGISTERED)
    for seq in range(3):
        ground.receive(UAV, DataFrame(4, seq, 10.0 + seq, bytes(layout.size)).encode())
    return ground


def evict_uav(ground: ReceiverSession, clock: ManualClock) -> None:
    clock.advance(1.0)
    ground.receive(NEWCOMER, b"2,newcomer")  # the table holds one source: UAV goes
    assert ground.hostname(UAV) is None and ground.guard_stats().evicted_sources == 1


def test_an_evicted_source_keeps_its_counters_in_the_strangers_bucket(typestore: Any) -> None:
    clock = ManualClock()
    ground = registered_uav(typestore, clock, max_sources=1)
    ground.receive(OTHER, DataFrame(4, 0, 1.0, b"").encode())  # a stranger's data: '3'
    ground.receive(UAV, b"2,")  # a bad hostname frame
    ground.receive(UAV, DataFrame(9, 0, 13.0, b"").encode())  # an unregistered code
    evict_uav(ground, clock)
    strangers = ground.stranger_stats()
    assert strangers.unknown_source == 1
    assert strangers.bad == {"bad text": 1}
    assert strangers.unknown_code == {9: 1}
    assert strangers.retired is not None
    assert (strangers.retired.frames, strangers.retired.samples) == (3, 3)


def test_codes_retired_by_a_hostname_change_survive_eviction(typestore: Any) -> None:
    clock = ManualClock()
    ground = registered_uav(typestore, clock, max_sources=1)
    ground.receive(UAV, b"2,uav1b")  # renamed: its code 4 is forgotten, its counters kept
    assert ground.registrations(UAV) == {}
    evict_uav(ground, clock)
    retired = ground.stranger_stats().retired
    assert retired is not None and (retired.frames, retired.samples) == (3, 3)


def test_a_hostname_stays_findable_when_another_radio_using_it_is_evicted(
    typestore: Any,
) -> None:
    clock = ManualClock()
    ground = ReceiverSession(typestore, clock, max_sources=2)
    ground.receive(UAV, b"2,uav1")
    clock.advance(1.0)
    ground.receive(OTHER, b"2,uav1")  # a second radio claims the same name
    assert ground.address_of("uav1") == OTHER
    clock.advance(1.0)
    ground.receive(NEWCOMER, b"2,uav3")  # UAV, the idlest, is evicted
    assert ground.address_of("uav1") == OTHER
    clock.advance(1.0)
    ground.receive(UAV, b"2,uav4")  # OTHER goes too: nobody is uav1 any more
    assert ground.address_of("uav1") is None and ground.address_of("uav3") == NEWCOMER


def test_every_counter_of_a_code_survives_its_re_registration(typestore: Any) -> None:
    clock = ManualClock(1000.0)
    ground = registered_uav(typestore, clock)  # seq 0-2 at GPS 10-12
    size = ground.registrations(UAV)[4].layout.size
    fresh = ground.stats()[UAV]
    assert (fresh.address, fresh.hostname, fresh.retired) == (UAV, "uav1", None)
    code = fresh.codes[4]
    assert (code.code, code.topic, code.type_name) == (4, "pth", PTH)
    ground.receive(UAV, DataFrame(4, 2, 12.0, bytes(size)).encode())  # a duplicate
    ground.receive(UAV, DataFrame(4, 5, 15.0, bytes(size)).encode())  # 3, 4 missing
    ground.receive(UAV, DataFrame(4, 3, 13.0, bytes(size)).encode())  # late
    ground.receive(UAV, DataFrame(4, 6, 16.0, b"").encode())  # bad length
    clock.advance(10.0)
    ground.receive(UAV, b"2,uav1")  # silent long enough: a restart
    ground.receive(UAV, DataFrame(4, 0, 100.0, bytes(size)).encode())  # resync
    before = ground.stats()[UAV].codes[4]
    assert (before.duplicates, before.late, before.resyncs, before.drops) == (1, 1, 1, 1)
    ground.receive(UAV, b"2,uav1b")  # renamed: code 4 retired with all its counters
    retired = ground.stats()[UAV].retired
    assert retired is not None
    assert (retired.code, retired.topic, retired.type_name) == (0, "*", "")
    assert (retired.duplicates, retired.late, retired.resyncs, retired.drops) == (1, 1, 1, 1)
    assert retired.bad == {"bad length": 1}


def test_a_source_is_named_by_hostname_and_address() -> None:
    assert SourceState(STRANGERS).name() == "unregistered sources"
    assert SourceState(UAV).name() == "[0013A20040000001]"
    assert SourceState(UAV, "uav1").name() == "uav1 [0013A20040000001]"


def test_the_strangers_bucket_has_the_strangers_address(typestore: Any) -> None:
    ground = ReceiverSession(typestore, ManualClock())
    ground.receive(UAV, b"\x00")
    stats = ground.stranger_stats()
    assert (stats.address, stats.hostname, stats.frames) == (STRANGERS, None, 1)


def test_a_renamed_source_is_found_by_its_new_hostname_only(typestore: Any) -> None:
    ground = ReceiverSession(typestore, ManualClock())
    ground.receive(UAV, b"2,uav1")
    ground.receive(UAV, b"2,uav2")
    assert ground.address_of("uav1") is None and ground.address_of("uav2") == UAV


def hostnames_after(typestore: Any, newcomer_at: float, ttl: float = 10.0) -> list[str | None]:
    """UAV says its hostname at 0 and 1, OTHER at 5, NEWCOMER at ``newcomer_at``."""
    clock = ManualClock(0.0)
    ground = ReceiverSession(typestore, clock, limits=SessionLimits(unregistered_ttl=ttl))
    for at, address, frame in ((0.0, UAV, b"2,uav1"), (1.0, UAV, b"2,uav1"),
                               (5.0, OTHER, b"2,other"), (newcomer_at, NEWCOMER, b"2,new")):
        clock.set(at)
        ground.receive(address, frame)
    return [ground.hostname(a) for a in (UAV, OTHER, NEWCOMER)]


def test_a_source_without_sensors_expires_exactly_ttl_after_it_was_last_seen(
    typestore: Any,
) -> None:
    assert hostnames_after(typestore, 10.9) == ["uav1", "other", "new"]
    assert hostnames_after(typestore, 11.0) == [None, "other", "new"]  # idle 10 s since 1.0
    assert hostnames_after(typestore, 15.0) == [None, None, "new"]
