"""The source table (DESIGN §2: bounded, the idlest evicted): an evicted source's counters fold
into the unregistered-sources bucket, nothing counted is lost, hostnames stay findable."""

from __future__ import annotations

from typing import Any

from uavmesh.clock import ManualClock
from uavmesh.codec import compile_layout
from uavmesh.link import DataFrame, Outcome, ReceiverSession, SpecFrame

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
