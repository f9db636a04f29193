"""The planner's exploration POMDP, baselines and evaluation (docs/planning.md).

Importing this package registers ``uavmesh/Exploration-v0`` with Gymnasium (as Gymnasium
loads, :mod:`~uavmesh.plan.env_id`). Every name loads on first use, so importing a light part
(the registry, the presets) or ``uavmesh --help`` does not load numpy or Gymnasium.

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

from uavmesh._exports import lazy_exports
from uavmesh.plan.env_id import ENV_ID
from uavmesh.plan.env_id import register_env as _register_env
from uavmesh.plan.errors import (
    ClusterError,
    EpisodeOverError,
    PlanError,
    PolicyError,
    PresetError,
    StateError,
)

if TYPE_CHECKING:
    from uavmesh.plan.aircraft import MAX_ROLL, MAX_ROLL_DEG, Aircraft, cell_of, on_map, wrap_angle
    from uavmesh.plan.belief import BeliefMap, binary_entropy, footprint_variances
    from uavmesh.plan.env import ExplorationEnv, make_preset
    from uavmesh.plan.evaluation import EpisodeResult, EvalResult, evaluate, run_episode
    from uavmesh.plan.multi import MultiExplorationEnv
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
    from uavmesh.plan.wind_estimate import fit_wind, wind_rmse

_WHERE = {
    "MAX_ROLL": "aircraft", "MAX_ROLL_DEG": "aircraft", "Aircraft": "aircraft",
    "cell_of": "aircraft", "on_map": "aircraft", "wrap_angle": "aircraft",
    "BeliefMap": "belief", "binary_entropy": "belief", "footprint_variances": "belief",
    "ExplorationEnv": "env", "make_preset": "env",
    "GREEDY_ROLLS": "policies", "GreedyPolicy": "policies", "IndependentPlanner": "policies",
    "LawnmowerPolicy": "policies", "Planner": "policies", "Policy": "policies",
    "PolicyContext": "policies", "RandomPolicy": "policies", "ValuePolicy": "policies",
    "lawnmower_spacing": "policies",
    "PRESETS": "presets", "THESIS_2022": "presets", "UAVMESH": "presets", "Preset": "presets",
    "get_preset": "presets",
    "POLICY_REGISTRY": "registry", "PolicyEntry": "registry", "PolicyFactory": "registry",
    "PolicySpec": "registry", "build_policy": "registry", "make_policy": "registry",
    "policy_names": "registry", "register_policy": "registry", "resolve_policy": "registry",
    "unregister_policy": "registry",
    "ExplorationSim": "sim", "Measurement": "sim", "Observation": "sim", "StepOutcome": "sim",
    "EpisodeResult": "evaluation", "EvalResult": "evaluation", "evaluate": "evaluation",
    "run_episode": "evaluation",
    "MultiExplorationEnv": "multi",
    "fit_wind": "wind_estimate", "wind_rmse": "wind_estimate",
}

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

__getattr__, __dir__ = lazy_exports(globals(), _WHERE)

_register_env()
