"""Errors of the simulation layer."""

from __future__ import annotations

from uavmesh.uav.errors import UavError

__all__ = ["SimError"]


class SimError(UavError):
    """A simulated sensor or flight cannot run (e.g. a ``sim.*`` sensor without a simulation).

    A :class:`~uavmesh.uav.errors.UavError`: it surfaces through the node like any sensor's.
    """
