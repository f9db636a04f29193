"""Packed payloads: Packer -> radio payload -> ReceiverSession.receive_payload round trips,
signed and unsigned, for every message type on the radio path, and malformed packed payloads."""

from __future__ import annotations

import logging

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uavmesh.clock import ManualClock
from uavmesh.codec import HEADER_SIZE, SIGNATURE_SIZE, Layout, compile_layout
from uavmesh.link import (
    BadFrame,
    DataFrame,
    LinkEndpoint,
    Outcome,
    Packer,
    ReceiverSession,
    SenderSession,
    SessionError,
    Signer,
    SpecFrame,
    decode,
    split_packed,
)
from uavmesh.link.frames import Reason
from uavmesh.msgs import ROLL_PLAN_TYPE, load_typestore

UAV = 0x0013A20040000001
GROUND = 0x0013A200400000FF
TYPESTORE = load_typestore()
KEY = Signer(bytes(range(16)))
RADIO_TYPES = (
    "environ_msgs/msg/Pth",
    "environ_msgs/msg/Wind",
    "environ_msgs/msg/Gas",
    "sensor_msgs/msg/NavSatFix",
    ROLL_PLAN_TYPE,
)
"""Every type that crosses the radio: the simulated aircraft's uplink and the plans' downlink."""
SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


class Link:
    """A sender and a receiver that completed the handshake for one code per type."""

    def __init__(self, types: tuple[str, ...], *, signed: bool, max_payload: int = 256) -> None:
        signer = KEY if signed else None
        self.clock = ManualClock(100.0)
        self.sender = SenderSession("uav1", self.clock, max_payload=max_payload, signer=signer,
                                    address=UAV, peer=GROUND)
        self.ground = ReceiverSession(TYPESTORE, self.clock, max_payload=max_payload,
                                      signer=signer, address=GROUND)
        trailer = self.sender.trailer
        self.layouts: dict[int, Layout] = {}
        for index, type_name in enumerate(types):
            layout = compile_layout(TYPESTORE, type_name, max_payload, trailer)
            self.layouts[self.sender.add_sensor(f"topic{index}", layout)] = layout
        for raw in self.sender.poll():  # hostname, then the specs
            for reply in self.ground.receive(UAV, raw).replies:
                self.sender.receive(GROUND, reply)
        assert self.sender.all_acked
        self.packer: Packer[int] = Packer(max_payload - trailer, 10.0, self.sender.seal)


def samples(link: Link) -> st.SearchStrategy[list[tuple[int, float, bytes]]]:
    """Samples of the link's codes in any order, their GPS times increasing (as on board)."""
    drawn = st.lists(st.sampled_from(sorted(link.layouts)).flatmap(lambda code: st.tuples(
        st.just(code),
        st.binary(min_size=link.layouts[code].size, max_size=link.layouts[code].size))),
        min_size=1, max_size=60)
    return drawn.map(lambda items: [(code, 1.4e9 + 0.01 * i, body)
                                    for i, (code, body) in enumerate(items)])


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
@pytest.mark.parametrize("type_name", RADIO_TYPES)
@SETTINGS
@given(data=st.data())
def test_pack_split_round_trip(type_name: str, signed: bool, data: st.DataObject) -> None:
    link = Link((type_name, "environ_msgs/msg/Pth"), signed=signed)
    drawn = data.draw(samples(link))
    payloads = []
    for code, gps_time, payload in drawn:
        frame = link.sender.data_frame(code, gps_time, payload)
        assert frame is not None
        payloads += [b.payload for b in link.packer.add(frame, code, gps_time, now=gps_time)]
    last = link.packer.take(0.0, force=True)
    payloads += [last.payload] if last is not None else []
    assert all(len(p) <= 256 for p in payloads)
    got = [r for p in payloads for r in link.ground.receive_payload(UAV, p)]
    assert [r.outcome for r in got] == [Outcome.SAMPLE] * len(drawn)
    assert [(r.sample.code, r.sample.gps_time, r.sample.payload) for r in got  # type: ignore[union-attr]
            ] == drawn
    largest = max(HEADER_SIZE + layout.size for layout in link.layouts.values())
    if len(drawn) > 1 and 2 * largest <= link.packer.capacity:
        assert len(payloads) < len(drawn)


