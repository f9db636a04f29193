"""A real XBee DigiMesh module through :class:`~uavmesh.radio.XBeeTransport` (``--xbee-port``)."""

from __future__ import annotations

import pytest

from uavmesh.radio import BROADCAST, DeliveryStatus, open_transport

pytestmark = pytest.mark.hardware


def test_real_module_reports_itself_and_broadcasts(xbee_url: str) -> None:
    with open_transport(xbee_url) as radio:
        assert radio.wait_connected(timeout=10.0), f"{xbee_url}: the module did not answer"
        assert int(radio.address) not in (0, BROADCAST)  # SH + SL read from the module
        assert 11 <= radio.max_payload <= 1500  # NP: room for a data frame's header at least
        # A broadcast needs no peer: the module accepts it and reports the outcome.
        assert radio.broadcast(b"3") is DeliveryStatus.SUCCESS
