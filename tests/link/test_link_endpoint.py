"""One node, both roles: demultiplexing by frame kind."""

from __future__ import annotations

from typing import Any

import pytest

from uavmesh.clock import ManualClock
from uavmesh.codec import compile_layout
from uavmesh.link import (
    AckFrame,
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
    with pytest.raises(SessionError):
        LinkEndpoint(ReceiverSession(typestore, clock), signer=signer)
    node = LinkEndpoint(ReceiverSession(typestore, clock, signer=signer, address=1), signer=signer)
    with pytest.raises(SessionError):
        node.add_sender(2, SenderSession("g", clock))
    node.add_sender(2, SenderSession("g", clock, signer=signer, address=1))
    with pytest.raises(SessionError, match="already has a sender"):
        node.add_sender(2, SenderSession("g", clock, signer=signer, address=1))
