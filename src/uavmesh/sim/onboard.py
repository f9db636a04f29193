"""The simulator a node runs for ``[sim]``: its flight, its ``sim.*`` sensor kinds.

:data:`SIMULATOR` is what the wiring passes to :class:`uavmesh.uav.UavNode` (``uavmesh uav``,
the mission's fleet); the on-board runtime itself imports no simulation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from uavmesh.sim.flight import SimFlight
from uavmesh.sim.sensors import Simulation, build_simulation

if TYPE_CHECKING:
    from uavmesh.uav.node import UavNode

__all__ = ["SIMULATOR", "SIM_SENSOR_KINDS", "SIM_STEP_S", "NodeSimulator"]

SIM_STEP_S = 0.2
"""Seconds per step of the simulated flight (the planner's ``dt``)."""

SIM_SENSOR_KINDS: Mapping[str, str] = MappingProxyType(
    {
        "sim.gps": "uavmesh.sim.sensors:SimGps",
        "sim.pth": "uavmesh.sim.sensors:SimPth",
        "sim.wind": "uavmesh.sim.sensors:SimWind",
        "sim.gas": "uavmesh.sim.sensors:SimGas",
    }
)
"""The simulated sensors' names, accepted as ``kind`` besides ``package.module:Class``."""


class NodeSimulator:
    """Builds a node's :class:`Simulation` (a :class:`uavmesh.uav.simulation.Simulator`)."""

    @property
    def sensor_kinds(self) -> Mapping[str, str]:
        return SIM_SENSOR_KINDS

    def build(self, node: UavNode, atmosphere: Any) -> Simulation:
        """A flight from the node's ``[sim]`` on its clock, flying uplinked plans from its bus,
        advanced by a timer on its executor; ``atmosphere``: shared, or None for a seeded one."""
        cfg = node.config.sim_or_default
        flight = SimFlight(
            node.clock,
            cfg.start,
            dt=SIM_STEP_S,
            loiter_roll=math.radians(cfg.loiter_roll_deg),
            map_size=cfg.map_size,
            gps_time=node.gps.to_gps_or_nominal,
        )
        if cfg.guard_preset is not None:
            _guard(flight, cfg.guard_preset, cfg.loiter_roll_deg, cfg.stale_plan_s)
        flight.attach(node.bus)

        def fly() -> None:
            flight.advance()

        node.executor.create_timer(SIM_STEP_S, fly)
        return build_simulation(cfg, flight, atmosphere=atmosphere, t0=node.clock.now())


def _guard(flight: SimFlight, preset_name: str, loiter_roll_deg: float,
           stale_plan_s: float | None) -> None:
    from uavmesh.plan.presets import get_preset
    from uavmesh.sim.failsafe import SafeLoiter
    from uavmesh.sim.guard import PlanGuard

    loiter = SafeLoiter.for_preset(get_preset(preset_name), loiter_roll_deg)
    flight.fallback = loiter
    if stale_plan_s is not None:
        flight.guard = PlanGuard(loiter, stale_after_s=stale_plan_s)


SIMULATOR = NodeSimulator()
"""The simulator to pass as ``UavNode(..., simulator=SIMULATOR)``."""
