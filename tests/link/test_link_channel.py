"""A UAV and a ground station on a seeded lossy channel: loss, duplication, reordering, delay.

The channel keeps its own record of what it lost and duplicated; the sessions' counters must
equal it exactly.
"""

from __future__ import annotations

import random
from typing import Any

import pytest

from tests.link.link_channel import (
    GROUND,
    UAV,
    LinkSim,
    LossyChannel,
    SensorSpec,
    data_records,
)
from uavmesh.link import AckFrame, DataFrame, Signer, decode, encode

SEEDS = (2022, 7, 31337)


def check_exact_counts(sim: LinkSim, src: int, signer: Signer | None = None) -> dict[int, Any]:
    """Counters of the receiver of ``src``'s data equal the channel's records, code by code."""
    receiver = sim.ground if src == UAV else sim.uav_node.receiver
    assert receiver is not None
    stats = receiver.stats()[src]
    records = data_records(sim.channel, src, signer)
    for code, record in records.items():
        counted = stats.codes[code]
        assert counted.drops == record.lost_in_span, (code, record, counted)
        assert counted.duplicates == record.duplicated, (code, record, counted)
        assert counted.samples == record.delivered_unique, (code, record, counted)
        assert counted.frames == record.delivered_unique + record.duplicated
        assert counted.resyncs == 0 and counted.bad == {}
    return records


def check_payloads(sim: LinkSim) -> None:
    """Every delivered sample is exactly what was sent (no corruption, no mix-ups)."""
    for sample in sim.uplink_samples:
        assert sim.sent_payloads[(UAV, sample.code, sample.gps_time)] == sample.payload
    for sample in sim.downlink_samples:
        assert sim.sent_payloads[(GROUND, sample.code, sample.gps_time)] == sample.payload


@pytest.mark.parametrize("seed", SEEDS)
def test_thirty_percent_loss_all_acked_and_counts_exact(typestore: Any, seed: int) -> None:
    channel = LossyChannel(seed=seed, loss=0.3, duplicate=0.05)
    sim = LinkSim(typestore, channel)
    sim.run(60.0)
    sim.drain()
    assert sim.uav.all_acked and sim.all_acked_at is not None and sim.all_acked_at < 20
    records = check_exact_counts(sim, UAV)
    assert set(records) == {4, 5, 6}
    assert all(r.lost_in_span > 0 and r.duplicated > 0 for r in records.values())
    stats = sim.ground.stats()[UAV]
    assert sum(c.late for c in stats.codes.values()) > 0  # reordering really happened
    assert sum(c.samples for c in stats.codes.values()) == len(sim.uplink_samples) > 1000
    check_payloads(sim)
    # Specs were re-sent only with back-off, never per sample.
    uav = sim.uav.stats()
    assert uav.spec_sends < 30 and uav.data_sent > 1500


def test_ground_restart_mid_stream_recovers_by_itself(typestore: Any) -> None:
    sim = LinkSim(typestore, LossyChannel(seed=11, loss=0.3, duplicate=0.05))
    sim.run(30.0)
    assert sim.uav.all_acked
    before = len(sim.uplink_samples)
    sim.restart_ground()
    restarted = sim.clock.now()
    first: dict[str, float] = {}

    def watch(s: LinkSim) -> None:
        for sample in s.uplink_samples[before:]:
            first.setdefault(sample.topic, s.clock.now())

    sim.run(60.0, on_step=watch)
    assert set(first) == {"pth", "wind", "gas"}
    assert max(first.values()) - restarted < 15
    assert sim.uav.all_acked and sim.ground.hostname(UAV) == "uav1"
    stats = sim.ground.stats()[UAV]
    # it answered '3' (the source had no state yet) and the UAV re-registered
    assert sim.ground.stranger_stats().unknown_source > 0
    assert all(c.samples > 50 for c in stats.codes.values())
    check_payloads(sim)


def test_uav_restart_recovers_without_spurious_drops(typestore: Any) -> None:
    sim = LinkSim(typestore, LossyChannel(seed=5, loss=0.0, duplicate=0.0))
    sim.run(20.0)
    before = {c: s.samples for c, s in sim.ground.stats()[UAV].codes.items()}
    sim.generating = False
    sim.run(25.0)  # the UAV is off for 5 s
    sim.restart_uav()
    sim.generating = True
    sim.run(40.0)
    sim.drain()
    stats = sim.ground.stats()[UAV]
    for code, counted in stats.codes.items():
        assert counted.drops == 0 and counted.resyncs == 1
        assert counted.samples > before[code]


@pytest.mark.parametrize("loss", [0.0, 0.3])
def test_downlink_both_roles_on_one_channel(typestore: Any, loss: float) -> None:
    """The ground registers its own plan code with the UAV; plans flow the other way."""
    plan = SensorSpec("plan", "uavmesh_msgs/msg/RollPlan", 2.0)
    sim = LinkSim(typestore, LossyChannel(seed=99, loss=loss, duplicate=0.05), downlink=plan)
    sim.run(60.0)
    sim.drain()
    assert sim.down is not None and sim.down.all_acked and sim.uav.all_acked
    receiver = sim.uav_node.receiver
    assert receiver is not None and receiver.hostname(GROUND) == "ground"
    assert {s.topic for s in sim.downlink_samples} == {"plan"}
    assert len(sim.downlink_samples) > 50
    assert {s.topic for s in sim.uplink_samples} == {"pth", "wind", "gas"}
    check_exact_counts(sim, UAV)
    check_exact_counts(sim, GROUND)
    check_payloads(sim)
    msg = sim.downlink_samples[-1].message()
    assert len(msg.roll) == 10


