"""The receiver role: registration, digest check, recovery replies, counters, samples."""

from __future__ import annotations

import logging
import struct
from pathlib import Path
from typing import Any

import pytest

from uavmesh.clock import ManualClock
from uavmesh.codec import compile_layout
from uavmesh.link import (
    AckFrame,
    BadFrame,
    DataFrame,
    HostnameFrame,
    Outcome,
    Reason,
    ReceiverSession,
    SessionError,
    SessionLimits,
    Signer,
    SpecFrame,
    UnknownSensorFrame,
    decode,
    encode,
)
from uavmesh.msgs import load_typestore

UAV = 0x0013A20040000001
PTH = "environ_msgs/msg/Pth"
DIGEST = bytes.fromhex("1a2b3c4d")


def registered(typestore: Any, clock: ManualClock | None = None, **kwargs: Any) -> ReceiverSession:
    ground = ReceiverSession(typestore, clock or ManualClock(), **kwargs)
    ground.receive(UAV, b"2,uav1")
    layout = compile_layout(typestore, PTH, 256)
    result = ground.receive(UAV, SpecFrame.for_layout(4, "pth", layout).encode())
    assert result.outcome is Outcome.REGISTERED and result.replies == (b"0,\x04",)
    return ground


def data(seq: int, gps_time: float, payload: bytes = bytes(14), code: int = 4) -> bytes:
    return DataFrame(code, seq, gps_time, payload).encode()


def test_sample_carries_what_a_row_needs(typestore: Any) -> None:
    ground = registered(typestore)
    payload = struct.pack("<Hfff", 7, 1013.25, 21.5, 40.0)
    result = ground.receive(UAV, data(0, 1_400_000_000.5, payload), rx_time=1_400_000_000.75)
    sample = result.sample
    assert result.outcome is Outcome.SAMPLE and sample is not None and result.replies == ()
    assert (sample.source, sample.hostname, sample.code, sample.topic, sample.type_name) == (
        UAV, "uav1", 4, "pth", PTH)
    assert (sample.seq, sample.gps_time, sample.rx_time, sample.delay) == (
        0, 1_400_000_000.5, 1_400_000_000.75, 0.25)
    assert sample.fields() == {"serial": 7, "pressure": 1013.25, "temperature": 21.5,
                               "humidity": 40.0}
    msg = sample.message()
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_400_000_000, 500_000_000)
    assert sample.layout.digest == compile_layout(typestore, PTH, 256).digest
    assert ground.hostname(UAV) == "uav1" and ground.address_of("uav1") == UAV
    assert set(ground.registrations(UAV)) == {4}


def test_rx_time_defaults_to_the_clock(typestore: Any) -> None:
    clock = ManualClock(5.0)
    ground = registered(typestore, clock)
    assert ground.receive(UAV, data(0, 1.0)).sample.rx_time == 5.0  # type: ignore[union-attr]


def test_unknown_address_answered_with_3_rate_limited(typestore: Any) -> None:
    clock = ManualClock()
    ground = ReceiverSession(typestore, clock)
    result = ground.receive(UAV, data(0, 1.0))
    assert result.outcome is Outcome.UNKNOWN_SOURCE and result.replies == (b"3",)
    assert ground.receive(UAV, data(1, 1.1)).replies == ()  # a burst gets one answer
    clock.advance(0.5)
    assert ground.receive(UAV, data(2, 1.2)).replies == (b"3",)
    assert ground.receive(UAV + 1, data(0, 1.0)).replies == (b"3",)  # per source
    spec = SpecFrame.for_layout(4, "pth", compile_layout(typestore, PTH, 256)).encode()
    clock.advance(0.5)
    refused = ground.receive(UAV, spec)  # a spec before the hostname is not registered
    assert refused.outcome is Outcome.UNKNOWN_SOURCE and refused.replies == (b"3",)
    assert ground.registrations(UAV) == {}
    assert UAV not in ground.stats()  # no hostname: no state, counted with the strangers
    assert ground.stranger_stats().unknown_source == 5  # 4 from UAV, 1 from UAV + 1


