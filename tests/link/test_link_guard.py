"""A hostile radio neighbour against the receiver session: lock-out, spec floods, replays,
the fleet allow-list and the bounds of every table."""

from __future__ import annotations

import logging
import random
from typing import Any

import pytest

from uavmesh.clock import ManualClock
from uavmesh.codec import Layout, compile_layout
from uavmesh.link import (
    DataFrame,
    HostnameFrame,
    Outcome,
    ReceiverSession,
    SessionLimits,
    Signer,
    SpecFrame,
    encode,
)

UAV = 0x0013A20040000001
GROUND = 0x0013A200400000FF
HOSTILE = 0x0013A2004000BAD0
KEY = Signer(bytes(range(16)))
PTH = "environ_msgs/msg/Pth"
T0 = 1.4e9


def pth(typestore: Any, signed: bool) -> Layout:
    return compile_layout(typestore, PTH, 256, 8 if signed else 0)


class Uav:
    """A genuine UAV's frames, signed when the ground signs."""

    def __init__(self, ground: ReceiverSession, layout: Layout, address: int = UAV) -> None:
        self.ground, self.layout, self.address = ground, layout, address
        self.signer = ground.signer

    def send(self, frame: Any, rx_time: float | None = None) -> Any:
        raw = encode(frame, source=self.address, signer=self.signer)
        return self.ground.receive(self.address, raw, rx_time)

    def register(self, hostname: str = "uav1") -> None:
        assert self.send(HostnameFrame(hostname)).outcome is Outcome.HOSTNAME
        spec = SpecFrame.for_layout(4, "pth", self.layout)
        assert self.send(spec).outcome is Outcome.REGISTERED

    def data(self, seq: int, gps_time: float, rx_time: float | None = None) -> Outcome:
        frame = DataFrame(4, seq % 256, gps_time, bytes(self.layout.size))
        return self.send(frame, gps_time if rx_time is None else rx_time).outcome


@pytest.mark.parametrize("signed", [True, False], ids=["signed", "unsigned"])
def test_100k_spoofed_sources_lock_nobody_out(typestore: Any, signed: bool) -> None:
    clock = ManualClock(T0)
    signer = KEY if signed else None
    ground = ReceiverSession(typestore, clock, signer=signer, address=GROUND)
    rng = random.Random(16)
    for n in range(100_000):  # junk from 100 k spoofed addresses (forged tags / fake names)
        junk = (rng.randbytes(rng.randrange(1, 40)) if signed
                else HostnameFrame(f"x{n}").encode())
        ground.receive(0x0013A20050000000 + n, junk)
        if n % 1000 == 0:
            clock.advance(0.01)
    assert len(ground.stats()) <= ground.max_sources
    assert ground.stranger_stats().frames + sum(s.frames for s in ground.stats().values()) == (
        100_000)
    uav = Uav(ground, pth(typestore, signed))
    uav.register()
    outcomes = [uav.data(i, clock.advance(0.02)) for i in range(500)]
    assert outcomes == [Outcome.SAMPLE] * 500
    assert ground.stats()[UAV].codes[4].samples == 500


def test_spec_flood_costs_a_lookup_and_is_rate_limited(
    typestore: Any, caplog: pytest.LogCaptureFixture
) -> None:
    clock = ManualClock(T0)
    ground = ReceiverSession(typestore, clock, limits=SessionLimits(max_refused_names=50))
    uav = Uav(ground, pth(typestore, False))
    uav.register()
    hostile = Uav(ground, uav.layout, HOSTILE)
    assert hostile.send(HostnameFrame("nasty")).outcome is Outcome.HOSTNAME
    outcomes = []
    with caplog.at_level(logging.INFO):
        for n in range(1000):  # 100 specs/s of fresh unknown names, 10 s
            now = clock.advance(0.01)
            spec = SpecFrame(5 + n % 40, f"environ_msgs/msg/Ptx{n}", "t", bytes(4))
            outcomes.append(hostile.send(spec).outcome)
            assert uav.data(n, now) is Outcome.SAMPLE  # the genuine UAV beside it
    # The burst (20) and one per second after it are handled; the rest dropped, counted.
    refused = outcomes.count(Outcome.REFUSED)
    assert 20 <= refused <= 31 and outcomes.count(Outcome.IGNORED) == 1000 - refused
    guard = ground.guard_stats()
    assert guard.rate_limited == 1000 - refused
    assert guard.evicted_names == 1000 - 50  # the refused-name cache holds 50
    # Suggestions only in the log, at most once a second, never in what goes on the radio.
    suggestions = caplog.text.count("did you mean")
    assert 1 <= suggestions <= 11


def test_unknown_type_refusal_names_no_suggestion(typestore: Any,
                                                  caplog: pytest.LogCaptureFixture) -> None:
    ground = ReceiverSession(typestore, ManualClock(T0))
    Uav(ground, pth(typestore, False)).register()
    with caplog.at_level(logging.WARNING, logger="uavmesh.link.receiver"):
        raw = SpecFrame(9, "environ_msgs/msg/Pht", "x", bytes(4)).encode()
        assert ground.receive(UAV, raw).outcome is Outcome.REFUSED
    by_logger = {r.name: r.getMessage() for r in caplog.records}
    refusal = by_logger["uavmesh.link.receiver"]
    assert "unknown type environ_msgs/msg/Pht" in refusal and "did you mean" not in refusal
    assert "did you mean: environ_msgs/msg/Pth" in by_logger["uavmesh.link.refusals"]


