"""The mission: real-time contaminant mapping with a simulated fleet over an emulated mesh.

``uavmesh mission`` (:func:`run_mission`) flies N simulated aircraft (the ``uavmesh uav``
runtime with simulated sensors) through a wind field with a gas plume; their measurements
cross the emulated DigiMesh mesh to the ground station, which stores them; the ground-side
planner builds its belief map from what arrived and uplinks each aircraft's next plan over the
same mesh. At the end: ``report.md`` with figures, ``summary.json``, the database and the
flight logs.

* :class:`MissionConfig` -- every setting, validated; :func:`run_mission` / :class:`Mission`
  -> :class:`MissionResult`.
* :class:`GroundPicture` (belief, located samples, wind estimate from received rows),
  :class:`RoundPlanner` (one round of plans), :class:`PlannerLoop` (the planning thread),
  :func:`fit_plume`.
* :class:`StationPlanner` -- the planner loop on a live ground station (``uavmesh ground
  --plan``), from ``ground.toml``'s ``[plan]`` and ``[map]`` (:func:`plan_setup`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uavmesh._exports import lazy_exports
from uavmesh.mission.errors import MissionConfigError, MissionError

if TYPE_CHECKING:
    from uavmesh.mission.config import ROUND_STEPS, MissionConfig
    from uavmesh.mission.groundplan import StationPlanner, plan_setup
    from uavmesh.mission.loop import LoopSettings, PlannerLoop
    from uavmesh.mission.picture import GroundPicture
    from uavmesh.mission.planner import RoundPlanner
    from uavmesh.mission.plume_fit import PlumeEstimate, fit_plume
    from uavmesh.mission.result import MissionResult, UavSummary
    from uavmesh.mission.runner import Mission, run_mission
    from uavmesh.mission.world import MissionWorld, build_world

__all__ = [
    "ROUND_STEPS",
    "GroundPicture",
    "LoopSettings",
    "Mission",
    "MissionConfig",
    "MissionConfigError",
    "MissionError",
    "MissionResult",
    "MissionWorld",
    "PlannerLoop",
    "PlumeEstimate",
    "RoundPlanner",
    "StationPlanner",
    "UavSummary",
    "build_world",
    "fit_plume",
    "plan_setup",
    "run_mission",
]

_LAZY = {
    "ROUND_STEPS": "config", "MissionConfig": "config",
    "LoopSettings": "loop", "PlannerLoop": "loop",
    "StationPlanner": "groundplan", "plan_setup": "groundplan",
    "GroundPicture": "picture", "RoundPlanner": "planner",
    "PlumeEstimate": "plume_fit", "fit_plume": "plume_fit", "MissionResult": "result",
    "UavSummary": "result", "Mission": "runner", "run_mission": "runner",
    "MissionWorld": "world", "build_world": "world",
}


__getattr__, __dir__ = lazy_exports(globals(), _LAZY)