def test_unknown_code_answered_with_1(typestore: Any) -> None:
    clock = ManualClock()
    ground = registered(typestore, clock)
    result = ground.receive(UAV, data(0, 1.0, code=9))
    assert result.outcome is Outcome.UNKNOWN_CODE
    assert result.replies == (UnknownSensorFrame(9).encode(),) == (b"1,\x09",)
    assert ground.receive(UAV, data(1, 1.1, code=9)).replies == ()
    assert ground.stats()[UAV].unknown_code == {9: 2}


def test_digest_mismatch_refused_with_a_clear_log_line(
    typestore: Any, caplog: pytest.LogCaptureFixture
) -> None:
    ground = ReceiverSession(typestore, ManualClock())
    ground.receive(UAV, b"2,uav1")
    ours = compile_layout(typestore, PTH, 256).digest_hex
    with caplog.at_level(logging.WARNING, logger="uavmesh.link.receiver"):
        result = ground.receive(UAV, b"0,4,environ_msgs/msg/Pth,pth,1a2b3c4d")
    assert result.outcome is Outcome.REFUSED and result.replies == ()
    assert ground.registrations(UAV) == {}
    line = caplog.records[-1].getMessage()
    assert "refusing sensor code 4" in line and "uav1" in line and "0013A20040000001" in line
    assert "1a2b3c4d" in line and ours in line and "disagree" in line
    # The sender retries with back-off; the repeats are not warned again.
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="uavmesh.link.receiver"):
        ground.receive(UAV, b"0,4,environ_msgs/msg/Pth,pth,1a2b3c4d")
    assert caplog.records == []
    assert ground.receive(UAV, data(0, 1.0)).outcome is Outcome.UNKNOWN_CODE


def test_refused_spec_drops_the_old_registration_of_its_code(typestore: Any) -> None:
    # The sender now means another layout by code 4: decoding its data with the old one
    # would store wrong values, so the data is answered with 1 and nothing is sampled.
    ground = registered(typestore)
    assert ground.receive(UAV, data(0, 1.0)).outcome is Outcome.SAMPLE
    refused = ground.receive(UAV, b"0,4,environ_msgs/msg/Pth,pth,1a2b3c4d")
    assert refused.outcome is Outcome.REFUSED
    assert ground.registrations(UAV) == {}
    after = ground.receive(UAV, data(1, 1.1))
    assert after.outcome is Outcome.UNKNOWN_CODE and after.sample is None
    assert after.replies == (b"1,\x04",)


def test_truncated_layout_from_a_smaller_radio_is_a_mismatch(typestore: Any) -> None:
    ground = ReceiverSession(typestore, ManualClock(), max_payload=256)
    ground.receive(UAV, b"2,uav1")
    small = compile_layout(typestore, "uavmesh_msgs/msg/RollPlan", 40)
    assert small.truncated
    spec = SpecFrame.for_layout(4, "plan", small).encode()
    assert ground.receive(UAV, spec).outcome is Outcome.REFUSED
    signed_ground = ReceiverSession(typestore, ManualClock(), max_payload=40 + 8,
                                  signer=Signer(bytes(16)), address=1)
    assert signed_ground.trailer == 8  # signing shrinks the budget by the trailer


def test_different_definition_refused(typestore: Any, tmp_path: Path) -> None:
    pkg = tmp_path / "environ2_msgs" / "msg"
    pkg.mkdir(parents=True)
    (pkg / "Pth.msg").write_text("std_msgs/Header header\nuint16 serial\nfloat32 pressure\n")
    (pkg / "Quiet.msg").write_text("uint8 DONT_TRANSMIT=1\nfloat32 x\n")
    uav_typestore = load_typestore([tmp_path])
    ground = ReceiverSession(typestore, ManualClock())
    ground.receive(UAV, b"2,uav1")
    other = compile_layout(uav_typestore, "environ2_msgs/msg/Pth", 256)
    assert ground.receive(UAV, SpecFrame.for_layout(4, "p", other).encode()).outcome is (
        Outcome.REFUSED)  # the ground has no such type
    fake = SpecFrame(5, PTH, "pth", other.digest)  # same name, other fields
    assert ground.receive(UAV, fake.encode()).outcome is Outcome.REFUSED
    quiet_ground = ReceiverSession(uav_typestore, ManualClock())
    quiet_ground.receive(UAV, b"2,uav1")
    quiet = compile_layout(uav_typestore, "environ2_msgs/msg/Quiet", 256)
    assert not quiet.transmit
    assert quiet_ground.receive(UAV, SpecFrame.for_layout(6, "q", quiet).encode()).outcome is (
        Outcome.REFUSED)


