"""The sender role: hostname then specs, back-off, ack-gated data, recovery requests."""

from __future__ import annotations

import itertools
import logging
import math
from typing import Any

import pytest

from uavmesh.clock import ManualClock
from uavmesh.codec import compile_layout
from uavmesh.link import (
    AckFrame,
    Backoff,
    DataFrame,
    FrameError,
    HostnameFrame,
    SenderSession,
    SensorState,
    SessionError,
    Signer,
    SpecFrame,
    UnknownHostnameFrame,
    UnknownSensorFrame,
    decode,
    encode,
)

GROUND = 0x0013A200400000FF


def session(typestore: Any, clock: ManualClock, *topics: str, **kwargs: Any) -> SenderSession:
    uav = SenderSession("uav1", clock, **kwargs)
    trailer = uav.trailer
    types = {"pth": "environ_msgs/msg/Pth", "wind": "environ_msgs/msg/Wind",
             "gas": "environ_msgs/msg/Gas"}
    for topic in topics:
        uav.add_sensor(topic, compile_layout(typestore, types[topic], uav.max_payload, trailer))
    return uav


def frames(raws: list[bytes]) -> list[Any]:
    return [decode(raw) for raw in raws]


def ack(uav: SenderSession, code: int) -> list[bytes]:
    return uav.receive(GROUND, AckFrame(code).encode())


def test_hostname_first_then_one_spec_per_sensor(typestore: Any) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth", "wind")
    sent = frames(uav.poll())
    assert sent[0] == HostnameFrame("uav1")
    pth = compile_layout(typestore, "environ_msgs/msg/Pth", 256)
    assert sent[1] == SpecFrame(4, "environ_msgs/msg/Pth", "pth", pth.digest)
    assert isinstance(sent[2], SpecFrame) and sent[2].code == 5 and sent[2].topic == "wind"
    assert len(sent) == 3
    assert uav.poll() == []  # nothing again until the back-off expires


def test_data_only_after_ack_with_per_code_seq(typestore: Any) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth", "wind")
    uav.poll()
    payload = bytes(uav.layout(4).size)
    assert uav.data(4, 10.0, payload) is None
    ack(uav, 4)
    assert uav.acked(4) and not uav.acked(5) and not uav.all_acked
    sent = [decode(uav.data(4, 10.0 + i, payload) or b"") for i in range(300)]
    assert [f.seq for f in sent] == [i % 256 for i in range(300)]  # type: ignore[union-attr]
    assert sent[0] == DataFrame(4, 0, 10.0, payload)
    assert uav.data(5, 10.0, bytes(uav.layout(5).size)) is None
    ack(uav, 5)
    assert decode(uav.data(5, 1.0, bytes(16)) or b"").seq == 0  # type: ignore[union-attr]
    assert uav.all_acked
    stats = uav.stats()
    assert (stats.data_sent, stats.gated) == (301, 2)


def test_spec_backoff_doubles_to_cap_with_jitter_never_per_sample(typestore: Any) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth")
    times = []
    payload = bytes(uav.layout(4).size)
    while clock.now() < 60:
        for raw in uav.poll():
            if isinstance(decode(raw), SpecFrame):
                times.append(clock.now())
        assert uav.data(4, clock.now(), payload) is None  # 20 samples a second, all gated
        clock.advance(0.05)
    gaps = [b - a for a, b in itertools.pairwise(times)]
    nominal = [0.5, 1, 2, 4, 8, 8, 8, 8]
    for gap, expected in zip(gaps, nominal, strict=False):
        assert 0.8 * expected - 0.05 <= gap <= 1.2 * expected + 0.05
    assert 8 <= len(times) <= 11  # 1200 samples, about ten specs
    assert len(set(round(g, 3) for g in gaps[4:])) > 1  # jittered, not in lock-step


def test_backoff_is_seeded() -> None:
    import random

    b = Backoff()
    assert [b.delay(i, random.Random(3)) for i in range(6)] == [
        b.delay(i, random.Random(3)) for i in range(6)]
    assert b.nominal(0) == 0.5 and b.nominal(4) == 8 and b.nominal(10_000) == 8
    with pytest.raises(SessionError):
        Backoff(base=0)


def test_same_seed_same_schedule(typestore: Any) -> None:
    def schedule(seed: int) -> list[float]:
        clock = ManualClock()
        uav = session(typestore, clock, "pth", seed=seed)
        out = []
        while clock.now() < 30:
            if uav.poll():
                out.append(round(clock.now(), 2))
            clock.advance(0.01)
        return out

    assert schedule(1) == schedule(1)
    assert schedule(1) != schedule(2)


