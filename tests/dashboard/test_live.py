"""The live state and the WebSocket: new samples, fleet and belief, rate-limited per client."""

from __future__ import annotations

import asyncio
import base64
import json
import time
import zlib
from typing import Any

import numpy as np
import websockets

from uavmesh.dashboard import Dashboard, LiveState, MapGrid
from uavmesh.dashboard.image import colourise, map_png
from uavmesh.dashboard.state import Fanout
from uavmesh.ground.schema import Row
from uavmesh.ground.store import Store

from .conftest import T0, Samples


def decode_png(data: bytes) -> tuple[int, int, np.ndarray]:
    """Width, height and RGB pixels of an unfiltered 8-bit RGB PNG (what map_png writes)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    start = data.index(b"IDAT") + 4
    length = int.from_bytes(data[start - 8:start - 4], "big")
    raw = np.frombuffer(zlib.decompress(data[start:start + length]), np.uint8)
    return width, height, raw.reshape(height, 1 + 3 * width)[:, 1:].reshape(height, width, 3)


def test_the_belief_is_a_north_up_png_of_the_map() -> None:
    cells = np.zeros((4, 3))  # [x, y]: 4 wide, 3 high
    cells[3, 2] = 1.0  # the north-east corner is known
    width, height, rgb = decode_png(map_png(cells))
    assert (width, height) == (4, 3)
    assert tuple(rgb[0, 3]) == tuple(colourise(np.array([1.0]))[0])  # top right
    assert tuple(rgb[2, 0]) == tuple(colourise(np.array([0.0]))[0])
    assert len(map_png(np.random.default_rng(1).random((40, 40)))) < 6000


def test_fixes_place_the_aircraft_on_the_map_with_its_heading(samples: Samples) -> None:
    state = LiveState(now=lambda: T0 + 10)
    state.set_map(MapGrid(40, 40, to_cells=lambda lat, lon: (lon * 10, lat * 10)))
    for i in range(3):
        state.on_row(Row.from_sample(samples.fix("uav1", T0 + i, 1.0 + 0.1 * i, 2.0)))
    line = state.fleet()[0]
    assert (line["x"], line["y"]) == (20.0, 12.0)
    assert abs(line["heading"] - np.pi / 2) < 1e-9  # moving north
    assert abs(line["last_seen_s"] - (10 - 2 - 0.05)) < 1e-6 and line["status"] == "silent"
    assert state.map_view()["tracks"]["uav1"] == [[20.0, 10.0], [20.0, 11.0], [20.0, 12.0]]


class Recorder:
    def __init__(self) -> None:
        self.calls: list[tuple[str, Any]] = []

    def __getattr__(self, name: str) -> Any:
        return lambda *args, **kwargs: self.calls.append((name, args))


def test_fanout_pushes_into_every_sink() -> None:
    sinks = [Recorder(), Recorder()]
    fan = Fanout(sinks)  # type: ignore[list-item]
    fan.set_plan("uav1", 3, [(0.0, 0.0)])
    fan.set_progress({"information_gain": 0.1})
    fan.annotate("uav1", status="ok")
    assert all([name for name, _ in s.calls] == ["set_plan", "set_progress", "annotate"]
               for s in sinks)


async def _follow(url: str, seconds: float, on_open: Any) -> list[dict[str, Any]]:
    messages = []
    async with websockets.connect(url, open_timeout=10) as ws:
        messages.append(json.loads(await asyncio.wait_for(ws.recv(), 10)))
        await asyncio.to_thread(on_open)
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                messages.append(json.loads(await asyncio.wait_for(ws.recv(), left)))
            except TimeoutError:
                break
    return messages


def test_the_websocket_pushes_samples_fleet_and_belief_at_most_five_times_a_second(
        dashboard: Dashboard, store: Store, samples: Samples) -> None:
    def produce() -> None:
        dashboard.state.set_belief(np.full((10, 10), 0.5))
        for i in range(40):  # 40 commits in 2 s
            store.write([samples.pth_sample("uav1", T0 + i, pressure=1000.0 + i)])
            time.sleep(0.05)

    url = dashboard.url.replace("http", "ws") + "ws"
    messages = asyncio.run(_follow(url, 3.0, produce))
    assert messages[0]["type"] == "snapshot"
    updates = messages[1:]
    got = [s["fields"]["pressure"] for u in updates for s in u["samples"]]
    assert got == [1000.0 + i for i in range(40)]  # every sample, in order, once
    assert 3 <= len(updates) <= 16  # coalesced: 40 commits, at most ~5 updates/s
    assert updates[-1]["fleet"][0]["packets"] == 40
    beliefs = [u["belief"] for u in updates if "belief" in u]
    assert len(beliefs) == 1 and decode_png(base64.b64decode(beliefs[0]["png"]))[:2] == (10, 10)
