"""The round planner in a worker process, so its search does not hold the radio's GIL.

A round's planning is pure-Python-heavy numpy (lookahead's candidate batches, the geofence's
flights): run on the planner thread it holds the GIL in short slices for its whole length,
and the station's and the emulated fleet's threads wait behind it -- rows reach the store
late and the next round starts late. :class:`PlannerWorker` keeps one
:class:`~uavmesh.mission.planner.RoundPlanner` alive in a persistent worker process (its
policies' state, the lookahead's last plans and the lawnmower's lanes, lives there from round
to round); each round sends it the belief's confidence, the wind estimate and the
:class:`~uavmesh.mission.planner.RoundInput` and gets the plans back, while the planner
thread waits without the GIL. ``spawn``: the child shares nothing with the mission's threads.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import BrokenExecutor, ProcessPoolExecutor
from pathlib import Path
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from uavmesh.mission.config import ROUND_STEPS
from uavmesh.mission.errors import MissionError
from uavmesh.mission.lifetime import die_with_parent
from uavmesh.mission.picture import WindSamples
from uavmesh.mission.planner import RoundInput, RoundPlanner
from uavmesh.plan.belief import BeliefMap
from uavmesh.plan.presets import Preset
from uavmesh.plan.wind_estimate import warm_up as warm_up_wind_fit
from uavmesh.sim.failsafe import SafeLoiter

__all__ = ["PlannerWorker", "open_round_planner"]

FloatArray = NDArray[np.float64]
Plans = list[tuple[float, ...] | None]
T = TypeVar("T")
WORKER_START_S = 120.0
"""Seconds the worker may take to start and plan its warm-up round (imports, first ONNX run)."""

_planner: RoundPlanner | None = None
"""The worker process's planner (set by :func:`_start`; never set in the mission's process)."""


def _start(preset: Preset, n_uavs: int, policy: str, seed: int, sac_dir: Path | None,
           horizon: int, loiter: SafeLoiter | None, parent: int) -> None:
    global _planner
    import scipy.linalg  # noqa: F401  (its own BLAS: loaded before the limit, so limited too)
    from threadpoolctl import threadpool_limits

    die_with_parent(parent)  # a mission killed outright must not leave its planner running
    # One BLAS thread, as in the mission's process: the wind fit's same bits, and no BLAS
    # threads spinning after each fit on the core the mission's radio threads need.
    threadpool_limits(limits=1)
    _planner = RoundPlanner(preset, n_uavs, policy, seed=seed, sac_dir=sac_dir,
                            horizon=horizon, loiter=loiter)


def _warm_up(prior: FloatArray) -> None:
    assert _planner is not None
    _planner.warm_up(prior)


def _plan(confidence: FloatArray, wind: FloatArray | WindSamples,
          rin: RoundInput) -> tuple[Plans, list[int], FloatArray]:
    assert _planner is not None
    belief = BeliefMap.from_preset(_planner.preset, confidence)
    plans = _planner.plan(belief, wind, rin)
    return plans, list(_planner.geofence_cuts), _planner.wind


class PlannerWorker:
    """A :class:`RoundPlanner` in its own process, with the same :meth:`plan` and
    :meth:`warm_up` (call :meth:`close` when done)."""

    def __init__(self, preset: Preset, n_uavs: int, policy: str, *, seed: int = 0,
                 sac_dir: Path | None = None, horizon: int = ROUND_STEPS,
                 loiter: SafeLoiter | None = None) -> None:
        self.preset = preset
        self.policy_name = policy
        self.horizon = horizon
        self.geofence_cuts = [0] * n_uavs
        """Plans cut by the geofence, per aircraft (as of the last round)."""
        self.wind: FloatArray = np.zeros((2, *preset.shape))
        """The wind estimate the last round was planned on (fitted in the worker)."""
        self._pool = ProcessPoolExecutor(
            max_workers=1, mp_context=multiprocessing.get_context("spawn"), initializer=_start,
            initargs=(preset, n_uavs, policy, seed, sac_dir, horizon, loiter, os.getpid()))

    def warm_up(self, prior: FloatArray) -> None:
        """Start the worker and plan its throw-away round (see :meth:`RoundPlanner.warm_up`)."""
        self._call(_warm_up, prior, timeout=WORKER_START_S)

    def plan(self, belief: BeliefMap, wind: FloatArray | WindSamples,
             rin: RoundInput) -> list[tuple[float, ...] | None]:
        """The round's plans, as :meth:`RoundPlanner.plan` makes them (in the worker, which
        also fits ``wind`` where it is samples)."""
        plans, cuts, self.wind = self._call(_plan, belief.confidence, wind, rin, timeout=None)
        self.geofence_cuts = cuts
        return plans

    def _call(self, fn: Callable[..., T], *args: object, timeout: float | None) -> T:
        try:
            return self._pool.submit(fn, *args).result(timeout)
        except (BrokenExecutor, TimeoutError) as exc:
            raise MissionError(f"the planner's worker process failed: {exc!r}") from exc

    def close(self) -> None:
        """Stop the worker process."""
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> PlannerWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_round_planner(preset: Preset, n_uavs: int, policy: str, prior: FloatArray, *,
                       process: bool, seed: int = 0, sac_dir: Path | None = None,
                       loiter: SafeLoiter | None = None) -> RoundPlanner | PlannerWorker:
    """The round planner, warmed up on ``prior``: in a worker process with ``process`` (then
    :meth:`PlannerWorker.close` it when done), else on the caller's planner thread.

    With a worker, this process still fits the wind each round (the ground picture does):
    that fit is warmed up here too, as its first call imports SciPy (seconds under
    load, no plans meanwhile).
    """
    kind = PlannerWorker if process else RoundPlanner
    planner = kind(preset, n_uavs, policy, seed=seed, sac_dir=sac_dir, loiter=loiter)
    try:
        if isinstance(planner, PlannerWorker):
            warm_up_wind_fit(preset.shape)
        planner.warm_up(prior)
    except BaseException:
        if isinstance(planner, PlannerWorker):
            planner.close()
        raise
    return planner