def test_hostname_resent_while_unconfirmed_then_never(typestore: Any) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth")
    hostnames = 0
    for _ in range(400):  # 4 s, no answer
        hostnames += sum(isinstance(f, HostnameFrame) for f in frames(uav.poll()))
        clock.advance(0.01)
    assert hostnames == 4  # 0, 0.5, 1.5, 3.5 s
    ack(uav, 4)
    assert uav.hostname_confirmed
    clock.advance(100)
    assert uav.poll() == [] and uav.next_due() is None


def test_unknown_sensor_resends_that_spec_and_gates_data(typestore: Any) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth", "wind")
    uav.poll()
    ack(uav, 4)
    ack(uav, 5)
    clock.advance(10)
    out = frames(uav.receive(GROUND, UnknownSensorFrame(5).encode()))
    assert [type(f) for f in out] == [SpecFrame] and out[0].code == 5
    assert uav.data(5, 1.0, bytes(16)) is None and uav.acked(4)
    assert uav.receive(GROUND, UnknownSensorFrame(5).encode()) == []  # already pending
    assert uav.receive(GROUND, UnknownSensorFrame(99).encode()) == []  # not ours
    ack(uav, 5)
    assert uav.data(5, 1.0, bytes(16)) is not None


def test_unknown_hostname_resends_hostname_and_every_spec(typestore: Any) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth", "wind")
    uav.poll()
    ack(uav, 4)
    ack(uav, 5)
    clock.advance(10)
    out = frames(uav.receive(GROUND, b"3"))
    assert out[0] == HostnameFrame("uav1")
    assert {f.code for f in out[1:]} == {4, 5} and len(out) == 3
    assert not uav.hostname_confirmed and uav.data(4, 1.0, bytes(14)) is None
    # A burst of '3' (one per in-flight data frame) does not restart the back-off.
    clock.advance(0.1)
    for _ in range(20):
        assert uav.receive(GROUND, b"3") == []
    ack(uav, 4)
    assert uav.hostname_confirmed and uav.data(4, 1.0, bytes(14)) is not None


def test_peer_filter_and_bad_frames(typestore: Any) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth", peer=GROUND)
    uav.poll()
    assert uav.receive(GROUND + 1, AckFrame(4).encode()) == []
    assert not uav.acked(4)
    uav.receive(GROUND, b"\x00garbage")
    uav.receive(GROUND, b"2,someone")  # a frame for the receiver role
    stats = uav.stats()
    assert stats.bad == {"reserved code": 1} and stats.ignored == 2


def test_add_sensor_refuses_what_cannot_be_sent(typestore: Any) -> None:
    clock = ManualClock()
    uav = SenderSession("uav1", clock, max_payload=40)
    with pytest.raises(SessionError, match="never transmitted"):
        uav.add_sensor("s", compile_layout(typestore, "std_msgs/msg/String", 40))
    with pytest.raises(SessionError, match="58-byte frames exceed max payload 40"):
        uav.add_sensor("p", compile_layout(typestore, "uavmesh_msgs/msg/RollPlan", 256))
    pth = compile_layout(typestore, "environ_msgs/msg/Pth", 40)
    assert uav.add_sensor("pth", pth, code=200) == 200
    with pytest.raises(SessionError, match="already has code"):
        uav.add_sensor("pth", pth)
    with pytest.raises(SessionError, match="not a free sensor code"):
        uav.add_sensor("pth2", pth, code=200)
    with pytest.raises(SessionError, match="not a free sensor code"):
        uav.add_sensor("pth3", pth, code=49)
    with pytest.raises(SessionError, match="payload of 3 bytes"):
        uav.data(200, 0.0, b"abc")
    with pytest.raises(SessionError, match="no sensor"):
        uav.data(4, 0.0, b"")
    with pytest.raises(FrameError, match="hostname"):
        SenderSession("bad name", clock)


def test_codes_skip_control_bytes(typestore: Any) -> None:
    uav = SenderSession("uav1", ManualClock())
    layout = compile_layout(typestore, "environ_msgs/msg/Gas", 256)
    codes = [uav.add_sensor(f"t{i}", layout) for i in range(50)]
    assert 48 not in codes and 51 not in codes and codes[44] == 52


def test_signed_session_signs_everything(typestore: Any) -> None:
    signer = Signer(bytes(range(32)))
    with pytest.raises(SessionError, match="own radio address"):
        SenderSession("uav1", ManualClock(), signer=signer)
    clock = ManualClock()
    uav = session(typestore, clock, "pth", signer=signer, address=0x42)
    assert uav.trailer == 8
    for raw in uav.poll():
        assert isinstance(decode(raw, source=0x42, signer=signer), HostnameFrame | SpecFrame)
    forged = AckFrame(4).encode() + bytes(8)
    uav.receive(GROUND, forged)
    assert not uav.acked(4) and uav.stats().bad == {"bad signature": 1}
    uav.receive(GROUND, encode(AckFrame(4), source=GROUND, signer=signer))
    assert uav.acked(4)


