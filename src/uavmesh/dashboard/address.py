"""``[HOST:]PORT`` listen addresses, and the rule that only loopback may go without a token."""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass

from uavmesh.dashboard.errors import ListenAddressError

LOOPBACK_HOST = "127.0.0.1"


@dataclass(frozen=True)
class ListenAddress:
    """Where a live view listens (port 0: any free port)."""

    host: str
    port: int

    @property
    def loopback(self) -> bool:
        return is_loopback(self.host)

    def __str__(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{host}:{self.port}"


def is_loopback(host: str) -> bool:
    """``localhost`` or an address in 127.0.0.0/8 or ::1 (a name other than localhost is
    not trusted to resolve to loopback)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def parse_listen(text: str, *, option: str = "--dashboard") -> ListenAddress:
    """``8080``, ``:8080``, ``0.0.0.0:8080`` or ``[::1]:8080`` -> a :class:`ListenAddress`
    (host defaults to loopback)."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host = ""
    host = host.strip("[]") or LOOPBACK_HOST
    try:
        port = int(port_text)
    except ValueError:
        raise ListenAddressError(f"{option}: not [HOST:]PORT: {text!r}") from None
    if not 0 <= port <= 65535:
        raise ListenAddressError(f"{option}: port out of range: {port}")
    return ListenAddress(host, port)


def check_token(address: ListenAddress, token: str | None, *, option: str = "--dashboard") -> None:
    """Refuse a non-loopback address without a token."""
    if not address.loopback and not token:
        raise ListenAddressError(
            f"{option} {address}: listening beyond loopback needs a token"
            " (--dashboard-token-file FILE or UAVMESH_DASHBOARD_TOKEN)"
        )