@pytest.mark.parametrize("type_name", RADIO_TYPES)
@SETTINGS
@given(data=st.data())
def test_split_packed_inverts_concatenation(type_name: str, data: st.DataObject) -> None:
    sizes = {4: compile_layout(TYPESTORE, type_name, 256).size, 200: 0, 9: 3}
    frames = data.draw(st.lists(st.sampled_from(sorted(sizes)).flatmap(lambda code: st.builds(
        DataFrame, st.just(code), st.integers(0, 255), st.floats(allow_nan=False,
                                                                 allow_infinity=False),
        st.binary(min_size=sizes[code], max_size=sizes[code]))), min_size=1, max_size=12))
    first = decode(b"".join(f.encode() for f in frames))
    assert isinstance(first, DataFrame)
    assert split_packed(first, sizes.get) == frames


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
def test_a_lone_frame_is_byte_identical_to_an_unpacked_one(signed: bool) -> None:
    link, twin = Link(RADIO_TYPES[:1], signed=signed), Link(RADIO_TYPES[:1], signed=signed)
    body = bytes(link.layouts[4].size)
    frame = link.sender.data_frame(4, 5.0, body)
    assert frame is not None
    [batch] = link.packer.add(frame, 4, 5.0, 5.0) or [link.packer.take(5.0, force=True)]
    assert batch is not None
    assert batch.payload == twin.sender.data(4, 5.0, body)
    assert len(batch.payload) == HEADER_SIZE + len(body) + (SIGNATURE_SIZE if signed else 0)
    [old] = twin.ground.receive_payload(UAV, batch.payload)
    assert old.outcome is Outcome.SAMPLE
    assert link.ground.receive(UAV, batch.payload).outcome is Outcome.SAMPLE  # the old entry


def packed(link: Link, count: int, code: int = 4) -> bytes:
    """``count`` frames of ``code`` back to back, unsigned."""
    body = bytes(link.layouts[code].size)
    return b"".join(link.sender.data_frame(code, 1.0 + i, body) or b"" for i in range(count))


@pytest.mark.parametrize(
    ("tail", "outcome", "reason"),
    [
        (b"\x04\x00", Outcome.BAD, Reason.SHORT),  # fewer bytes than a header
        (bytes((4, 7)) + bytes(8) + bytes(3), Outcome.BAD, Reason.BAD_LENGTH),  # cut frame
        (b"2,uav2", Outcome.BAD, Reason.RESERVED_CODE),  # a control frame is never packed
        (bytes((2,)) + bytes(20), Outcome.BAD, Reason.RESERVED_CODE),
        (bytes((4, 7)) + b"\x00" * 6 + b"\xf0\x7f" + bytes(20), Outcome.BAD, Reason.BAD_TIME),
        (bytes((77, 0)) + bytes(30), Outcome.UNKNOWN_CODE, None),
    ],
    ids=["short", "cut", "control", "reserved", "nan-time", "unknown-code"],
)
def test_malformed_rest_is_counted_once_and_the_frames_before_are_kept(
    tail: bytes, outcome: Outcome, reason: Reason | None
) -> None:
    link = Link(("environ_msgs/msg/Pth",), signed=False)
    results = link.ground.receive_payload(UAV, packed(link, 3) + tail)
    assert [r.outcome for r in results] == [Outcome.SAMPLE] * 3 + [outcome]
    if reason is not None:
        assert isinstance(results[-1].frame, BadFrame) and results[-1].frame.reason is reason
    else:
        assert results[-1].replies == (b"1,M",)  # '1,' + code 77
    stats = link.ground.unpacker.stats()
    assert stats.packed == 1 and stats.malformed == {
        "unknown code" if reason is None else str(reason): 1}
    assert sum(link.ground.stats()[UAV].bad.values()) == (reason is not None)


def test_signed_packed_payload_carries_one_trailer_over_every_frame() -> None:
    link = Link(("environ_msgs/msg/Pth", "environ_msgs/msg/Wind"), signed=True)
    frames = packed(link, 2) + packed(link, 2, code=5)
    payload = link.sender.seal(frames)
    assert payload == KEY.sign(UAV, frames) and len(payload) == len(frames) + SIGNATURE_SIZE
    results = link.ground.receive_payload(UAV, payload)
    assert [r.outcome for r in results] == [Outcome.SAMPLE] * 4
    tampered = bytearray(payload)
    tampered[HEADER_SIZE + 2] ^= 1  # a byte of the first frame's fields
    [bad] = link.ground.receive_payload(UAV, bytes(tampered))
    assert isinstance(bad.frame, BadFrame) and bad.frame.reason is Reason.BAD_SIGNATURE
    per_frame = b"".join(KEY.sign(UAV, packed(link, 1)) for _ in range(2))  # two trailers
    assert link.ground.receive_payload(UAV, per_frame)[0].outcome is Outcome.BAD


