"""Radio layer: the :class:`Transport` protocol and its implementations.

* :class:`XBeeTransport` — a Digi XBee DigiMesh module on a serial port (digi-xbee);
* :class:`LoopbackTransport` / :class:`LoopbackNetwork` — in-process, for unit tests;
* :mod:`uavmesh.radio.emulator` — virtual XBee modules on pseudo-terminals, so the real
  driver can be developed and tested without radios.

:func:`open_transport` opens any of them from a URL (``xbee:///dev/ttyUSB0?baud=9600``,
``emulator://DIR/NAME``, ``loopback://NETWORK``; see :mod:`uavmesh.radio.registry`), and
:class:`RadioConfig` is the ``[radio]`` section of the node's and the ground's files.

Addresses are :class:`Address` objects (64-bit ints whose ``str()`` is 16 hex digits); every
API also accepts plain ints. Payloads are opaque bytes: this layer never looks inside them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uavmesh._exports import lazy_exports
from uavmesh.radio.address import BROADCAST, DIGI_OUI_PREFIX, Address
from uavmesh.radio.errors import (
    AtCommandError,
    DeliveryError,
    EmulatorError,
    PayloadTooLargeError,
    RadioBusyError,
    RadioError,
    RadioTimeoutError,
    RadioUnavailableError,
    TransportClosedError,
    TransportUrlError,
)
from uavmesh.radio.loopback import LoopbackNetwork, LoopbackTransport
from uavmesh.radio.registry import (
    TransportFactory,
    TransportUrl,
    open_transport,
    parse_transport_url,
    register_transport,
    transport_schemes,
    unregister_transport,
)
from uavmesh.radio.transport import DeliveryStatus, ReceiveCallback, Transport, TransportBase

__all__ = [
    "BROADCAST",
    "DEFAULT_BAUD",
    "DIGI_OUI_PREFIX",
    "Address",
    "AtCommandError",
    "DeliveryError",
    "DeliveryStatus",
    "EmulatorError",
    "LoopbackNetwork",
    "LoopbackTransport",
    "PayloadTooLargeError",
    "RadioBusyError",
    "RadioConfig",
    "RadioError",
    "RadioTimeoutError",
    "RadioUnavailableError",
    "ReceiveCallback",
    "Transport",
    "TransportBase",
    "TransportClosedError",
    "TransportFactory",
    "TransportUrl",
    "TransportUrlError",
    "XBeeTransport",
    "open_transport",
    "parse_transport_url",
    "register_transport",
    "transport_schemes",
    "unregister_transport",
]

if TYPE_CHECKING:
    from uavmesh.radio.config import DEFAULT_BAUD, RadioConfig
    from uavmesh.radio.xbee import XBeeTransport

# digi-xbee loads when XBeeTransport is first used, pydantic with RadioConfig.
__getattr__, __dir__ = lazy_exports(
    globals(), {"DEFAULT_BAUD": "config", "RadioConfig": "config", "XBeeTransport": "xbee"}
)
