"""The hook through which a higher layer simulates a node's aircraft and sensors.

``uav`` is the on-board runtime and imports nothing of the simulation (``world``, ``plan``,
``sim``; docs/index.md). A node whose configuration has ``[sim]`` or ``sim.*`` sensors is
given a :class:`Simulator` instead — :data:`uavmesh.sim.SIMULATOR`, passed in by the wiring
(``uavmesh uav``, the mission's fleet) — which names the simulated sensor kinds and builds
the node's simulation.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from uavmesh.uav.node import UavNode

__all__ = ["NodeSimulation", "Simulator"]


class NodeSimulation(Protocol):
    """A node's running simulation (what its ``sim.*`` sensors read as ``context.sim``)."""

    def stats(self) -> dict[str, Any]:
        """Its state, JSON-friendly, for :meth:`UavNode.stats`."""
        ...

    def record(self) -> dict[str, Any]:
        """What it flew, JSON-friendly (a status file's final record)."""
        ...


class Simulator(Protocol):
    """What a node needs to run simulated: sensor kinds and a simulation per node."""

    @property
    def sensor_kinds(self) -> Mapping[str, str]:
        """Named sensor kinds (``sim.gps``) and the ``package.module:Class`` each stands for."""
        ...

    def build(self, node: UavNode, atmosphere: Any) -> NodeSimulation:
        """The simulation of ``node`` (its clock, bus, executor and ``[sim]``), started with
        the node's timers; ``atmosphere`` is a shared world or None for the node's own."""
        ...