@SETTINGS
@given(rest=st.binary(max_size=80), signed=st.booleans())
def test_any_rest_never_raises_and_keeps_the_intact_frames(rest: bytes, signed: bool) -> None:
    link = Link(("environ_msgs/msg/Pth", "environ_msgs/msg/Gas"), signed=signed)
    payload = link.sender.seal(packed(link, 2) + rest)
    results = link.ground.receive_payload(UAV, payload)
    assert [r.outcome for r in results[:2]] == [Outcome.SAMPLE] * 2
    assert len(results) >= 2 + bool(rest) or signed
    assert link.ground.unpacker.stats().payloads == 1


def test_endpoint_routes_a_packed_payload_to_its_receiver() -> None:
    link = Link(("environ_msgs/msg/Pth",), signed=False)
    endpoint = LinkEndpoint(link.ground)
    assert [r.outcome for r in endpoint.receive_payload(UAV, packed(link, 4))] == [
        Outcome.SAMPLE] * 4
    assert [r.outcome for r in endpoint.receive_payload(UAV, b"0,\x04")] == [Outcome.CONTROL]


class TestPacker:
    def test_a_payload_is_due_one_budget_after_its_oldest_sample(self) -> None:
        packer: Packer[str] = Packer(100, 0.1)
        assert packer.add(bytes(20), "a", 10.0, now=10.02) == []
        assert packer.add(bytes(20), "b", 10.05, now=10.05) == []
        assert packer.due() == pytest.approx(10.1) and packer.oldest == 10.0
        assert packer.take(10.09) is None
        batch = packer.take(10.1)
        assert batch is not None and batch.tags == ("a", "b") and batch.payload == bytes(40)
        assert len(packer) == 0 and packer.due() is None and packer.take(99.0) is None

    def test_a_sample_older_than_the_budget_goes_at_once(self) -> None:
        packer: Packer[str] = Packer(100, 0.1)
        packer.add(bytes(20), "late", 5.0, now=9.0)
        assert packer.take(9.0) is not None

    def test_the_budget_counts_from_the_add_for_a_stamp_in_the_future(self) -> None:
        packer: Packer[str] = Packer(100, 0.1)
        packer.add(bytes(20), "a", 50.0, now=9.0)
        assert packer.due() == pytest.approx(9.1)

    def test_full_payloads_go_without_waiting(self) -> None:
        packer: Packer[int] = Packer(100, 5.0, seal=lambda b: b + b"!")
        out = [b for i in range(10) for b in packer.add(bytes(30), i, 0.0, 0.0)]
        assert [b.tags for b in out] == [(0, 1, 2), (3, 4, 5), (6, 7, 8)]
        assert all(b.payload == bytes(90) + b"!" for b in out)
        assert packer.add(bytes(40), 10, 0.0, 0.0) == []  # 30 + 40: a 30-byte frame still fits
        assert packer.add(bytes(25), 11, 0.0, 0.0)[0].tags == (9, 10, 11)  # 5 bytes left

    def test_budget_zero_sends_every_frame_alone(self) -> None:
        packer: Packer[int] = Packer(100, 0.0)
        assert [b.tags for i in range(3) for b in packer.add(bytes(20), i, 0.0, 0.0)] == [
            (0,), (1,), (2,)]
        assert not packer.enabled and len(packer) == 0

    def test_rejects_what_cannot_fit(self) -> None:
        with pytest.raises(SessionError, match="5 bytes cannot hold a data frame"):
            Packer(5)
        with pytest.raises(SessionError, match="51-byte frame exceeds the payload of 50"):
            Packer[int](50).add(bytes(51), 0, 0.0, 0.0)

    def test_a_frame_of_exactly_the_capacity_goes_alone(self) -> None:
        packer: Packer[int] = Packer(HEADER_SIZE, 5.0)  # room for one empty-payload frame
        [batch] = packer.add(bytes(HEADER_SIZE), 0, 1.0, 1.0)
        assert batch.tags == (0,) and len(packer) == 0

    def test_a_frame_that_does_not_fit_closes_the_open_payload(self) -> None:
        packer: Packer[str] = Packer(100, 5.0)
        assert packer.add(bytes(30), "a", 1.0, 1.0) == []
        closed = packer.add(bytes(80), "b", 2.0, 2.0)  # 110 bytes: "a" goes, then "b" alone
        assert [(b.tags, len(b.payload), b.oldest) for b in closed] == [
            (("a",), 30, 1.0), (("b",), 80, 2.0)]
        assert len(packer) == 0

    def test_frames_that_fill_the_payload_exactly_go_together(self) -> None:
        packer: Packer[str] = Packer(100, 5.0)
        assert packer.add(bytes(30), "a", 3.0, 3.0) == []
        [full] = packer.add(bytes(70), "b", 4.0, 4.0)
        assert full.tags == ("a", "b") and len(full.payload) == 100 and full.oldest == 3.0
        assert packer.add(bytes(30), "c", 5.0, 5.0) == []  # the next payload starts empty
        assert packer.add(bytes(70), "d", 5.0, 5.0)[0].tags == ("c", "d")

