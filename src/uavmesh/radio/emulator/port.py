"""``emulator://DIR/NAME``: the pseudo-terminal of mesh emulator node NAME as a transport.

``DIR`` is the emulator's ``link_dir`` (``uavmesh mesh --dir``), ``DIR/NAME`` the symlink to
the node's pty (``NodeInfo.url`` is this URL); the real XBee driver
(:class:`~uavmesh.radio.XBeeTransport`) opens it, so the code path is a real module's. A pty
ignores the serial rate; ``baud`` is accepted for symmetry with ``xbee://`` and defaults to
115200, the rate the emulator's tests use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from uavmesh.radio.registry import TransportUrl
    from uavmesh.radio.xbee import XBeeTransport

__all__ = ["EMULATOR_BAUD", "open_emulator_url"]

EMULATOR_BAUD = 115200


def open_emulator_url(url: TransportUrl, **options: Any) -> XBeeTransport:
    """Open the emulated module at ``DIR/NAME`` with the XBee driver."""
    from uavmesh.radio.xbee import XBeeTransport

    url.check_params({"baud"})
    directory, sep, name = url.target.rpartition("/")
    if not sep or not directory or not name:
        raise url.error("expected emulator://DIR/NAME (the emulator's link directory and node)")
    return XBeeTransport(url.target, url.int_param("baud", EMULATOR_BAUD), **options)