def test_bad_frames_counted_by_reason(typestore: Any, caplog: pytest.LogCaptureFixture) -> None:
    ground = registered(typestore)
    with caplog.at_level(logging.WARNING, logger="uavmesh.link.receiver"):
        for raw in (b"", b"\x01", b"2,a b", b"2,a b", data(0, 1.0, b"short")):
            assert ground.receive(UAV, raw).outcome is Outcome.BAD
    stats = ground.stats()[UAV]
    assert stats.bad == {"empty": 1, "reserved code": 1, "bad text": 2, "bad length": 1}
    assert stats.codes[4].bad == {"bad length": 1} and stats.codes[4].frames == 1
    assert stats.frames == 7  # hostname + spec + 5
    assert caplog.text.count("bad frame from uav1") == 4  # once per reason


def test_sender_role_frames_are_left_for_an_endpoint(typestore: Any) -> None:
    ground = registered(typestore)
    for raw in (b"0,\x04", b"1,\x04", b"3"):
        assert ground.receive(UAV, raw).outcome is Outcome.CONTROL


def test_counts_drops_duplicates_late(typestore: Any) -> None:
    ground = registered(typestore)
    outcomes = [ground.receive(UAV, data(s % 256, 1.0 + s)).outcome
                for s in (0, 1, 1, 3, 2, 5, 130, 130)]
    assert outcomes.count(Outcome.DUPLICATE) == 2
    code = ground.stats()[UAV].codes[4]
    assert (code.frames, code.samples, code.drops, code.duplicates, code.late) == (8, 6, 125, 2, 1)


def test_late_sample_flagged(typestore: Any) -> None:
    ground = registered(typestore)
    for seq in (0, 2):
        ground.receive(UAV, data(seq, float(seq)))
    sample = ground.receive(UAV, data(1, 1.0)).sample
    assert sample is not None and sample.late


def test_spec_again_keeps_counts_new_type_replaces(typestore: Any) -> None:
    ground = registered(typestore)
    ground.receive(UAV, data(0, 1.0))
    ground.receive(UAV, data(2, 2.0))
    pth = SpecFrame.for_layout(4, "pth", compile_layout(typestore, PTH, 256)).encode()
    assert ground.receive(UAV, pth).replies == (b"0,\x04",)  # the ack was lost: ack again
    assert ground.stats()[UAV].codes[4].drops == 1
    wind = compile_layout(typestore, "environ_msgs/msg/Wind", 256)
    ground.receive(UAV, SpecFrame.for_layout(4, "wind", wind).encode())
    reg = ground.registrations(UAV)[4]
    assert (reg.topic, reg.type_name) == ("wind", "environ_msgs/msg/Wind")
    code4 = ground.stats()[UAV].codes[4]  # the counters go on across the re-registration
    assert (code4.topic, code4.frames, code4.samples, code4.drops) == ("wind", 2, 2, 1)
    # The topic moves to another code: the old code is forgotten, its counts kept.
    ground.receive(UAV, SpecFrame.for_layout(5, "wind", wind).encode())
    assert set(ground.registrations(UAV)) == {5}
    retired = ground.stats()[UAV].retired
    assert retired is not None and (retired.frames, retired.samples) == (2, 2)
    ground.receive(UAV, SpecFrame.for_layout(4, "pth", compile_layout(typestore, PTH, 256))
                   .encode())
    assert ground.stats()[UAV].codes[4].samples == 2  # code 4 again: its counts come back


