"""Errors of :mod:`uavmesh.plan`."""

from __future__ import annotations

from uavmesh.errors import UavmeshError


class PlanError(UavmeshError):
    """Base class of the planner's errors."""


class PresetError(PlanError, ValueError):
    """A preset name or preset value is invalid."""


class StateError(PlanError, ValueError):
    """A supplied world state (wind, confidence, pose) does not fit the map or the preset."""


class EpisodeOverError(PlanError, RuntimeError):
    """``step`` was called after the episode ended; call ``reset`` first."""


class PolicyError(PlanError):
    """A policy cannot be built or cannot act (unknown name, missing model, no critic...)."""


class ClusterError(PlanError):
    """Episodes cannot run on Ray (not installed, no cluster at the address, a task failed)."""