def test_unacked_spec_warns_once(typestore: Any, caplog: pytest.LogCaptureFixture) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth")
    with caplog.at_level(logging.WARNING, logger="uavmesh.link.sender"):
        while clock.now() < 120:
            uav.poll()
            clock.advance(0.1)
    assert caplog.text.count("still unacknowledged") == 1


def test_unknown_hostname_class_is_the_3_frame() -> None:
    assert UnknownHostnameFrame().encode() == b"3"


def handshake(uav: SenderSession) -> list[int]:
    """Every spec sent and acked (which confirms the hostname); the codes."""
    uav.poll()
    codes = [s.code for s in uav.sensors()]
    for code in codes:
        ack(uav, code)
    return codes


def test_sensors_report_each_sensors_state(typestore: Any) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth", "wind")
    uav.poll()
    ack(uav, 4)
    uav.data(4, 1.0, bytes(uav.layout(4).size))
    uav.data(5, 1.0, bytes(uav.layout(5).size))  # not acked: gated
    pth, wind = uav.sensors()
    assert pth == SensorState(4, "pth", "environ_msgs/msg/Pth", True, 1, 1, 1, 0)
    assert wind == SensorState(5, "wind", "environ_msgs/msg/Wind", False, 1, 0, 0, 1)
    assert uav.stats().hostname_sends == 1


def test_pack_sends_the_message_packed_with_the_sensors_layout(typestore: Any) -> None:
    uav = session(typestore, ManualClock(), "pth")
    handshake(uav)
    layout = uav.layout(4)
    msg = layout.unpack(bytes(range(layout.size)), 12.0)
    raw = uav.pack(4, 12.5, msg)
    assert raw is not None
    assert decode(raw) == DataFrame(4, 0, 12.5, layout.pack(msg))


def test_next_due_waits_only_for_what_is_unanswered(typestore: Any) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth", "wind", backoff=Backoff(jitter=0.0))
    uav.poll()
    ack(uav, 4)
    assert uav.next_due() == 0.5  # the spec of code 5, one base delay after its send
    ack(uav, 5)
    assert uav.next_due() is None


def test_a_forgotten_code_re_sends_its_spec_soon_with_back_off_from_the_start(
    typestore: Any,
) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth", backoff=Backoff(base=0.5, jitter=0.0))
    handshake(uav)
    clock.advance(0.2)
    assert uav.receive(GROUND, UnknownSensorFrame(4).encode()) == []  # sent 0.2 s ago
    assert uav.acked(4) is False and uav.next_due() == 0.5
    clock.advance(0.3)
    assert frames(uav.poll()) == [SpecFrame.for_layout(4, "pth", uav.layout(4))]
    assert uav.next_due() == 1.0  # the first back-off delay again, not the second


def test_3_unconfirms_the_hostname_and_unacks_every_code(typestore: Any) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth", "wind")
    handshake(uav)
    assert uav.hostname_confirmed is True
    clock.advance(5.0)
    uav.receive(GROUND, UnknownHostnameFrame().encode())
    assert uav.hostname_confirmed is False
    assert [s.acked for s in uav.sensors()] == [False, False]


def test_a_slow_back_off_still_grows_to_its_cap() -> None:
    slow = Backoff(base=0.5, factor=1.01, cap=8.0, jitter=0.0)
    assert slow.nominal(200) == pytest.approx(0.5 * 1.01**200)  # past attempt 64: still growing
    assert slow.nominal(300) == 8.0 and slow.nominal(10**9) == 8.0
    assert Backoff(factor=1.0).nominal(10**9) == 0.5


def test_backoff_limits_are_inclusive_and_jitter_scales_around_nominal() -> None:
    import random

    for edge in (Backoff(base=1.0, cap=1.0), Backoff(factor=1.0), Backoff(factor=1.5),
                 Backoff(jitter=0.0)):
        assert edge.nominal(0) > 0
    r = random.Random(5).random()
    assert Backoff(jitter=0.2).delay(0, random.Random(5)) == 0.5 * (1 + 0.2 * (2 * r - 1))


def test_a_new_session_counts_from_zero_and_defaults_to_256_bytes(typestore: Any) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth")
    assert (uav.hostname, uav.max_payload, uav.hostname_confirmed) == ("uav1", 256, False)
    uav.poll()
    stats = uav.stats()
    assert (stats.hostname_sends, stats.spec_sends) == (1, 1)
    for _ in range(2):  # two re-sends of both while the spec waits
        clock.advance(20.0)
        uav.poll()
    stats = uav.stats()
    assert (stats.hostname_sends, stats.spec_sends) == (3, 3)
    uav.data(4, 1.0, bytes(uav.layout(4).size))
    uav.data(4, 2.0, bytes(uav.layout(4).size))
    assert uav.stats().gated == 2


