"""XBee API frame types and option bits the mesh emulator speaks (DigiMesh).

Delivery status codes are :class:`~uavmesh.radio.DeliveryStatus` values; AT frame types and
status codes live in :mod:`uavmesh.radio.emulator.module`.
"""

from __future__ import annotations

__all__ = [
    "EXPLICIT_RX",
    "EXPLICIT_TX_REQUEST",
    "METHOD_DIGIMESH",
    "METHOD_MASK",
    "METHOD_POINT_MULTIPOINT",
    "MODEM_STATUS",
    "OPT_DISABLE_ACK",
    "REMOTE_AT_REQUEST",
    "REMOTE_AT_RESPONSE",
    "RX_ACKED",
    "RX_BROADCAST",
    "RX_PACKET",
    "TX_REQUEST",
    "TX_STATUS",
]

# API frame types.
TX_REQUEST = 0x10
EXPLICIT_TX_REQUEST = 0x11
REMOTE_AT_REQUEST = 0x17
MODEM_STATUS = 0x8A
TX_STATUS = 0x8B
RX_PACKET = 0x90
EXPLICIT_RX = 0x91
REMOTE_AT_RESPONSE = 0x97

# Transmit options / receive options (DigiMesh).
OPT_DISABLE_ACK = 0x01
METHOD_MASK = 0xC0
METHOD_POINT_MULTIPOINT = 0x40
METHOD_DIGIMESH = 0xC0
RX_ACKED = 0x01
RX_BROADCAST = 0x02