def test_new_hostname_forgets_codes(typestore: Any, caplog: pytest.LogCaptureFixture) -> None:
    ground = registered(typestore)
    with caplog.at_level(logging.WARNING, logger="uavmesh.link.receiver"):
        ground.receive(UAV, b"2,uav2")
        ground.receive(UAV + 1, b"2,uav2")
    assert ground.hostname(UAV) == "uav2" and ground.registrations(UAV) == {}
    assert "now calls itself 'uav2'" in caplog.text and "also used by" in caplog.text
    assert ground.address_of("uav2") == UAV + 1


def test_sender_restart_after_silence_counts_no_drops(typestore: Any) -> None:
    clock = ManualClock()
    ground = registered(typestore, clock)
    for seq in range(200):
        ground.receive(UAV, data(seq, 100.0 + seq * 0.05))
    clock.advance(10)  # reboot: silent, then hostname, spec, data from seq 0
    ground.receive(UAV, b"2,uav1")
    layout = compile_layout(typestore, PTH, 256)
    ground.receive(UAV, SpecFrame.for_layout(4, "pth", layout).encode())
    for seq in range(5):
        assert ground.receive(UAV, data(seq, 200.0 + seq)).outcome is Outcome.SAMPLE
    code = ground.stats()[UAV].codes[4]
    assert (code.drops, code.resyncs, code.samples) == (0, 1, 205)


def test_hostname_while_streaming_is_not_a_restart(typestore: Any) -> None:
    clock = ManualClock()
    ground = registered(typestore, clock)
    for seq in range(10):
        ground.receive(UAV, data(seq, float(seq)))
        clock.advance(0.05)
    ground.receive(UAV, b"2,uav1")  # a late re-send of the hostname
    ground.receive(UAV, data(12, 12.0))
    assert ground.stats()[UAV].codes[4].drops == 2


def test_junk_gets_no_state_and_the_table_evicts_the_idlest(
    typestore: Any, caplog: pytest.LogCaptureFixture
) -> None:
    clock = ManualClock()
    ground = ReceiverSession(typestore, clock, max_sources=3)
    for address in range(10):
        ground.receive(address, b"\x00")  # junk: counted, no state
    assert ground.stats() == {} and ground.stranger_stats().bad == {"reserved code": 10}
    for address in range(100, 110):  # ten hostnames: the idlest are evicted
        clock.advance(1.0)
        assert ground.receive(address, b"2,h%d" % address).outcome is Outcome.HOSTNAME
    assert sorted(ground.stats()) == [107, 108, 109]
    assert ground.guard_stats().evicted_sources == 7
    assert ground.stranger_stats().frames == 10 + 7  # the evicted sources' frames kept
    assert ground.hostname(100) is None and ground.address_of("h100") is None
    clock.advance(61.0)  # without a sensor a source expires
    ground.receive(200, b"2,uav1")
    assert sorted(ground.stats()) == [200] and ground.guard_stats().expired_sources == 3


def test_registered_sources_outlive_unregistered_ones(typestore: Any) -> None:
    clock = ManualClock()
    ground = registered(typestore, clock, max_sources=2)
    for address in range(1000):  # a hostname flood from spoofed addresses
        clock.advance(0.01)
        ground.receive(address, b"2,junk")
    assert ground.hostname(UAV) == "uav1" and set(ground.registrations(UAV)) == {4}
    assert ground.receive(UAV, data(0, 1.0)).outcome is Outcome.SAMPLE
    assert ground.guard_stats().evicted_sources == 999


def test_signed_ground(typestore: Any) -> None:
    signer = Signer(bytes(range(16)))
    ground = ReceiverSession(typestore, ManualClock(), signer=signer, address=0xFF,
                             replay_window=5.0)

    def send(frame: Any) -> Any:
        return ground.receive(UAV, encode(frame, source=UAV, signer=signer))

    send(HostnameFrame("uav1"))
    layout = compile_layout(typestore, PTH, 256, trailer=8)
    result = send(SpecFrame.for_layout(4, "pth", layout))
    assert decode(result.replies[0], source=0xFF, signer=signer) == AckFrame(4)
    assert send(DataFrame(4, 0, 100.0, bytes(14))).outcome is Outcome.SAMPLE
    assert send(DataFrame(4, 1, 110.0, bytes(14))).outcome is Outcome.SAMPLE
    assert send(DataFrame(4, 0, 100.0, bytes(14))).frame == BadFrame(
        Reason.REPLAYED, "code 4 seq 0 GPS time 100.0 is outside the replay window")
    assert ground.receive(UAV, DataFrame(4, 2, 111.0, bytes(14)).encode()).outcome is (
        Outcome.BAD)  # unsigned: bad signature
    assert ground.stats()[UAV].bad == {"replayed": 1, "bad signature": 1}