def test_signed_mode_rejects_forged_tampered_replayed_accepts_genuine(typestore: Any) -> None:
    key = bytes(range(32))
    signer = Signer(key)
    channel = LossyChannel(seed=4, loss=0.1, duplicate=0.05)
    sim = LinkSim(typestore, channel, signer=signer, replay_window=5.0)
    attacker = random.Random(8)
    wrong = Signer(bytes(32))
    injected = {"forged": 0, "tampered": 0, "replayed": 0, "to_uav": 0}

    def attack(s: LinkSim) -> None:
        now = s.clock.now()
        roll = attacker.random()
        if roll < 0.02:  # forged with a wrong key, claiming the UAV's address
            frame = DataFrame(4, attacker.randrange(256), 1.4e9 + now, bytes(14))
            channel.inject(now, UAV, GROUND, encode(frame, source=UAV, signer=wrong))
            injected["forged"] += 1
        elif roll < 0.04:  # a genuine frame with one bit flipped
            raw = bytearray(next(p.payload for p in reversed(channel.sent) if p.src == UAV))
            raw[attacker.randrange(len(raw))] ^= 1 << attacker.randrange(8)
            channel.inject(now, UAV, GROUND, bytes(raw))
            injected["tampered"] += 1
        elif roll < 0.05 and now > 20:  # a genuine data frame recorded 10-20 s ago
            old = [p.payload for p in channel.sent
                   if p.src == UAV and now - 20 < p.sent_at < now - 10
                   and isinstance(decode(p.payload, source=UAV, signer=signer), DataFrame)]
            channel.inject(now, UAV, GROUND, attacker.choice(old))
            injected["replayed"] += 1
        elif roll > 0.995:  # forged control frames to the UAV: an unsigned '3', a fake ack
            channel.inject(now, GROUND, UAV, b"3")
            channel.inject(now, GROUND, UAV, encode(AckFrame(4), source=GROUND, signer=wrong))
            injected["to_uav"] += 1

    sim.run(60.0, on_step=attack)
    sim.drain()
    assert all(n > 5 for n in injected.values()), injected
    stats = sim.ground.stats()[UAV]
    assert stats.bad.get("bad signature", 0) == injected["forged"] + injected["tampered"]
    assert stats.bad.get("replayed", 0) == injected["replayed"]
    assert set(stats.bad) <= {"bad signature", "replayed"}
    # Every genuine frame was accepted: the counters equal the channel's records exactly.
    check_exact_counts_signed(sim, signer)
    check_payloads(sim)
    # The UAV node refused the forged '3' and acks (bad frames go to its receiver role).
    uav_receiver = sim.uav_node.receiver
    assert uav_receiver is not None
    from_ground = uav_receiver.stats().get(GROUND) or uav_receiver.stranger_stats()
    assert from_ground.bad["bad signature"] == 2 * injected["to_uav"]
    genuine_acks = sum(1 for _at, p in channel.delivered
                       if p.dst == UAV and p.number >= 0 and p.payload[:2] == b"0,")
    assert sim.uav.stats().received["ack"] == genuine_acks and sim.uav.all_acked


def check_exact_counts_signed(sim: LinkSim, signer: Signer) -> None:
    stats = sim.ground.stats()[UAV]
    for code, record in data_records(sim.channel, UAV, signer).items():
        counted = stats.codes[code]
        assert counted.drops == record.lost_in_span
        assert counted.duplicates == record.duplicated
        assert counted.samples == record.delivered_unique
        assert counted.bad.get("replayed", 0) + counted.samples + counted.duplicates == (
            counted.frames)


@pytest.mark.parametrize(
    ("uav_key", "ground_key"),
    [(bytes(16), None), (None, bytes(16)), (bytes(16), b"\x01" * 16)],
    ids=["signed-uav", "signed-ground", "wrong-key"],
)
def test_signing_mismatch_gets_nothing_through(
    typestore: Any, uav_key: bytes | None, ground_key: bytes | None
) -> None:
    """Both sides must agree; a signed receiver counts every mismatch as a bad signature."""
    def make(key: bytes | None) -> LinkSim:
        signer = Signer(key) if key is not None else None
        return LinkSim(typestore, LossyChannel(seed=1, loss=0.0, duplicate=0.0), signer=signer)

    sim = make(uav_key)
    other = make(ground_key)
    sim.ground_node, sim.ground = other.ground_node, other.ground
    sim.run(10.0)
    assert not sim.uav.all_acked and sim.uplink_samples == []
    assert sim.ground.registrations(UAV) == {}
    assert UAV not in sim.ground.stats()  # nothing verified: the source never got state
    bad = sim.ground.stranger_stats().bad
    if ground_key is not None:
        assert set(bad) == {"bad signature"} and bad["bad signature"] > 5
    else:
        assert sum(bad.values()) > 5  # the tag reads as text: bad text, bad digest
