"""The :class:`Transport` protocol every radio implementation follows.

Semantics shared by all implementations:

* ``send(dest, payload)`` blocks until the radio reports the outcome and **returns** it as a
  :class:`DeliveryStatus` — ``SUCCESS`` or a failure the radio reported (``NETWORK_ACK_FAILURE``,
  ``ROUTE_NOT_FOUND``, ``MAC_ACK_FAILURE``, ...). A lossy mesh fails routinely, so these are
  values, not exceptions.
* It **raises** a :class:`~uavmesh.radio.errors.DeliveryError` (with ``.status``) when the
  transmission could not be attempted or its outcome is unknown: the payload is longer than
  ``max_payload`` (``PayloadTooLargeError``, raised before anything is sent), no status came
  back in time (``RadioTimeoutError``), the radio is disconnected (``RadioUnavailableError``,
  raised at once — callers are never blocked by a reconnect), or the transport is closed
  (``TransportClosedError``).
* ``send_async`` returns a :class:`concurrent.futures.Future` that resolves the same way
  (value or exception); payload-size and closed errors are raised immediately.
* Receive callbacks are called as ``callback(source, payload, rx_time)`` — ``source`` an
  :class:`~uavmesh.radio.address.Address`, ``payload`` ``bytes``, ``rx_time`` a float from the
  transport's :class:`~uavmesh.clock.Clock` (a :class:`~uavmesh.clock.SystemClock`
  unless another was injected) — on a thread owned by the
  transport that never waits for the send path, so a callback may itself call ``send``.
  Exceptions raised by callbacks are logged and swallowed.
"""

from __future__ import annotations

import enum
import logging
import threading
from collections.abc import Callable
from concurrent.futures import Future
from types import TracebackType
from typing import Protocol, Self, runtime_checkable

from uavmesh.radio.address import Address

__all__ = [
    "DeliveryStatus",
    "ReceiveCallback",
    "Transport",
    "TransportBase",
]

_log = logging.getLogger(__name__)

ReceiveCallback = Callable[[Address, bytes, float], None]


class DeliveryStatus(enum.IntEnum):
    """Outcome of a transmission.

    Values up to 0xFF are the XBee Transmit Status (0x8B) delivery-status codes; values above
    0xFF are local conditions of the transport that no radio reports.
    """

    SUCCESS = 0x00
    MAC_ACK_FAILURE = 0x01
    CCA_FAILURE = 0x02
    PURGED = 0x03
    INVALID_DESTINATION_ENDPOINT = 0x15
    NETWORK_ACK_FAILURE = 0x21
    NOT_JOINED = 0x22
    SELF_ADDRESSED = 0x23
    ADDRESS_NOT_FOUND = 0x24
    ROUTE_NOT_FOUND = 0x25
    BROADCAST_RELAY_FAILED = 0x26
    SOFTWARE_ERROR = 0x31
    RESOURCE_ERROR = 0x32
    PAYLOAD_TOO_LARGE = 0x74
    # Local conditions (not radio codes).
    TIMEOUT = 0x100
    NOT_CONNECTED = 0x101
    CLOSED = 0x102

    @classmethod
    def _missing_(cls, value: object) -> DeliveryStatus | None:
        # Any other radio code becomes a pseudo-member named after it, so nothing is lost.
        if isinstance(value, int) and 0 <= value <= 0xFF:
            member = int.__new__(cls, value)
            member._name_ = f"CODE_0x{value:02X}"
            member._value_ = value
            return member
        return None

    @property
    def ok(self) -> bool:
        return self is DeliveryStatus.SUCCESS

    @property
    def is_radio_status(self) -> bool:
        """True for codes a radio reports, False for local conditions."""
        return self.value <= 0xFF


@runtime_checkable
class Transport(Protocol):
    """A radio that moves opaque payloads between 64-bit addresses."""

    @property
    def address(self) -> Address:
        """This radio's 64-bit address."""
        ...

    @property
    def max_payload(self) -> int:
        """Largest payload in bytes one transmission may carry (XBee ``NP``)."""
        ...

    def send(self, dest: int, payload: bytes, *, timeout: float | None = None) -> DeliveryStatus:
        """Unicast ``payload`` to ``dest`` and wait for the radio's delivery status."""
        ...

    def send_async(self, dest: int, payload: bytes) -> Future[DeliveryStatus]:
        """Unicast without waiting; the future resolves like :meth:`send`."""
        ...

    def broadcast(self, payload: bytes, *, timeout: float | None = None) -> DeliveryStatus:
        """Send ``payload`` to every node in range (flooded over the mesh)."""
        ...

    def add_receive_callback(self, callback: ReceiveCallback) -> None:
        """Call ``callback(source, payload, rx_time)`` for every payload received."""
        ...

    def remove_receive_callback(self, callback: ReceiveCallback) -> None:
        """Stop calling ``callback``; unknown callbacks are ignored."""
        ...

    def close(self) -> None:
        """Release the radio. Idempotent."""
        ...


class TransportBase:
    """Shared plumbing: callback registry, dispatch with error isolation, context manager."""

    def __init__(self) -> None:
        self._callbacks: list[ReceiveCallback] = []
        self._callbacks_lock = threading.Lock()

    def add_receive_callback(self, callback: ReceiveCallback) -> None:
        with self._callbacks_lock:
            self._callbacks = [*self._callbacks, callback]

    def remove_receive_callback(self, callback: ReceiveCallback) -> None:
        with self._callbacks_lock:
            self._callbacks = [cb for cb in self._callbacks if cb != callback]

    def _dispatch(self, source: Address, payload: bytes, rx_time: float) -> None:
        for callback in self._callbacks:  # copy-on-write list: safe without the lock
            try:
                callback(source, payload, rx_time)
            except Exception:
                _log.exception("receive callback %r failed", callback)

    def close(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
