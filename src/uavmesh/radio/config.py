"""``[radio]``: the local radio module a node or the ground station talks through.

One model shared by ``uav.toml`` (which extends it with its own keys) and ``ground.toml``;
:meth:`RadioConfig.url` turns it into a transport URL for
:func:`~uavmesh.radio.registry.open_transport`.
"""

from __future__ import annotations

from urllib.parse import quote

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["DEFAULT_BAUD", "RadioConfig"]

DEFAULT_BAUD = 9600
"""The XBee factory serial rate (``BD`` = 3)."""


class RadioConfig(BaseModel):
    """``[radio]``: ``port`` (serial device, or an emulator port such as ``mesh/plane1``) and
    ``baud``.

    ``baud`` defaults to 9600 because that is the rate of a module fresh from the factory
    (``BD`` = 3) and the default of :class:`~uavmesh.radio.XBeeTransport`: an unconfigured
    module works without the key, and a module set faster says so in its file. (The node's
    file used to default to 115200 and the ground's to 9600; every shipped and generated
    configuration sets ``baud`` explicitly, so only hand-written files that omit it see the
    difference, and those are exactly the ones talking to a factory-set module.)
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    port: str = Field(min_length=1)
    baud: int = Field(default=DEFAULT_BAUD, gt=0)

    @property
    def url(self) -> str:
        """``xbee://PORT?baud=BAUD``: the XBee module on this serial port."""
        return f"xbee://{quote(self.port, safe='/')}?baud={self.baud}"
