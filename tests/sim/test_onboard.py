"""The simulator a node is given for ``[sim]``: sensor kinds, flight, the node's stats."""

from __future__ import annotations

from pathlib import Path

import pytest
from rosbags.typesys.store import Typestore

from tests.uav.helpers import node_config
from uavmesh.clock import ManualClock
from uavmesh.sim import SIM_SENSOR_KINDS, SIM_STEP_S, SIMULATOR, SimFlight, SimGas, Simulation
from uavmesh.uav import UavConfigError, UavNode, parse_config, resolve_sensors

T0 = 1_700_000_000.0


def test_sim_kinds_resolve_only_through_the_simulator(tmp_path: Path) -> None:
    config = parse_config(node_config(tmp_path, sensor=[{"kind": "sim.gas"}]))
    [spec] = resolve_sensors(config, SIMULATOR.sensor_kinds)
    assert spec.cls is SimGas and spec.name == "gas" and spec.is_sim
    assert set(SIM_SENSOR_KINDS) == {"sim.gps", "sim.pth", "sim.wind", "sim.gas"}
    with pytest.raises(UavConfigError, match="needs a simulator"):
        resolve_sensors(config)


def test_a_simulated_node_needs_a_simulator(tmp_path: Path, typestore: Typestore) -> None:
    config = parse_config(node_config(tmp_path, sim={"seed": 2}))
    with pytest.raises(UavConfigError, match="simulator"):
        UavNode(config, typestore=typestore, clock=ManualClock(T0))


def test_the_simulator_flies_the_node_on_its_clock(tmp_path: Path, typestore: Typestore) -> None:
    clock = ManualClock(T0)
    config = parse_config(node_config(tmp_path, sim={"seed": 2, "start": [30.0, 20.0, 0.0]}))
    node = UavNode(config, typestore=typestore, clock=clock, simulator=SIMULATOR)
    assert isinstance(node.sim, Simulation) and isinstance(node.sim.flight, SimFlight)
    assert node.sim.flight.dt == SIM_STEP_S
    node.start(threaded=False)
    try:
        node.spin_until(T0 + 2.0)
    finally:
        node.stop()
    # the node's timer flew it (nothing read the state before): up to the last step by 2 s
    assert node.sim.flight.trajectory[-1].time >= T0 + 2.0 - SIM_STEP_S - 1e-6
    stats = node.stats()["sim"]
    assert stats["cell"] == list(node.sim.flight.state.cell) and stats["x"] != 30.0


def test_a_guard_preset_gives_the_flight_the_geofenced_loiter_and_the_plan_guard(
    tmp_path: Path, typestore: Typestore
) -> None:
    sim = {"seed": 2, "guard_preset": "uavmesh", "stale_plan_s": 6.0}
    node = UavNode(parse_config(node_config(tmp_path, sim=sim)), typestore=typestore,
                   clock=ManualClock(T0), simulator=SIMULATOR)
    flight = node.sim.flight  # type: ignore[union-attr]
    assert flight.fallback is not None and flight.guard is not None
    assert flight.guard.stale_after_s == 6.0
    plain = UavNode(parse_config(node_config(tmp_path, "plane2", sim={"seed": 2})),
                    typestore=typestore, clock=ManualClock(T0), simulator=SIMULATOR)
    assert plain.sim.flight.fallback is None and plain.sim.flight.guard is None  # type: ignore[union-attr]


def test_the_record_is_the_flight_flown(tmp_path: Path, typestore: Typestore) -> None:
    clock = ManualClock(T0)
    sim = {"seed": 2, "guard_preset": "uavmesh", "stale_plan_s": 6.0}
    node = UavNode(parse_config(node_config(tmp_path, sim=sim)), typestore=typestore,
                   clock=clock, simulator=SIMULATOR)
    node.start(threaded=False)
    try:
        node.spin_until(T0 + 2.0)
    finally:
        node.stop()
    record = node.sim.record()  # type: ignore[union-attr]
    flown = node.sim.flight.trajectory  # type: ignore[union-attr]
    assert record["trajectory"][-1] == [flown[-1].time, flown[-1].x, flown[-1].y,
                                         flown[-1].psi, flown[-1].roll]
    assert len(record["trajectory"]) == len(flown) > 5
    assert record["left_map_at"] is None and record["guard"]["checked"] == 0
