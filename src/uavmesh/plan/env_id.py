"""The id of the exploration env and its registration with Gymnasium.

Gymnasium's convention: importing the package registers its envs (``import uavmesh.plan``,
then ``gymnasium.make("uavmesh/Exploration-v0")``). Importing Gymnasium (numpy with it) costs
about a quarter second of CPU that ``uavmesh --help`` and every user of a light part of
``uavmesh.plan`` would pay for nothing, so :func:`register_env` registers when Gymnasium
loads, or at once if it already has: either way before anyone can ask Gymnasium for the env.
"""

from __future__ import annotations

from uavmesh._exports import when_imported

__all__ = ["ENTRY_POINT", "ENV_ID", "register_env"]

ENV_ID = "uavmesh/Exploration-v0"
ENTRY_POINT = "uavmesh.plan.env:ExplorationEnv"


def register_env() -> None:
    """Register :data:`ENV_ID` with Gymnasium now if it is loaded, else right after it is."""
    when_imported("gymnasium", _register)


def _register() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT)
