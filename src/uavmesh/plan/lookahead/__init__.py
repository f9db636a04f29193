"""``lookahead``: a receding-horizon planner on the belief (docs/planning.md).

The belief update does not depend on measured values, so the reward of a roll sequence is
known in advance. :func:`search` runs a cross-entropy search over knot roll sequences,
scoring each batch of candidates with one vectorised rollout (:class:`BatchRollout`, exact
environment rewards) and accepting only plans that end where a max-bank loiter stays on the
map. :class:`LookaheadPolicy` flies one UAV; :class:`LookaheadPlanner` plans a fleet in turns
on the shared predicted belief. Parameters: :class:`LookaheadConfig`.
"""

from __future__ import annotations

from uavmesh.plan.lookahead.planner import LookaheadPlanner, LookaheadPolicy
from uavmesh.plan.lookahead.rollout import (
    BatchRollout,
    FootprintTable,
    Trajectories,
    fly,
    loiter_direction,
)
from uavmesh.plan.lookahead.search import LookaheadConfig, RollPlan, fallback_actions, search

__all__ = [
    "BatchRollout",
    "FootprintTable",
    "LookaheadConfig",
    "LookaheadPlanner",
    "LookaheadPolicy",
    "RollPlan",
    "Trajectories",
    "fallback_actions",
    "fly",
    "loiter_direction",
    "search",
]
