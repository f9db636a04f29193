"""The air schedule of one radio, and how deliveries use it (relays' booked hops, replies)."""

from __future__ import annotations

import itertools
import random

import pytest
from hypothesis import given
from hypothesis import strategies as st

from uavmesh.radio.address import Address
from uavmesh.radio.emulator.airtime import KEPT_S, AirSchedule
from uavmesh.radio.emulator.config import EmulatorConfig
from uavmesh.radio.emulator.delivery import RadioSimulation
from uavmesh.radio.emulator.model import LinkModel
from uavmesh.radio.emulator.module import VirtualModule
from uavmesh.radio.emulator.node import MeshNode


def test_a_packet_takes_the_first_gap_long_enough() -> None:
    air = AirSchedule()
    air.book(1.0, 2.0)
    air.book(2.5, 3.0)
    assert air.free_at(0.0, 0.5) == 0.0  # before the first booking
    assert air.free_at(0.0, 1.5) == 3.0  # no gap of 1.5 s before the end
    assert air.free_at(1.5, 0.5) == 2.0  # the gap between the two bookings
    assert air.free_at(1.5, 0.6) == 3.0
    assert air.free_at(4.0, 1.0) == 4.0
    assert air.busy_until == 3.0


def test_a_reply_waits_only_for_the_stretch_on_air() -> None:
    air = AirSchedule()
    air.book(1.0, 2.0)
    air.book(2.0, 5.0)
    assert air.reply_at(1.5) == 2.0  # not behind the stretch queued after it
    assert air.reply_at(0.5) == 0.5
    assert air.reply_at(6.0) == 6.0


def test_the_host_order_and_the_backlog() -> None:
    air = AirSchedule()
    air.book(3.0, 4.0)  # a relay's booked hop
    air.book(0.0, 1.0, host=True)
    assert air.host_until == 1.0 and air.busy_until == 4.0
    assert air.backlog(0.5) == pytest.approx(1.5)  # half a second left, then the hop
    assert air.backlog(5.0) == 0.0
    air.clear()
    assert len(air) == 0 and air.busy_until == air.host_until == 0.0


def test_old_stretches_are_forgotten() -> None:
    air = AirSchedule()
    for i in range(100):
        air.book(i * 0.5, i * 0.5 + 0.1)
    assert len(air) <= (2 * KEPT_S + 1) / 0.5 + 1
    assert air.free_at(49.5, 0.05) == pytest.approx(49.6)


@given(st.lists(st.tuples(st.floats(0, 10), st.floats(0.001, 2)), max_size=30),
       st.floats(0, 12), st.floats(0.001, 2))
def test_a_free_stretch_overlaps_no_booking(
    bookings: list[tuple[float, float]], t: float, duration: float
) -> None:
    air = AirSchedule()
    for start, length in bookings:
        begin = air.free_at(start, length)
        air.book(begin, begin + length)
    begin = air.free_at(t, duration)
    assert begin >= t
    stretches = air.stretches
    assert all(end <= begin or start >= begin + duration for start, end in stretches)
    assert all(a[1] <= b[0] + 1e-12 for a, b in itertools.pairwise(stretches))


def _node(name: str, address: int, x: float) -> MeshNode:
    module = VirtualModule(Address(address.to_bytes(8, "big")), name, max_payload=256,
                           api_mode=1, hardware_version=0, firmware_version=0)
    return MeshNode(name, module.address, (x, 0.0, 0.0), module, random.Random(address))


def _simulation(*nodes: MeshNode) -> RadioSimulation:
    config = EmulatorConfig(link=LinkModel(attempt_error_at_max=0.0), seed=1)
    by_name = {n.name: n for n in nodes}
    return RadioSimulation(config, by_name, {n.address: n for n in nodes},
                           lambda *_: None, lambda *_: True)


def test_a_relays_own_packet_goes_before_a_hop_booked_later() -> None:
    source, relay, ground = _node("far", 3, 200.0), _node("relay", 2, 100.0), _node("g", 1, 0.0)
    sim = _simulation(source, relay, ground)
    ok, _, _, _ = sim.traverse([source, relay, ground], 40, 1.0, random.Random(0), 10)
    assert ok and relay.busy_until > 1.0
    booked = relay.busy_until
    ok, arrived, _, _ = sim.traverse([relay, ground], 40, 0.0, random.Random(0), 10)
    assert ok and arrived < 1.0  # the radio is idle until the booked hop: no wait behind it
    assert relay.busy_until == booked


def test_a_network_ack_is_not_queued_behind_the_downlink() -> None:
    uav, ground = _node("uav", 2, 500.0), _node("g", 1, 0.0)
    sim = _simulation(uav, ground)
    for _ in range(50):  # the ground's host queues a burst of downlink
        sim.traverse([ground, uav], 200, 0.0, random.Random(1), 10)
    burst_end = ground.busy_until
    assert burst_end > 0.3
    ok, arrived, _, _ = sim.traverse([uav, ground], 40, 0.1, random.Random(2), 10)
    acked, back, _, _ = sim.traverse([ground, uav], 4, arrived, random.Random(3), 10, reply=True)
    assert ok and acked
    assert back - arrived < 0.02  # after the downlink packet on air, not after the burst
    # the reply moved neither the host's queue nor the radio's end of booked air
    assert ground.air.host_until == burst_end and ground.busy_until == burst_end
    later = burst_end + 1.0  # a reply with the radio idle holds the air, not the host's queue
    sim.traverse([ground, uav], 4, later, random.Random(4), 10, reply=True)
    assert ground.busy_until > later and ground.air.host_until == burst_end
