"""Simulated aircraft and sensors: what ``[sim]`` in a node's configuration runs.

Above ``uav``, ``world`` and ``plan``, below ``mission`` (docs/index.md). The flight is the
planner's own aircraft (:class:`SimFlight`, flying uplinked ``RollPlan`` messages); the
sensors (:class:`SimGps`, :class:`SimPth`, :class:`SimWind`, :class:`SimGas`) read the
world's atmosphere at the aircraft. A node runs them when given :data:`SIMULATOR`::

    node = UavNode(load_config(path, SIMULATOR.sensor_kinds), simulator=SIMULATOR)
"""

from uavmesh.sim.errors import SimError
from uavmesh.sim.failsafe import SafeLoiter
from uavmesh.sim.flight import FlightState, Plan, SimFlight
from uavmesh.sim.guard import GuardCounts, PlanGuard, PlanOnSteps
from uavmesh.sim.onboard import SIM_SENSOR_KINDS, SIM_STEP_S, SIMULATOR, NodeSimulator
from uavmesh.sim.sensors import (
    SimGas,
    SimGps,
    SimPth,
    Simulation,
    SimWind,
    build_simulation,
    default_atmosphere,
)

__all__ = [
    "SIMULATOR",
    "SIM_SENSOR_KINDS",
    "SIM_STEP_S",
    "FlightState",
    "GuardCounts",
    "NodeSimulator",
    "Plan",
    "PlanGuard",
    "PlanOnSteps",
    "SafeLoiter",
    "SimError",
    "SimFlight",
    "SimGas",
    "SimGps",
    "SimPth",
    "SimWind",
    "Simulation",
    "build_simulation",
    "default_atmosphere",
]