def test_the_jitter_is_seeded_by_the_hostname(typestore: Any) -> None:
    def schedule() -> list[float | None]:
        clock = ManualClock()
        uav = session(typestore, clock, "pth")
        dues = []
        for _ in range(4):
            uav.poll()
            dues.append(uav.next_due())
            clock.advance(10.0)
        return dues

    assert schedule() == schedule()


def test_frames_must_fit_the_payload_with_the_trailer(typestore: Any) -> None:
    layout = compile_layout(typestore, "environ_msgs/msg/Pth", 256, 8)
    exact = 10 + layout.size + 8
    signer = Signer(bytes(16))
    fits = SenderSession("uav1", ManualClock(), max_payload=exact, signer=signer, address=1)
    assert fits.add_sensor("pth", layout) == 4
    short = SenderSession("uav1", ManualClock(), max_payload=exact - 1, signer=signer, address=1)
    with pytest.raises(SessionError, match="exceed max payload"):
        short.add_sensor("pth", layout)
    with pytest.raises(SessionError, match=r"^a signed session needs its own radio address$"):
        SenderSession("uav1", ManualClock(), signer=signer)


def test_all_codes_taken(typestore: Any) -> None:
    uav = SenderSession("uav1", ManualClock())
    layout = compile_layout(typestore, "environ_msgs/msg/Pth", 256)
    for n in range(248):
        uav.add_sensor(f"t{n}", layout)
    with pytest.raises(SessionError, match="all 248 sensor codes are taken"):
        uav.add_sensor("one_more", layout)


def test_a_session_without_sensors_sends_its_hostname_once(typestore: Any) -> None:
    clock = ManualClock()
    uav = SenderSession("ground", clock)
    assert frames(uav.poll()) == [HostnameFrame("ground")]
    clock.advance(60.0)
    assert uav.poll() == [] and uav.next_due() is None


def test_an_unacknowledged_spec_is_warned_once_after_six_sends(
    typestore: Any, caplog: pytest.LogCaptureFixture
) -> None:
    clock = ManualClock()
    uav = session(typestore, clock, "pth", backoff=Backoff(jitter=0.0))

    def sends(count: int) -> None:
        for _ in range(count):
            uav.poll()
            clock.advance(8.0)

    with caplog.at_level(logging.WARNING, logger="uavmesh.link.sender"):
        sends(5)
        assert "still unacknowledged" not in caplog.text
        sends(1)
        assert caplog.text.count("still unacknowledged after 6 sends") == 1
        ack(uav, 4)
        uav.receive(GROUND, UnknownSensorFrame(4).encode())  # forgotten: sent again
        sends(8)
    assert caplog.text.count("still unacknowledged") == 1


def test_backoff_refuses_full_jitter_and_says_why() -> None:
    with pytest.raises(SessionError, match="invalid back-off"):
        Backoff(jitter=1.0)


def test_ignored_and_bad_frames_are_counted(typestore: Any) -> None:
    uav = session(typestore, ManualClock(), "pth")
    for raw in (b"2,ground", b"2,ground", b"", b""):
        uav.receive(GROUND, raw)
    stats = uav.stats()
    assert stats.ignored == 2 and stats.bad == {"empty": 2}


def test_every_frame_from_another_than_the_peer_is_counted(typestore: Any) -> None:
    uav = session(typestore, ManualClock(), "pth", peer=GROUND)
    for _ in range(3):
        assert uav.receive(GROUND + 1, AckFrame(4).encode()) == []
    assert uav.stats().ignored == 3 and not uav.acked(4)


@pytest.mark.parametrize("factor", [1e150, 1e200, 1e300])
def test_backoff_with_a_huge_factor_reaches_its_cap_without_overflow(factor: float) -> None:
    backoff = Backoff(base=1.0, factor=factor, cap=10.0, jitter=0.0)
    assert [backoff.nominal(a) for a in (0, 1, 2, 3, 10**6)] == [1.0, 10.0, 10.0, 10.0, 10.0]


def test_backoff_is_capped_only_after_the_attempt_that_reaches_the_cap() -> None:
    # log10 of a cap one ulp above 1000 rounds to just under 3: attempt 3 still computes
    # 10 ** 3 = 1000.0, a hair under the cap; attempt 4 is past it.
    cap = math.nextafter(1000.0, math.inf)
    backoff = Backoff(base=1.0, factor=10.0, cap=cap, jitter=0.0)
    assert [backoff.nominal(a) for a in (2, 3, 4)] == [100.0, 1000.0, cap]
