"""64-bit radio addresses.

An :class:`Address` *is* an ``int`` (so it compares, hashes and packs like one) whose
``str()`` is the 16-digit upper-case hex form XBee tools print, e.g. ``0013A20040A1B2C3``.
Every API of the radio layer accepts a plain ``int`` wherever it takes an address and hands
out :class:`Address` objects.
"""

from __future__ import annotations

import hashlib
import re

__all__ = ["BROADCAST", "DIGI_OUI_PREFIX", "Address"]

_HEX16 = re.compile(r"[0-9A-Fa-f]{16}")

#: Upper 32 bits of the 64-bit address of Digi XBee modules (``SH``).
DIGI_OUI_PREFIX = 0x0013A200


class Address(int):
    """A 64-bit radio address (an ``int`` with a 16-hex-digit string form)."""

    __slots__ = ()

    def __new__(cls, value: int | str | bytes | bytearray) -> Address:
        if isinstance(value, str):
            text = value.strip()
            if text[:2].lower() == "0x":
                text = text[2:]
            if not _HEX16.fullmatch(text):
                raise ValueError(f"not a 64-bit address (16 hex digits): {value!r}")
            number = int(text, 16)
        elif isinstance(value, bytes | bytearray):
            if len(value) != 8:
                raise ValueError(f"a 64-bit address is 8 bytes, got {len(value)}")
            number = int.from_bytes(value, "big")
        else:
            number = int(value)
        if not 0 <= number < 1 << 64:
            raise ValueError(f"address out of the 64-bit range: {number:#x}")
        return super().__new__(cls, number)

    @classmethod
    def from_name(cls, name: str, prefix: int = DIGI_OUI_PREFIX) -> Address:
        """A stable address for ``name``: ``prefix`` (Digi's 0013A200) + 32 bits of SHA-256.

        The low half is never 0x0000FFFF or 0xFFFFFFFF (reserved patterns).
        """
        low = int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:4], "big")
        if low in (0x0000FFFF, 0xFFFFFFFF, 0):
            low ^= 0x5A5A5A5A
        return cls((prefix & 0xFFFFFFFF) << 32 | low)

    @property
    def packed(self) -> bytes:
        """The 8 big-endian bytes (the order radios and XBee frames use)."""
        return int(self).to_bytes(8, "big")

    @property
    def high(self) -> int:
        """Upper 32 bits (the XBee ``SH`` parameter)."""
        return int(self) >> 32

    @property
    def low(self) -> int:
        """Lower 32 bits (the XBee ``SL`` parameter)."""
        return int(self) & 0xFFFFFFFF

    @property
    def is_broadcast(self) -> bool:
        return int(self) == 0xFFFF

    def __str__(self) -> str:
        return f"{int(self):016X}"

    def __repr__(self) -> str:
        return f"Address('{self}')"


#: The DigiMesh broadcast address, ``000000000000FFFF``.
BROADCAST = Address(0xFFFF)