def test_receive_payload_stamps_every_packed_sample_with_the_given_rx_time(
    typestore: Any,
) -> None:
    ground = registered(typestore, ManualClock(7.0))
    results = ground.receive_payload(UAV, data(0, 1.0) + data(1, 2.0), rx_time=3.5)
    assert [r.sample.rx_time for r in results if r.sample] == [3.5, 3.5]
    assert [r.sample.rx_time for r in ground.receive_payload(UAV, data(2, 3.0)) if r.sample] == [
        7.0]


def test_reply_memory_is_bounded_and_counted(typestore: Any) -> None:
    ground = ReceiverSession(typestore, ManualClock(), limits=SessionLimits(max_reply_memory=2))
    for address in (1, 2, 3, 4):
        assert ground.receive(address, data(0, 1.0)).replies == (b"3",)
    assert ground.guard_stats().evicted_replies == 2


def test_a_refused_hostname_is_answered_again_once_forgotten(typestore: Any) -> None:
    limits = SessionLimits(max_reply_memory=2, fleet_hostnames=frozenset({"uav1"}))
    ground = ReceiverSession(typestore, ManualClock(), limits=limits)

    def outcome(hostname: str) -> Outcome:
        result = ground.receive(9, HostnameFrame(hostname).encode())
        assert result.frame == HostnameFrame(hostname)
        return result.outcome

    assert [outcome(h) for h in ("x1", "x1", "x2", "x3")] == [
        Outcome.REFUSED, Outcome.IGNORED, Outcome.REFUSED, Outcome.REFUSED]
    assert outcome("x1") is Outcome.REFUSED  # the oldest, forgotten when x3 came
    assert outcome("x3") is Outcome.IGNORED  # the newest, remembered


def test_every_evicted_code_is_counted(typestore: Any) -> None:
    ground = registered(typestore, limits=SessionLimits(max_codes=1))
    layout = compile_layout(typestore, PTH, 256)
    for code in (5, 6, 7):
        ground.receive(UAV, SpecFrame.for_layout(code, f"t{code}", layout).encode())
    assert sorted(ground.registrations(UAV)) == [7]
    assert ground.guard_stats().evicted_codes == 3


def test_each_refused_spec_is_warned_once_and_answered_with_its_frame(
    typestore: Any, caplog: pytest.LogCaptureFixture
) -> None:
    ground = registered(typestore, limits=SessionLimits(refusal_burst=3, refusal_rate=0.0))
    specs = [SpecFrame(5, PTH, "pth2", bytes(4)), SpecFrame(6, PTH, "pth3", bytes(4))]
    with caplog.at_level(logging.DEBUG, logger="uavmesh.link.receiver"):
        results = [ground.receive(UAV, spec.encode()) for spec in (*specs, specs[0], specs[1])]
    assert [(r.frame, r.outcome) for r in results] == [
        (specs[0], Outcome.REFUSED), (specs[1], Outcome.REFUSED), (specs[0], Outcome.REFUSED),
        (specs[1], Outcome.IGNORED)]  # a burst of 3, no refill
    refusals = [r.levelno for r in caplog.records if "refusing sensor code" in r.getMessage()]
    assert refusals == [logging.WARNING, logging.WARNING, logging.DEBUG]


def test_junk_from_a_stranger_is_logged_with_its_address(
    typestore: Any, caplog: pytest.LogCaptureFixture
) -> None:
    ground = ReceiverSession(typestore, ManualClock())
    with caplog.at_level(logging.WARNING, logger="uavmesh.link.receiver"):
        ground.receive(9, b"\x00")
    assert "bad frame from [0000000000000009] (no accepted hostname)" in caplog.text


