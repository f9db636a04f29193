"""Errors of :mod:`uavmesh.world`."""

from __future__ import annotations

from uavmesh.errors import UavmeshError


class WorldError(UavmeshError):
    """Base class of the simulated atmosphere's errors."""


class FieldShapeError(WorldError, ValueError):
    """A field array has the wrong shape, dtype or values for the map it is used with."""
