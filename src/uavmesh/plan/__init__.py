"""The planner's exploration POMDP, baselines and evaluation (docs/planning.md).

Importing this package registers ``uavmesh/Exploration-v0`` with Gymnasium. Heavier parts
(the PettingZoo env, the evaluation) load on first use.

* :class:`Preset`, :data:`UAVMESH`, :data:`THESIS_2022`, :func:`get_preset` -- the numbers.
* :class:`Aircraft` -- fixed-wing kinematics; :class:`BeliefMap` -- confidence map,
  footprint update, decay, entropy, gain.
* :class:`ExplorationSim` -- n UAVs over one shared belief (the dynamics everything uses).
* :class:`ExplorationEnv` (``uavmesh/Exploration-v0``), :class:`MultiExplorationEnv`
  (PettingZoo AEC).
* :class:`Policy`, :class:`PolicyContext`, :class:`GreedyPolicy`, :class:`LawnmowerPolicy`,
  :class:`RandomPolicy`; :class:`Planner`, :class:`IndependentPlanner`.
* :data:`POLICY_REGISTRY` -- every policy by name; :class:`PolicySpec`, :func:`build_policy`,
  :func:`make_policy`, :func:`resolve_policy`, :func:`register_policy`.
* :func:`evaluate`, :func:`run_episode`, :class:`EvalResult`, :func:`fit_wind` (GP).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import gymnasium

from uavmesh._exports import lazy_exports
from uavmesh.plan.aircraft import MAX_ROLL, MAX_ROLL_DEG, Aircraft, cell_of, on_map, wrap_angle
from uavmesh.plan.belief import BeliefMap, binary_entropy, footprint_variances
from uavmesh.plan.env import ENV_ID, ExplorationEnv, make_preset
from uavmesh.plan.errors import (
    ClusterError,
    EpisodeOverError,
    PlanError,
    PolicyError,
    PresetError,
    StateError,
)
from uavmesh.plan.policies import (
    GREEDY_ROLLS,
    GreedyPolicy,
    IndependentPlanner,
    LawnmowerPolicy,
    Planner,
    Policy,
    PolicyContext,
    RandomPolicy,
    ValuePolicy,
    lawnmower_spacing,
)
from uavmesh.plan.presets import PRESETS, THESIS_2022, UAVMESH, Preset, get_preset
from uavmesh.plan.registry import (
    POLICY_REGISTRY,
    PolicyEntry,
    PolicyFactory,
    PolicySpec,
    build_policy,
    make_policy,
    policy_names,
    register_policy,
    resolve_policy,
    unregister_policy,
)
from uavmesh.plan.sim import ExplorationSim, Measurement, Observation, StepOutcome

if TYPE_CHECKING:
    from uavmesh.plan.evaluation import EpisodeResult, EvalResult, evaluate, run_episode
    from uavmesh.plan.multi import MultiExplorationEnv
    from uavmesh.plan.wind_estimate import fit_wind, wind_rmse

__all__ = [
    "ENV_ID",
    "GREEDY_ROLLS",
    "MAX_ROLL",
    "MAX_ROLL_DEG",
    "POLICY_REGISTRY",
    "PRESETS",
    "THESIS_2022",
    "UAVMESH",
    "Aircraft",
    "BeliefMap",
    "ClusterError",
    "EpisodeOverError",
    "EpisodeResult",
    "EvalResult",
    "ExplorationEnv",
    "ExplorationSim",
    "GreedyPolicy",
    "IndependentPlanner",
    "LawnmowerPolicy",
    "Measurement",
    "MultiExplorationEnv",
    "Observation",
    "PlanError",
    "Planner",
    "Policy",
    "PolicyContext",
    "PolicyEntry",
    "PolicyError",
    "PolicyFactory",
    "PolicySpec",
    "Preset",
    "PresetError",
    "RandomPolicy",
    "StateError",
    "StepOutcome",
    "ValuePolicy",
    "binary_entropy",
    "build_policy",
    "cell_of",
    "evaluate",
    "fit_wind",
    "footprint_variances",
    "get_preset",
    "lawnmower_spacing",
    "make_policy",
    "make_preset",
    "on_map",
    "policy_names",
    "register_policy",
    "resolve_policy",
    "run_episode",
    "unregister_policy",
    "wind_rmse",
    "wrap_angle",
]

_LAZY = {
    "EpisodeResult": "evaluation",
    "EvalResult": "evaluation",
    "evaluate": "evaluation",
    "run_episode": "evaluation",
    "MultiExplorationEnv": "multi",
    "fit_wind": "wind_estimate",
    "wind_rmse": "wind_estimate",
}


__getattr__, __dir__ = lazy_exports(globals(), _LAZY)

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="uavmesh.plan.env:ExplorationEnv")
