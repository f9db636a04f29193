"""Errors of the live views (web dashboard, Foxglove bridge)."""

from __future__ import annotations

from uavmesh.errors import ConfigError, UavmeshError


class DashboardError(UavmeshError):
    """A live view cannot start or serve."""


class ListenAddressError(DashboardError, ConfigError):
    """A ``[HOST:]PORT`` is malformed, or a non-loopback address has no token."""
