"""Errors of the mission layer."""

from __future__ import annotations

from uavmesh.errors import ConfigError, UavmeshError


class MissionError(UavmeshError):
    """A mission could not be set up or run."""


class MissionConfigError(MissionError, ConfigError):
    """A bad mission setting (the command exits 2)."""
