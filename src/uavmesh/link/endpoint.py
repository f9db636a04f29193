"""One radio node running both roles: a receiver for what peers send it, a sender per peer.

Data flows both ways over the same handshake (docs/wire-format.md): the UAV sends samples to the
ground; the ground sends plans to each UAV. Each direction has a *sender* (a
:class:`~uavmesh.link.sender.SenderSession`: hostname, specs, back-off, data) and a
*receiver* (a :class:`~uavmesh.link.receiver.ReceiverSession`: registrations, acks,
counters, samples). A node holds one receiver and one sender per peer it sends to:

- a UAV: receiver for the ground's downlink, ``add_sender(ground_address, SenderSession("uav1"))``;
- the ground: receiver for all uplinks, ``add_sender(uav_address, SenderSession("ground"))`` per
  UAV it sends plans to.

Demultiplexing is by frame kind, after one signature check: ack, unknown-sensor and
unknown-hostname frames answer a sender, so they go to the sender for the source address;
spec, hostname, data and bad frames go to the receiver. Both roles share the code space of
their own direction only, so the UAV's code 4 and the ground's code 4 never collide.
"""

from __future__ import annotations

import logging

from uavmesh.link.errors import SessionError
from uavmesh.link.frames import SENDER_FRAMES, BadFrame, Frame, decode, format_address
from uavmesh.link.receiver import Outcome, Received, ReceiverSession
from uavmesh.link.sender import SenderSession
from uavmesh.link.signing import Signer

log = logging.getLogger(__name__)


class LinkEndpoint:
    """Routes received payloads to the right role and gathers what the senders must send.

    Every session must use the endpoint's ``signer`` (or none, all of them).
    """

    def __init__(
        self, receiver: ReceiverSession | None = None, *, signer: Signer | None = None
    ) -> None:
        if receiver is not None and receiver.signer is not signer:
            raise SessionError("the receiver must use the endpoint's signer")
        self.receiver = receiver
        self.signer = signer
        self._senders: dict[int, SenderSession] = {}

    def add_sender(self, peer: int, sender: SenderSession) -> None:
        """Send to ``peer`` through ``sender``; its answers from ``peer`` are routed to it."""
        if sender.signer is not self.signer:
            raise SessionError("the sender must use the endpoint's signer")
        if peer in self._senders:
            raise SessionError(f"peer {format_address(peer)} already has a sender")
        self._senders[peer] = sender

    def sender(self, peer: int) -> SenderSession | None:
        return self._senders.get(peer)

    @property
    def senders(self) -> dict[int, SenderSession]:
        return dict(self._senders)

    def receive(self, source: int, raw: bytes, rx_time: float | None = None) -> Received:
        """Decode (and verify) one payload from ``source`` and hand it to its role.

        Send ``result.replies`` back to ``source``; store ``result.sample`` if set.
        """
        return self.handle(source, decode(raw, source=source, signer=self.signer), rx_time)

    def receive_payload(
        self, source: int, raw: bytes, rx_time: float | None = None
    ) -> list[Received]:
        """:meth:`receive` for a radio payload that may pack several data frames
        (:mod:`uavmesh.link.packing`): one :class:`Received` per frame."""
        frame = decode(raw, source=source, signer=self.signer)
        if self.receiver is None or isinstance(frame, SENDER_FRAMES):
            return [self.handle(source, frame, rx_time)]
        return self.receiver.handle_payload(source, frame, rx_time)

    def handle(
        self, source: int, frame: Frame | BadFrame, rx_time: float | None = None
    ) -> Received:
        if isinstance(frame, SENDER_FRAMES):
            sender = self._senders.get(source)
            if sender is None:
                log.debug("%s from %s, to which we send nothing", frame.kind,
                          format_address(source))
                return Received(frame, Outcome.CONTROL)
            return Received(frame, Outcome.CONTROL, replies=tuple(sender.handle(source, frame)))
        if self.receiver is None:
            log.debug("%s from %s: this node has no receiver", frame.kind, format_address(source))
            return Received(frame, Outcome.BAD if isinstance(frame, BadFrame) else Outcome.CONTROL)
        return self.receiver.handle(source, frame, rx_time)

    def poll(self) -> list[tuple[int, bytes]]:
        """``(destination, frame)`` for everything the senders have due now."""
        return [(peer, raw) for peer, sender in self._senders.items() for raw in sender.poll()]

    def next_due(self) -> float | None:
        """The earliest time :meth:`poll` will have something to send; ``None`` if never."""
        dues = [d for s in self._senders.values() if (d := s.next_due()) is not None]
        return min(dues, default=None)
