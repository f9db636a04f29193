"""Simulated sensors, and N simulated nodes in lock-step on one clock and one atmosphere."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys.store import Typestore

from tests.uav.helpers import node_config
from uavmesh.clock import ManualClock
from uavmesh.sim import SIMULATOR, SimFlight, SimWind, build_simulation, default_atmosphere
from uavmesh.uav import UavNode, parse_config, step_nodes, unix_to_gps
from uavmesh.uav.bus import BusMessage
from uavmesh.uav.config import SimConfig
from uavmesh.uav.testing import SensorHarness
from uavmesh.world import Atmosphere, WindField

T0 = 1_700_000_000.0


def make_fleet(tmp_path: Path, typestore: Typestore, n: int, clock: ManualClock) -> list[UavNode]:
    """N nodes sharing one simulated clock and one atmosphere (as the mission runs them)."""
    atmosphere = default_atmosphere(SimConfig(seed=11))
    sensors = [
        {"kind": "sim.gps", "rate_hz": 1.0},
        {"kind": "sim.wind", "rate_hz": 1.0},
        {"kind": "sim.gas", "rate_hz": 1.0},
        {"kind": "sim.pth", "rate_hz": 1.0},
    ]
    nodes = []
    for k in range(n):
        doc = node_config(
            tmp_path,
            f"plane{k + 1}",
            sim={"seed": k + 1, "start": [20.0 + 20 * k, 25.0, 0.0]},
            sensor=sensors,
        )
        config = parse_config(doc)
        node = UavNode(config, typestore=typestore, clock=clock, atmosphere=atmosphere,
                       simulator=SIMULATOR)
        nodes.append(node)
    return nodes


def test_a_fleet_in_lock_step_on_one_clock(tmp_path: Path, typestore: Typestore) -> None:
    clock = ManualClock(T0)
    nodes = make_fleet(tmp_path, typestore, 2, clock)
    received: dict[str, list[BusMessage]] = {n.hostname: [] for n in nodes}
    for node in nodes:
        node.bus.subscribe("wind", received[node.hostname].append)
        node.start(threaded=False)
    try:
        step_nodes(clock, nodes, T0 + 30.0)
    finally:
        for node in nodes:
            node.stop()
    assert clock.now() == T0 + 30.0
    for node in nodes:
        winds = received[node.hostname]
        assert len(winds) == 30
        assert node.gps.accepted == 30  # one PPS reference per simulated second
        assert node.gps.to_gps(T0 + 12.3) == pytest.approx(unix_to_gps(T0 + 12.3), abs=1e-6)
        # the wind probe reads the shared atmosphere at the aircraft, plus its noise
        state = node.sim.flight.state
        truth = node.sim.atmosphere.wind.sample(state.x, state.y, 30.0)
        last = winds[-1].msg
        assert abs(last.u - truth[0]) < 0.1 and abs(last.v - truth[1]) < 0.1
    a, b = (n.sim.flight.state for n in nodes)
    assert a.x != b.x  # each aircraft flies its own loiter
    assert nodes[0].sim.atmosphere is nodes[1].sim.atmosphere


def test_lock_step_is_deterministic(tmp_path: Path, typestore: Typestore) -> None:
    runs = []
    for attempt in range(2):
        clock = ManualClock(T0)
        nodes = make_fleet(tmp_path / str(attempt), typestore, 2, clock)
        gas: list[float] = []

        def on_gas(message: BusMessage, out: list[float] = gas) -> None:
            out.append(float(message.msg.ppm))

        nodes[1].bus.subscribe("gas", on_gas)
        for node in nodes:
            node.start(threaded=False)
        step_nodes(clock, nodes, T0 + 20.0)
        for node in nodes:
            node.stop()
        runs.append((gas, [n.sim.flight.state for n in nodes]))
    assert runs[0] == runs[1]


def test_sim_sensor_without_a_simulation_fails_and_is_retried(typestore: Typestore) -> None:
    harness = SensorHarness(SimWind, typestore=typestore, kind="sim.wind")
    harness.advance(5.0)
    assert harness.runner.failures >= 2
    assert "needs a simulation" in str(harness.runner.last_error)


def test_wind_sensor_reads_a_given_atmosphere(typestore: Typestore) -> None:
    clock = ManualClock(T0)
    grid = np.zeros((2, 100, 50))
    grid[0] += 0.25
    grid[1] -= 0.125
    atmosphere = Atmosphere(WindField.from_grid(grid))
    flight = SimFlight(clock, (30.0, 30.0, 1.0))
    sim = build_simulation(SimConfig(), flight, atmosphere=atmosphere, t0=T0)
    harness = SensorHarness(SimWind, typestore=typestore, clock=clock, sim=sim, kind="sim.wind",
                            noise=0.0)
    harness.advance(3.0)
    winds = harness.messages("wind")
    assert [(w.u, w.v, w.w) for w in winds] == [(0.25, -0.125, 0.0)] * 3
    assert winds[0].airspeed == pytest.approx(20.0)


def test_a_stalled_timer_catching_up_measures_each_flight_state_once(
    typestore: Typestore,
) -> None:
    # After a stall the executor fires the missed periods back to back, all within one flight
    # step: a second reading of that state would repeat its stamp with other noise.
    clock = ManualClock(T0)
    flight = SimFlight(clock, (30.0, 30.0, 1.0))
    sim = build_simulation(SimConfig(), flight, atmosphere=default_atmosphere(SimConfig()), t0=T0)
    harness = SensorHarness(SimWind, typestore=typestore, clock=clock, sim=sim, kind="sim.wind",
                            rate_hz=2.0)
    harness.advance(1.0)
    assert len(harness.messages("wind")) == 2
    clock.advance(2.0)  # four periods missed
    harness.executor.run_due()
    stamps = [(w.header.stamp.sec, w.header.stamp.nanosec) for w in harness.messages("wind")]
    assert len(stamps) == 3 and len(set(stamps)) == 3
    harness.advance(1.0)  # back on time: one reading per period again
    assert len(harness.messages("wind")) == 5
