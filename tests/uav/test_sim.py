"""Simulated flight and sensors, and N nodes in lock-step on one simulated clock."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys.store import Typestore

from uavmesh.clock import ManualClock
from uavmesh.plan.aircraft import Aircraft
from uavmesh.uav import UavNode, parse_config, step_nodes, unix_to_gps
from uavmesh.uav.bus import BusMessage
from uavmesh.uav.config import SimConfig
from uavmesh.uav.messages import new_message, time_msg
from uavmesh.uav.simflight import Plan, SimFlight
from uavmesh.uav.simsensors import default_atmosphere
from uavmesh.world import Atmosphere, WindField
from uavmesh.world.sensors import GeoOrigin, isa_pressure_hpa, isa_temperature_c, ppm_from_g_m3

from .helpers import node_config

T0 = 1_700_000_000.0


def test_geo_origin_round_trip() -> None:
    origin = GeoOrigin(46.5, 6.5, 400.0)
    lat, lon, alt = origin.cell_to_geodetic(100.0, 50.0, 120.0)  # 1 km east, 500 m north
    assert lat > 46.5 and lon > 6.5 and alt == 520.0
    assert (lat - 46.5) * 111_132 == pytest.approx(500.0, rel=0.01)
    east, north, up = origin.to_local(lat, lon, alt)
    assert (east, north, up) == pytest.approx((1000.0, 500.0, 120.0), abs=1e-6)
    with pytest.raises(ValueError):
        GeoOrigin(95.0, 0.0)


def test_standard_atmosphere_and_ppm() -> None:
    assert isa_pressure_hpa(0.0) == pytest.approx(1013.25)
    assert isa_pressure_hpa(1000.0) == pytest.approx(898.75, abs=0.1)
    assert isa_temperature_c(1000.0) == pytest.approx(8.5)
    assert ppm_from_g_m3(16.04e-3, 16.04) == pytest.approx(24.45)


def test_loiter_matches_the_planner_aircraft() -> None:
    clock = ManualClock(T0)
    flight = SimFlight(clock, (20.0, 20.0, 0.0), loiter_roll=math.radians(20.0))
    reference = Aircraft(20.0, 20.0, 0.0)
    clock.advance(10.0)
    state = flight.state
    for _ in range(50):
        reference.step(math.radians(20.0), 0.2)
    assert (state.x, state.y, state.psi) == pytest.approx(reference.pose, abs=1e-9)
    assert flight.on_map and state.cell == (round(state.x), round(state.y))
    assert len(flight.trajectory) == 51


def test_a_roll_plan_is_flown_from_its_gps_start_time(store: Typestore) -> None:
    clock = ManualClock(T0)
    flight = SimFlight(clock, (50.0, 25.0, 0.0), loiter_roll=0.3)
    start = unix_to_gps(T0 + 1.0)
    msg = new_message(store, "uavmesh_msgs/msg/RollPlan", round_id=3, dt=0.2, roll=[-0.5] * 10)
    msg.header.stamp = time_msg(store, start)
    flight.apply_plan(msg)
    clock.advance(4.0)
    flight.advance()
    rolls = [round(s.roll, 6) for s in list(flight.trajectory)[1:]]
    assert rolls[:5] == [0.3] * 5  # loiter until the plan starts
    assert rolls[5:15] == [-0.5] * 10  # ten commands of 0.2 s
    assert rolls[15:] == [0.3] * 5  # and loiter again after it
    assert Plan.from_msg(msg).end == pytest.approx(start + 2.0)


def test_rolls_are_clipped_to_the_aircraft_limit() -> None:
    clock = ManualClock(T0)
    flight = SimFlight(clock, (50.0, 25.0, 0.0))
    flight.apply_plan(Plan(unix_to_gps(T0), 0.2, (2.0,) * 10))
    clock.advance(0.4)
    assert flight.state.roll == pytest.approx(math.radians(40.0))


def make_fleet(tmp_path: Path, store: Typestore, n: int, clock: ManualClock) -> list[UavNode]:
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
        nodes.append(UavNode(parse_config(doc), store=store, clock=clock, atmosphere=atmosphere))
    return nodes


def test_a_fleet_in_lock_step_on_one_clock(tmp_path: Path, store: Typestore) -> None:
    clock = ManualClock(T0)
    nodes = make_fleet(tmp_path, store, 2, clock)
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


def test_lock_step_is_deterministic(tmp_path: Path, store: Typestore) -> None:
    runs = []
    for attempt in range(2):
        clock = ManualClock(T0)
        nodes = make_fleet(tmp_path / str(attempt), store, 2, clock)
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


def test_sim_sensor_without_a_simulation_fails_and_is_retried(store: Typestore) -> None:
    from uavmesh.uav.simsensors import SimWind
    from uavmesh.uav.testing import SensorHarness

    harness = SensorHarness(SimWind, store=store, kind="sim.wind")
    harness.advance(5.0)
    assert harness.runner.failures >= 2
    assert "needs a simulation" in str(harness.runner.last_error)


def test_wind_sensor_reads_a_given_atmosphere(store: Typestore) -> None:
    from uavmesh.uav.simsensors import SimWind, build_simulation
    from uavmesh.uav.testing import SensorHarness

    clock = ManualClock(T0)
    grid = np.zeros((2, 100, 50))
    grid[0] += 0.25
    grid[1] -= 0.125
    atmosphere = Atmosphere(WindField.from_grid(grid))
    flight = SimFlight(clock, (30.0, 30.0, 1.0))
    sim = build_simulation(SimConfig(), flight, atmosphere=atmosphere, t0=T0)
    harness = SensorHarness(SimWind, store=store, clock=clock, sim=sim, kind="sim.wind", noise=0.0)
    harness.advance(3.0)
    winds = harness.messages("wind")
    assert [(w.u, w.v, w.w) for w in winds] == [(0.25, -0.125, 0.0)] * 3
    assert winds[0].airspeed == pytest.approx(20.0)
