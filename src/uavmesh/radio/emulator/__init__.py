"""A mesh of virtual XBee DigiMesh modules on pseudo-terminals that digi-xbee can drive.

See :mod:`uavmesh.radio.emulator.mesh` for the emulator (and how its modules divide the
work), :mod:`uavmesh.radio.emulator.model` for the link model and its calibration, and
:mod:`uavmesh.radio.emulator.port` for ``emulator://`` transport URLs.
"""

from uavmesh.radio.emulator.config import EmulatorConfig, NodeInfo
from uavmesh.radio.emulator.counters import (
    FlowCounters,
    LinkCounters,
    MeshCounters,
    NodeCounters,
)
from uavmesh.radio.emulator.mesh import MeshEmulator
from uavmesh.radio.emulator.model import LinkModel, Position

__all__ = [
    "EmulatorConfig",
    "FlowCounters",
    "LinkCounters",
    "LinkModel",
    "MeshCounters",
    "MeshEmulator",
    "NodeCounters",
    "NodeInfo",
    "Position",
]
