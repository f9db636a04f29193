"""The page in a real browser (Playwright driving Debian's chromium, headless)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uavmesh.dashboard import Dashboard, MapGrid
from uavmesh.ground.store import Store

from .conftest import T0, Samples

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking"]


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    if not CHROMIUM.is_file():
        pytest.skip(f"no chromium at {CHROMIUM} (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), headless=True,
                                             args=CHROMIUM_ARGS)
        yield browser
        browser.close()


@pytest.fixture
def page(browser: Any) -> Iterator[tuple[Any, list[str]]]:
    """A page and the console errors and page errors it logs."""
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    yield page, errors
    page.close()


def packets_of(page: Any, uav: str) -> int:
    value = page.evaluate(
        "uav => { const r = document.querySelector(`#fleet tr[data-uav='${uav}']`);"
        " return r ? Number(r.dataset.packets) : -1; }", uav)
    return int(value)


def test_a_sample_stored_after_the_page_opened_shows_within_a_second(
        dashboard: Dashboard, store: Store, samples: Samples, page: tuple[Any, list[str]]
) -> None:
    browser_page, errors = page
    dashboard.state.set_map(MapGrid(40, 40, to_cells=lambda lat, lon: (lon, lat)))
    dashboard.state.set_belief(np.linspace(0, 1, 1600).reshape(40, 40))
    store.write([samples.fix("uav1", T0, 20.0, 10.0), samples.pth_sample("uav1", T0)])
    browser_page.goto(dashboard.url)
    browser_page.wait_for_function("window.uavmesh && window.uavmesh.updates > 0", timeout=10_000)
    assert packets_of(browser_page, "uav1") == 2

    stored = time.monotonic()
    store.write([samples.fix("uav1", T0 + 1, 21.0, 11.0)])
    browser_page.wait_for_function(
        "document.querySelector(\"#fleet tr[data-uav='uav1']\").dataset.packets === '3'",
        timeout=1_000)
    assert time.monotonic() - stored < 1.0
    store.write([samples.fix("uav2", T0 + 1, 5.0, 5.0)])
    browser_page.wait_for_function("window.uavmesh.aircraftDrawn === 2", timeout=2_000)
    # the aircraft's pixels: its colour (the first palette entry) at its place on the map
    pixel = browser_page.evaluate(
        "() => { const c = document.getElementById('map'); const s = c.width / 40;"
        " return Array.from(c.getContext('2d').getImageData(11 * s, c.height - 21 * s, 1, 1)"
        ".data); }")
    assert pixel[:3] == [255, 107, 107]
    assert errors == []


def test_with_a_token_the_page_opens_once_by_query_then_by_cookie(
        store: Store, samples: Samples, page: tuple[Any, list[str]]) -> None:
    from uavmesh.dashboard import ListenAddress

    browser_page, errors = page
    with Dashboard(ListenAddress("127.0.0.1", 0), store=store, token="tok") as board, \
            store.feed.subscribe(board.state.on_row):
        assert browser_page.goto(board.url).status == 401
        assert browser_page.goto(board.url + "?token=tok").status == 200
        browser_page.wait_for_function("window.uavmesh.updates > 0", timeout=10_000)
        store.write([samples.pth_sample("uav1", T0)])  # over the WebSocket, by cookie
        browser_page.wait_for_function(
            "document.querySelector(\"#fleet tr[data-uav='uav1']\") !== null", timeout=2_000)
    assert [e for e in errors if "401" not in e] == []