def test_unknown_codes_are_answered_each_and_the_reply_memory_is_least_recent_first(
    typestore: Any,
) -> None:
    clock = ManualClock(10.0)
    ground = registered(typestore, clock, limits=SessionLimits(max_reply_memory=3))
    assert [ground.receive(UAV, data(0, 1.0, code=c)).replies for c in (5, 6)] == [
        (b"1,\x05",), (b"1,\x06",)]
    clock.advance(1.0)
    assert ground.receive(UAV, data(1, 2.0, code=5)).replies == (b"1,\x05",)  # 5: the newest
    for code in (7, 8):  # 8 makes room: 6, the least recent, is forgotten
        assert ground.receive(UAV, data(1, 2.0, code=code)).replies == (bytes((49, 44, code)),)
    assert ground.receive(UAV, data(2, 2.1, code=5)).replies == ()  # 5 still remembered
    assert ground.receive(UAV, data(2, 2.1, code=6)).replies == (b"1,\x06",)


def test_a_hostname_again_or_renamed_within_the_allow_list(typestore: Any) -> None:
    limits = SessionLimits(fleet_hostnames=frozenset({"uav1", "uav2"}))
    ground = ReceiverSession(typestore, ManualClock(), limits=limits)
    for hostname in ("uav1", "uav1", "uav2"):
        result = ground.receive(UAV, HostnameFrame(hostname).encode())
        assert (result.frame, result.outcome) == (HostnameFrame(hostname), Outcome.HOSTNAME)
    assert ground.hostname(UAV) == "uav2"


@pytest.mark.parametrize(("silence", "drops"), [(2.0, 0), (1.5, 2)])
def test_a_hostname_after_restart_silence_rebases_the_count(
    typestore: Any, silence: float, drops: int
) -> None:
    clock = ManualClock(1000.0)
    ground = registered(typestore, clock)
    for seq in range(10):
        ground.receive(UAV, data(seq, 1000.0 + seq))
    clock.advance(silence)  # exactly restart_silence (2 s) is a restart; less is not
    ground.receive(UAV, b"2,uav1")
    ground.receive(UAV, data(12, 1012.0))
    assert ground.stats()[UAV].codes[4].drops == drops


def test_results_carry_their_frame_and_unknown_codes_are_answered_per_source(
    typestore: Any,
) -> None:
    ground = registered(typestore)
    frames = [DataFrame(4, 0, 1.0, bytes(14)), DataFrame(4, 0, 1.0, bytes(14)),
              DataFrame(9, 0, 1.0, b"")]
    results = [ground.receive(UAV, frame.encode()) for frame in frames]
    assert [(r.frame, r.outcome) for r in results] == [
        (frames[0], Outcome.SAMPLE), (frames[1], Outcome.DUPLICATE),
        (frames[2], Outcome.UNKNOWN_CODE)]
    ground.receive(UAV + 1, b"2,uav2")
    assert ground.receive(UAV + 1, frames[2].encode()).replies == (b"1,\t",)  # its own answer
    short = ground.receive(UAV, data(1, 2.0, payload=bytes(3)))
    assert isinstance(short.frame, BadFrame) and short.frame.detail == (
        "code 4 (pth): payload of 3 bytes, layout has 14")


def test_a_signed_session_needs_its_own_address(typestore: Any) -> None:
    with pytest.raises(SessionError, match=r"^a signed session needs its own radio address$"):
        ReceiverSession(typestore, ManualClock(), signer=Signer(bytes(16)))


@pytest.mark.parametrize("signed", [False, True])
def test_a_digest_mismatch_names_both_digests_the_max_payload_and_the_signing(
    typestore: Any, caplog: pytest.LogCaptureFixture, signed: bool
) -> None:
    signer = Signer(bytes(range(16))) if signed else None
    ground = ReceiverSession(typestore, ManualClock(), signer=signer, address=0xFF)

    def send(frame: Any) -> Any:
        return ground.receive(UAV, encode(frame, source=UAV, signer=signer))

    send(HostnameFrame("uav1"))
    ours = compile_layout(typestore, PTH, 256, trailer=8 if signed else 0).digest_hex
    with caplog.at_level(logging.WARNING, logger="uavmesh.link.receiver"):
        assert send(SpecFrame(4, PTH, "pth", DIGEST)).outcome is Outcome.REFUSED
    line = caplog.records[-1].getMessage()
    signing = "signed" if signed else "unsigned"
    assert line.endswith(
        f": digest mismatch: sender 1a2b3c4d, ground {ours} for max payload 256 ({signing});"
        " the two sides disagree on the message definition, or on max payload or signing")


