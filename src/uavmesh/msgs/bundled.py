"""Names of the bundled custom message types that code refers to (``definitions/``)."""

from __future__ import annotations

__all__ = ["ROLL_PLAN_TYPE"]

ROLL_PLAN_TYPE = "uavmesh_msgs/msg/RollPlan"
"""The uplinked plan of one aircraft: rolls held ``dt`` seconds from ``header.stamp``."""