def test_signed_data_too_old_or_ahead_is_refused_and_counted(typestore: Any) -> None:
    clock = ManualClock(T0)
    limits = SessionLimits(max_age=600.0, max_ahead=5.0)
    ground = ReceiverSession(typestore, clock, signer=KEY, address=GROUND, limits=limits)
    uav = Uav(ground, pth(typestore, True))
    uav.register()
    assert uav.data(0, T0 - 31 * 365 * 86400, rx_time=T0) is Outcome.BAD  # 31 years old
    assert uav.data(1, T0 - 601, rx_time=T0) is Outcome.BAD
    assert uav.data(2, T0 + 6, rx_time=T0) is Outcome.BAD
    assert uav.data(3, T0 - 599, rx_time=T0) is Outcome.SAMPLE
    assert uav.data(4, T0 + 4, rx_time=T0) is Outcome.SAMPLE
    assert ground.stats()[UAV].codes[4].bad == {"stale": 2, "ahead": 1}


def test_unsigned_sessions_do_not_judge_gps_times(typestore: Any) -> None:
    limits = SessionLimits(max_age=600.0, max_ahead=5.0)
    ground = ReceiverSession(typestore, ManualClock(T0), limits=limits)
    uav = Uav(ground, pth(typestore, False))
    uav.register()
    assert uav.data(0, 1.0, rx_time=T0) is Outcome.SAMPLE


def test_restored_marks_refuse_replays_but_not_a_restarted_uav(typestore: Any) -> None:
    clock = ManualClock(T0)
    ground = ReceiverSession(typestore, clock, signer=KEY, address=GROUND,
                             limits=SessionLimits(max_age=600.0, max_ahead=5.0))
    ground.restore_marks({(UAV, 4): (T0 - 10.0, 99)})
    uav = Uav(ground, pth(typestore, True))
    uav.register()
    replayed = [uav.data(i, T0 - 100 + i * 0.02, rx_time=T0) for i in range(100)]
    assert replayed == [Outcome.BAD] * 100
    assert uav.data(99, T0 - 10.0, rx_time=T0) is Outcome.BAD  # the mark itself
    assert uav.data(0, T0 - 1.0, rx_time=T0) is Outcome.SAMPLE  # restarted: newer GPS time
    assert ground.stats()[UAV].codes[4].bad == {"replayed": 101}
    assert ground.guard_stats().restored_marks == 1


def test_fleet_allow_list_gives_nobody_else_state(typestore: Any,
                                                  caplog: pytest.LogCaptureFixture) -> None:
    limits = SessionLimits(fleet_hostnames=frozenset({"uav1"}),
                           fleet_addresses=frozenset({UAV, UAV + 1}))
    ground = ReceiverSession(typestore, ManualClock(T0), limits=limits)
    layout = pth(typestore, False)
    Uav(ground, layout).register()
    with caplog.at_level(logging.WARNING, logger="uavmesh.link.receiver"):
        assert Uav(ground, layout, UAV + 1).send(HostnameFrame("uav9")).outcome is (
            Outcome.REFUSED)
        assert Uav(ground, layout, UAV + 1).send(HostnameFrame("uav9")).outcome is (
            Outcome.IGNORED)  # refused and logged once per name
        assert Uav(ground, layout, HOSTILE).send(HostnameFrame("uav1")).outcome is (
            Outcome.IGNORED)  # an address outside the list
        assert Uav(ground, layout, UAV).send(HostnameFrame("uav2")).outcome is Outcome.REFUSED
    assert sorted(ground.stats()) == [UAV] and ground.hostname(UAV) == "uav1"
    assert ground.guard_stats().not_allowed == 4
    assert caplog.text.count("not in the fleet allow-list") == 2


def test_codes_per_source_are_bounded_idlest_evicted(typestore: Any) -> None:
    clock = ManualClock(T0)
    ground = ReceiverSession(typestore, clock, limits=SessionLimits(max_codes=3))
    uav = Uav(ground, pth(typestore, False))
    uav.register()
    for code in (5, 6, 7):
        clock.advance(1.0)
        spec = SpecFrame.for_layout(code, f"t{code}", uav.layout)
        assert uav.send(spec).outcome is Outcome.REGISTERED
        uav.send(DataFrame(code, 0, clock.now(), bytes(uav.layout.size)), clock.now())
    assert sorted(ground.registrations(UAV)) == [5, 6, 7]  # code 4 was the idlest
    assert ground.guard_stats().evicted_codes == 1


def test_duplicate_memory_is_bounded_and_counted(typestore: Any) -> None:
    ground = ReceiverSession(typestore, ManualClock(T0),
                             limits=SessionLimits(duplicate_memory=16))
    uav = Uav(ground, pth(typestore, False))
    uav.register()
    for i in range(100):
        assert uav.data(i, T0 + i * 0.01) is Outcome.SAMPLE
    assert ground.guard_stats().forgotten_frames == 100 - 16


def test_counters_survive_a_hostname_change(typestore: Any) -> None:
    ground = ReceiverSession(typestore, ManualClock(T0))
    uav = Uav(ground, pth(typestore, False))
    uav.register("uav1")
    for i in range(10):
        uav.data(i, T0 + i)
    uav.register("uav1b")  # the same radio, renamed, registers code 4 again
    for i in range(10, 15):
        uav.data(i, T0 + i)
    code = ground.stats()[UAV].codes[4]
    assert (code.frames, code.samples) == (15, 15)
