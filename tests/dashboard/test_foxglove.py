"""Foxglove live: a WebSocket client sees the channels advertised and receives messages."""

from __future__ import annotations

import asyncio
import json
import struct
import time
from typing import Any

import numpy as np
import pytest
import websockets

from uavmesh.dashboard import FoxgloveBridge, ListenAddressError, parse_listen
from uavmesh.ground.schema import Row

from .conftest import T0, Samples

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01


async def _session(port: int, publish: Any) -> tuple[dict[str, Any], dict[int, list[bytes]]]:
    """Subscribe to every advertised channel; return the channels by topic and the payloads
    received per channel id."""
    channels: dict[str, Any] = {}
    received: dict[int, list[bytes]] = {}
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL],
                                  open_timeout=10) as ws:
        publish()  # creates the channels and logs a first message each
        deadline = time.monotonic() + 5.0
        next_id = 1
        while time.monotonic() < deadline and len(received) < 4:
            try:
                message = await asyncio.wait_for(ws.recv(), 0.5)
            except TimeoutError:
                publish()  # again, now that we are subscribed
                continue
            if isinstance(message, str):
                op = json.loads(message)
                if op.get("op") == "advertise":
                    subs = []
                    for channel in op["channels"]:
                        channels[channel["topic"]] = channel
                        subs.append({"id": next_id, "channelId": channel["id"]})
                        next_id += 1
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            elif message[0] == MESSAGE_DATA:
                sub_id = struct.unpack_from("<I", message, 1)[0]
                received.setdefault(sub_id, []).append(bytes(message[13:]))
    return channels, received


def test_a_client_receives_channels_and_messages(samples: Samples) -> None:
    bridge = FoxgloveBridge(parse_listen("127.0.0.1:0", option="--foxglove"))
    try:
        def publish() -> None:
            bridge.on_row(Row.from_sample(samples.pth_sample("uav1", T0, pressure=1001.5)))
            bridge.set_plan("uav1", 7, [(1.0, 2.0), (3.0, 4.0)])
            bridge.set_progress({"information_gain": 0.25})
            bridge.set_belief(np.full((8, 8), 0.5))

        channels, received = asyncio.run(_session(bridge.port, publish))
    finally:
        bridge.close()
    assert {"/uav1/pth", "/plans", "/progress", "/belief"} <= set(channels)
    assert channels["/belief"]["schemaName"] == "foxglove.CompressedImage"
    payloads = [p for ps in received.values() for p in ps]
    rows = [json.loads(p) for p in payloads if p.startswith(b"{") and b"pressure" in p]
    assert rows and rows[0]["pressure"] == 1001.5 and rows[0]["t"] == T0
    plans = [json.loads(p) for p in payloads if p.startswith(b"{") and b"round" in p]
    assert plans and plans[0]["round"] == 7 and plans[0]["path"][1] == {"x": 3.0, "y": 4.0}
    assert any(b"PNG" in p for p in payloads)  # the belief's image


def test_foxglove_listens_on_loopback_only() -> None:
    with pytest.raises(ListenAddressError, match="loopback"):
        FoxgloveBridge(parse_listen("0.0.0.0:0", option="--foxglove"))