def test_the_default_replay_window_is_60_s(typestore: Any) -> None:
    signer = Signer(bytes(range(16)))
    ground = ReceiverSession(typestore, ManualClock(), signer=signer, address=0xFF)

    def send(frame: Any) -> Any:
        return ground.receive(UAV, encode(frame, source=UAV, signer=signer))

    send(HostnameFrame("uav1"))
    send(SpecFrame.for_layout(4, "pth", compile_layout(typestore, PTH, 256, trailer=8)))
    assert send(DataFrame(4, 0, 100.0, bytes(14))).outcome is Outcome.SAMPLE
    assert send(DataFrame(4, 2, 160.5, bytes(14))).outcome is Outcome.SAMPLE
    replayed = send(DataFrame(4, 1, 100.0, bytes(14)))  # 60.5 s behind the newest
    assert replayed.outcome is Outcome.BAD and replayed.frame.reason is Reason.REPLAYED  # type: ignore[union-attr]


def test_every_result_carries_the_frame_it_is_about(typestore: Any) -> None:
    limits = SessionLimits(fleet_addresses=frozenset({UAV}))
    ground = registered(typestore, limits=limits)
    outsider, ack = HostnameFrame("uav9"), AckFrame(4)
    assert (ground.handle(UAV + 5, outsider).frame, ground.handle(UAV + 5, outsider).outcome) == (
        outsider, Outcome.IGNORED)
    spec = SpecFrame.for_layout(5, "pth5", compile_layout(typestore, PTH, 256))
    for frame, outcome in ((ack, Outcome.CONTROL), (spec, Outcome.REGISTERED)):
        result = ground.handle(UAV, frame)
        assert (result.frame, result.outcome) == (frame, outcome)


def test_a_strangers_frames_come_back_in_their_results(typestore: Any) -> None:
    ground = ReceiverSession(typestore, ManualClock())
    sample, ack = DataFrame(4, 0, 1.0, bytes(14)), AckFrame(4)
    result = ground.handle(UAV, sample)
    assert (result.frame, result.outcome, result.replies) == (
        sample, Outcome.UNKNOWN_SOURCE, (b"3",))
    result = ground.handle(UAV, ack)
    assert (result.frame, result.outcome, result.replies) == (ack, Outcome.CONTROL, ())
    assert ground.stranger_stats().frames == 2 and ground.stats() == {}


def test_refused_hostnames_count_as_strangers_frames(typestore: Any) -> None:
    limits = SessionLimits(fleet_hostnames=frozenset({"uav1"}))
    ground = ReceiverSession(typestore, ManualClock(), limits=limits)
    for _ in range(3):
        ground.receive(UAV, b"2,uav9")
    assert ground.stranger_stats().frames == 3 and ground.stats() == {}


def test_a_full_reply_memory_forgets_its_oldest_entry(typestore: Any) -> None:
    ground = ReceiverSession(typestore, ManualClock(), limits=SessionLimits(max_reply_memory=2))
    for address in (1, 2, 3):  # all within one reply interval: 1 is forgotten for 3
        assert ground.receive(address, data(0, 1.0)).replies == (b"3",)
    assert ground.receive(2, data(1, 1.1)).replies == ()  # remembered
    assert ground.receive(1, data(1, 1.1)).replies == (b"3",)  # forgotten: answered again


@pytest.mark.parametrize("window", [0.0, -1.0, float("nan")])
def test_a_replay_window_that_is_not_positive_is_refused_at_once(typestore: Any,
                                                                window: float) -> None:
    """Not later, from the first spec frame off the air (which must never raise)."""
    with pytest.raises(SessionError, match=r"^replay_window must be positive, got "):
        ReceiverSession(typestore, ManualClock(), replay_window=window)
