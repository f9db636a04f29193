"""The dashboard's HTTP API: the same numbers as ``uavmesh link-stats`` / ``uavmesh query``."""

from __future__ import annotations

import json
import urllib.error
import urllib.request
from typing import Any

from uavmesh.dashboard import Dashboard
from uavmesh.ground.output import json_safe
from uavmesh.ground.stats import link_stats
from uavmesh.ground.store import Store

from .conftest import T0, Samples


def get(url: str, headers: dict[str, str] | None = None) -> tuple[int, Any]:
    request = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=10) as response:
            body = response.read()
            kind = response.headers.get("content-type", "")
            return response.status, json.loads(body) if "json" in kind else body.decode()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read().decode()


def fill(store: Store, samples: Samples) -> None:
    batch = [samples.pth_sample("uav1", T0 + i, pressure=1000.0 + i) for i in range(10)]
    del batch[4]  # one drop
    batch += [samples.pth_sample("uav2", T0 + i, delay=0.2) for i in range(3)]
    batch += [samples.fix("uav1", T0 + i, 45.0 + 1e-4 * i, 7.0) for i in range(3)]
    store.write(batch)


def test_link_stats_are_the_link_stats_command_s_lines(
        dashboard: Dashboard, store: Store, samples: Samples) -> None:
    fill(store, samples)
    status, lines = get(dashboard.url + "api/link-stats")
    assert status == 200
    assert lines == [json_safe(s.as_dict()) for s in link_stats(store)]
    assert {(s["uav"], s["topic"]) for s in lines} >= {("uav1", "pth"), ("uav1", "*")}
    assert next(s for s in lines if s["topic"] == "pth" and s["uav"] == "uav1")["drops"] == 1


def test_series_is_one_field_of_the_stored_rows(
        dashboard: Dashboard, store: Store, samples: Samples) -> None:
    fill(store, samples)
    status, series = get(dashboard.url + f"api/series?uav=uav1&topic=pth&field=pressure"
                         f"&since={T0 + 5}")
    assert status == 200
    rows = store.query(uav="uav1", topic="pth", since=T0 + 5)
    assert series["t"] == [r.t for r in rows]
    assert series["values"] == [r.fields["pressure"] for r in rows] == [1005.0, 1006.0,
                                                                       1007.0, 1008.0, 1009.0]
    assert get(dashboard.url + "api/series?uav=uav1&topic=pth")[0] == 400
    assert get(dashboard.url + "api/series?uav=uav1&topic=pth&field=x&since=soon")[0] == 400


def test_fleet_counts_the_rows_of_the_live_feed(
        dashboard: Dashboard, store: Store, samples: Samples) -> None:
    fill(store, samples)
    status, fleet = get(dashboard.url + "api/fleet")
    assert status == 200
    by_uav = {line["uav"]: line for line in fleet}
    assert by_uav["uav1"]["packets"] == 12 and by_uav["uav1"]["drops"] == 1
    assert by_uav["uav2"]["packets"] == 3
    assert abs(by_uav["uav2"]["delay_p50"] - 0.2) < 1e-6
    assert by_uav["uav1"]["x"] is not None and by_uav["uav2"]["x"] is None
    assert by_uav["uav1"]["heading"] is not None


def test_streams_list_the_numeric_fields(
        dashboard: Dashboard, store: Store, samples: Samples) -> None:
    fill(store, samples)
    status, streams = get(dashboard.url + "api/streams")
    assert status == 200
    pth = next(s for s in streams if s["uav"] == "uav1" and s["topic"] == "pth")
    assert pth["fields"] == ["humidity", "pressure", "serial", "temperature"]


def test_the_page_and_its_assets_come_from_the_package(dashboard: Dashboard) -> None:
    status, page = get(dashboard.url)
    assert status == 200 and "<canvas id=\"map\"" in page
    assert "http" not in page.replace("http-equiv", "")  # nothing from elsewhere
    for asset in ("assets/app.js", "assets/style.css"):
        status, body = get(dashboard.url + asset)
        assert status == 200 and len(body) > 100