def test_stats_count_packed_payloads() -> None:
    link = Link(("environ_msgs/msg/Pth",), signed=False)
    link.ground.receive_payload(UAV, packed(link, 3))
    link.ground.receive_payload(UAV, packed(link, 1))
    stats = link.ground.unpacker.stats()
    assert (stats.payloads, stats.packed, stats.frames, dict(stats.malformed)) == (2, 1, 3, {})
    link.ground.receive_payload(UAV, packed(link, 2))
    link.ground.receive_payload(UAV, packed(link, 2) + bytes((4, 0)))
    link.ground.receive_payload(UAV, packed(link, 1) + bytes((4, 0)))
    stats = link.ground.unpacker.stats()
    assert (stats.payloads, stats.packed, stats.frames, dict(stats.malformed)) == (
        5, 4, 3 + 2 + 3 + 2, {"short": 2})


def test_a_malformed_rest_is_logged_once_per_source_and_reason(
    caplog: pytest.LogCaptureFixture,
) -> None:
    link = Link(("environ_msgs/msg/Pth",), signed=False)
    short, unknown = packed(link, 2) + bytes((4, 0)), packed(link, 1) + bytes((77, 0)) + bytes(8)
    with caplog.at_level(logging.DEBUG, logger="uavmesh.link.packing"):
        for payload in (short, short, unknown):
            link.ground.receive_payload(UAV, payload)
        link.ground.receive(UAV + 1, b"2,uav2")
        link.ground.receive(UAV + 1, SpecFrame.for_layout(4, "pth", link.layouts[4]).encode())
        link.ground.receive_payload(UAV + 1, short)  # another source: its first one
    records = [(r.levelno, r.getMessage()) for r in caplog.records
               if r.name == "uavmesh.link.packing"]
    assert [level for level, _ in records] == [logging.WARNING, logging.DEBUG, logging.WARNING,
                                               logging.WARNING]
    assert "2 frame(s) kept" in records[0][1] and "(short: data frame of 2 bytes" in records[0][1]
    assert "1 frame(s) kept" in records[2][1] and "(unknown code: code 77)" in records[2][1]


def test_an_unparsable_rest_says_where_it_starts() -> None:
    link = Link(("environ_msgs/msg/Pth",), signed=False)
    frames = packed(link, 3)
    *_, control = link.ground.receive_payload(UAV, frames + b"2,uav2")
    assert isinstance(control.frame, BadFrame) and control.frame.detail == (
        f"byte 0x32 at byte {len(frames)} of a packed payload, not a sensor code")
    short = bytes((4, 0))
    *_, cut = link.ground.receive_payload(UAV, frames + short)
    bad = decode(short)
    assert isinstance(bad, BadFrame) and isinstance(cut.frame, BadFrame)
    assert cut.frame.detail == f"{bad.detail} at byte {len(frames)} of a packed payload"


def test_a_payload_of_an_unregistered_code_is_answered_with_1() -> None:
    link = Link(("environ_msgs/msg/Pth",), signed=False)
    [result] = link.ground.receive_payload(UAV, DataFrame(9, 0, 1.0, bytes(40)).encode())
    assert result.outcome is Outcome.UNKNOWN_CODE and result.replies == (b"1,\t",)
