"""One node, both roles: demultiplexing by frame kind."""

from __future__ import annotations

from typing import Any

import pytest

from uavmesh.clock import ManualClock
from uavmesh.codec import compile_layout
from uavmesh.link import (
    AckFrame,
    DataFrame,
    HostnameFrame,
    LinkEndpoint,
    Outcome,
    ReceiverSession,
    SenderSession,
    SessionError,
    Signer,
    SpecFrame,
    decode,
)

UAV, GROUND = 0x0013A20040000001, 0x0013A200400000FF


def test_routes_answers_to_the_sender_and_the_rest_to_the_receiver(typestore: Any) -> None:
    clock = ManualClock()
    receiver = ReceiverSession(typestore, clock)
    node = LinkEndpoint(receiver)
    down = SenderSession("ground", clock)
    plan = compile_layout(typestore, "uavmesh_msgs/msg/RollPlan", 256)
    code = down.add_sensor("plan", plan)
    node.add_sender(UAV, down)
    out = node.poll()
    assert [(dest, decode(raw)) for dest, raw in out] == [
        (UAV, HostnameFrame("ground")), (UAV, SpecFrame.for_layout(code, "plan", plan))]
    assert node.next_due() is not None
    # The UAV acks our plan code: that goes to the sender.
    result = node.receive(UAV, AckFrame(code).encode())
    assert result.outcome is Outcome.CONTROL and down.acked(code)
    # The UAV's own hostname and spec go to the receiver, on the same code number.
    assert node.receive(UAV, b"2,uav1").outcome is Outcome.HOSTNAME
    pth = compile_layout(typestore, "environ_msgs/msg/Pth", 256)
    result = node.receive(UAV, SpecFrame.for_layout(code, "pth", pth).encode())
    assert result.outcome is Outcome.REGISTERED and result.replies == (b"0,\x04",)
    assert receiver.registrations(UAV)[code].topic == "pth"
    # '3' from the UAV (it restarted): our downlink sender re-registers.
    clock.advance(1.0)
    result = node.receive(UAV, b"3")
    assert decode(result.replies[0]) == HostnameFrame("ground")
    assert not down.acked(code)
    # An answer from an address we send nothing to is dropped quietly.
    assert node.receive(UAV + 5, b"0,\x04").replies == ()
    assert node.senders == {UAV: down} and node.sender(UAV) is down


def test_node_without_receiver(typestore: Any) -> None:
    node = LinkEndpoint()
    assert node.receive(1, b"2,uav1").outcome is Outcome.CONTROL
    assert node.receive(1, b"").outcome is Outcome.BAD
    assert node.poll() == [] and node.next_due() is None


def test_signers_must_match(typestore: Any) -> None:
    clock = ManualClock()
    signer = Signer(bytes(16))
    with pytest.raises(SessionError, match=r"^the receiver must use the endpoint's signer$"):
        LinkEndpoint(ReceiverSession(typestore, clock), signer=signer)
    node = LinkEndpoint(ReceiverSession(typestore, clock, signer=signer, address=1), signer=signer)
    with pytest.raises(SessionError, match=r"^the sender must use the endpoint's signer$"):
        node.add_sender(2, SenderSession("g", clock))
    node.add_sender(2, SenderSession("g", clock, signer=signer, address=1))
    with pytest.raises(SessionError, match="already has a sender"):
        node.add_sender(2, SenderSession("g", clock, signer=signer, address=1))


def test_receive_payload_verifies_splits_and_stamps_packed_frames(typestore: Any) -> None:
    signer = Signer(bytes(range(16)))
    clock = ManualClock(50.0)
    ground = ReceiverSession(typestore, clock, signer=signer, address=GROUND)
    node = LinkEndpoint(ground, signer=signer)
    uav = SenderSession("uav1", clock, signer=signer, address=UAV)
    code = uav.add_sensor("pth", compile_layout(typestore, "environ_msgs/msg/Pth", 256, 8))
    for raw in uav.poll():
        for reply in node.receive(UAV, raw).replies:
            uav.receive(GROUND, reply)
    body = bytes(uav.layout(code).size)
    frames = b"".join(uav.data_frame(code, 10.0 + i, body) or b"" for i in range(2))
    results = node.receive_payload(UAV, uav.seal(frames), rx_time=12.5)
    assert [r.outcome for r in results] == [Outcome.SAMPLE] * 2
    assert [r.sample.rx_time for r in results if r.sample] == [12.5, 12.5]
    [forged] = node.receive_payload(UAV + 1, uav.seal(frames))  # tags bind the source
    assert forged.outcome is Outcome.BAD


def test_receive_payload_routes_answers_to_the_sender(typestore: Any) -> None:
    clock = ManualClock()
    node = LinkEndpoint(ReceiverSession(typestore, clock))
    down = SenderSession("ground", clock)
    code = down.add_sensor("plan", compile_layout(typestore, "uavmesh_msgs/msg/RollPlan", 256))
    node.add_sender(UAV, down)
    node.poll()
    [result] = node.receive_payload(UAV, AckFrame(code).encode(), rx_time=3.0)
    assert result.outcome is Outcome.CONTROL and result.frame == AckFrame(code)
    assert down.acked(code)


def test_receive_payload_without_receiver_drops_data(typestore: Any) -> None:
    node = LinkEndpoint()
    [result] = node.receive_payload(1, DataFrame(4, 0, 1.0, bytes(20)).encode())
    assert result.outcome is Outcome.CONTROL and result.frame == DataFrame(4, 0, 1.0, bytes(20))


def test_handle_answers_with_the_frame_it_was_given(typestore: Any) -> None:
    clock = ManualClock(5.0)
    receiver = ReceiverSession(typestore, clock)
    node = LinkEndpoint(receiver)
    node.add_sender(UAV, SenderSession("ground", clock))
    assert node.receive(UAV + 1, b"0,\x04").frame == AckFrame(4)  # no sender for it
    assert node.receive(UAV, b"0,\x04").frame == AckFrame(4)
    assert LinkEndpoint().receive(1, b"").frame == decode(b"")
    node.receive(UAV, b"2,uav1")
    pth = compile_layout(typestore, "environ_msgs/msg/Pth", 256)
    node.receive(UAV, SpecFrame.for_layout(4, "pth", pth).encode())
    result = node.receive(UAV, DataFrame(4, 0, 1.0, bytes(pth.size)).encode(), rx_time=2.5)
    assert result.sample is not None and result.sample.rx_time == 2.5
