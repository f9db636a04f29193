"""Small outputs: TOML files, the live view, link monitor, plan-following statistics."""

from __future__ import annotations

import io
import math
import tomllib

import pytest

from uavmesh.ground.schema import Row
from uavmesh.mission.fleet import ReceivedPlan
from uavmesh.mission.monitor import LinkMonitor
from uavmesh.mission.result import plan_following
from uavmesh.mission.tomlout import dumps
from uavmesh.mission.view import FleetLine, LiveView, ViewState
from uavmesh.sim import FlightState, Plan


def test_toml_round_trips() -> None:
    doc = {
        "hostname": "uav1", "radio": {"port": "/dev/ttyUSB0", "baud": 115200},
        "sim": {"start": [1.5, 2.0, -0.25], "map_size": [100, 50], "clock_rate": 10.0},
        "gps": {"require_fix": True},
        "sensor": [{"kind": "sim.gps", "rate_hz": 2.0}, {"kind": "sim.wind", "noise": 0.02}],
    }
    text = dumps(doc, "a header\nsecond line")
    assert text.startswith("# a header\n# second line\n")
    assert tomllib.loads(text) == doc
    with pytest.raises(TypeError):
        dumps({"x": object()})


def state(t: float, mode: str = "plain") -> tuple[ViewState, io.StringIO, LiveView]:
    out = io.StringIO()
    view = LiveView(out, mode, plain_interval_s=0.0)  # type: ignore[arg-type]
    line = FleetLine("uav1", 1.2, 100, 2, 0.05, 0.2, 7, 7, 10.0, 20.0, "ok")
    return ViewState(t, 60.0, 3.0, "sac", 7, 0.1, 0.08, [line]), out, view


def test_the_plain_view_prints_progress_lines() -> None:
    s, out, view = state(30.0)
    view.show(s)
    view.show(s)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and "t   30.0/60 s ( 50%)" in lines[0] and "rows 100" in lines[0]
    view.final(s)
    assert "uav1" in out.getvalue().splitlines()[-1]


def test_the_tty_view_redraws_in_place() -> None:
    s, out, view = state(30.0, "tty")
    view.show(s, force=True)
    view.show(s, force=True)
    text = out.getvalue()
    assert "\x1b[3F" in text and text.count("uav1") == 2  # second frame moved up 3 lines


def test_the_off_view_is_silent() -> None:
    s, out, view = state(30.0, "off")
    view.show(s, force=True)
    view.final(s)
    assert out.getvalue() == ""


def test_the_monitor_counts_drops_and_delays() -> None:
    monitor = LinkMonitor(["uav1"])
    for seq in (0, 1, 2, 5, 6):
        monitor.on_row(Row("uav1", "wind", "environ_msgs/msg/Wind", 100.0 + seq,
                           100.2 + seq, 0.2, seq, {}))
    (line,) = monitor.snapshot()
    assert (line.packets, line.drops) == (5, 2)
    assert line.delay_p50 == pytest.approx(0.2) and line.last_rx == pytest.approx(106.2)
    assert line.drop_rate == pytest.approx(100 * 2 / 7)


def test_plan_following_compares_flown_rolls_with_received_plans() -> None:
    plan = Plan(10.0, 0.2, (0.1,) * 10, 0)
    states = [FlightState(9.2 + 0.2 * k, 0.0, 0.0, 0.0, 0.1 if 5 <= k < 15 else 0.5)
              for k in range(20)]
    got = plan_following(states, [ReceivedPlan(9.5, plan)], 0.2, lambda t: t, 9.0, 20.0)
    assert got.steps == 20
    assert got.covered == pytest.approx(10 / 20)
    assert got.followed == pytest.approx(1.0)
    late = plan_following(states, [ReceivedPlan(10.9, plan)], 0.2, lambda t: t, 9.0, 20.0)
    assert late.covered == pytest.approx(5 / 20) and math.isclose(late.followed, 1.0)
