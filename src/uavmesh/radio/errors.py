"""Errors raised by the radio layer.

Every error that concerns one transmission is a :class:`DeliveryError` and carries the
:class:`~uavmesh.radio.transport.DeliveryStatus` that describes it (``exc.status``), so a
caller can treat "the radio said no" and "we could not even ask the radio" the same way::

    try:
        status = transport.send(dest, frame)
    except DeliveryError as exc:
        status = exc.status
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uavmesh.errors import UavmeshError

if TYPE_CHECKING:
    from uavmesh.radio.transport import DeliveryStatus

__all__ = [
    "AtCommandError",
    "DeliveryError",
    "EmulatorError",
    "PayloadTooLargeError",
    "RadioBusyError",
    "RadioError",
    "RadioTimeoutError",
    "RadioUnavailableError",
    "TransportClosedError",
    "TransportUrlError",
]


class RadioError(UavmeshError):
    """Base class of all radio-layer errors."""


class DeliveryError(RadioError):
    """A transmission could not be attempted or its outcome is unknown.

    ``status`` is the :class:`DeliveryStatus` that describes why.
    """

    def __init__(self, message: str, status: DeliveryStatus) -> None:
        super().__init__(message)
        self.status = status


class PayloadTooLargeError(DeliveryError):
    """The payload is longer than the radio's maximum payload (``NP``); status 0x74."""

    def __init__(self, size: int, max_payload: int) -> None:
        from uavmesh.radio.transport import DeliveryStatus

        super().__init__(
            f"payload of {size} bytes exceeds the radio's maximum payload of {max_payload} bytes",
            DeliveryStatus.PAYLOAD_TOO_LARGE,
        )
        self.size = size
        self.max_payload = max_payload


class RadioTimeoutError(DeliveryError):
    """No Transmit Status arrived in time: the frame may or may not have been delivered."""


class RadioUnavailableError(DeliveryError):
    """The radio is not connected (port missing, unplugged, reconnecting)."""


class RadioBusyError(DeliveryError):
    """Too many transmissions are waiting for their status (all 255 frame ids in use)."""


class TransportClosedError(DeliveryError):
    """The transport has been closed."""


class AtCommandError(RadioError):
    """A local AT command failed; ``at_status`` is the module's AT status code (1: error,
    2: invalid command, 3: invalid parameter) or None when no valid answer came back."""

    def __init__(self, message: str, at_status: int | None = None) -> None:
        super().__init__(message)
        self.at_status = at_status


class EmulatorError(RadioError):
    """The mesh emulator cannot do what was asked (bad configuration, no pseudo-terminals, ...)."""


class TransportUrlError(RadioError):
    """A transport URL cannot be opened: malformed, or a scheme no transport is registered for."""
