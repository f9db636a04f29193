"""A mesh of virtual XBee DigiMesh modules on pseudo-terminals that digi-xbee can drive.

See :mod:`uavmesh.radio.emulator.mesh` for the emulator and
:mod:`uavmesh.radio.emulator.model` for the link model and its calibration.
"""

from uavmesh.radio.emulator.mesh import (
    EmulatorConfig,
    FlowCounters,
    LinkCounters,
    MeshCounters,
    MeshEmulator,
    NodeCounters,
    NodeInfo,
)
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
