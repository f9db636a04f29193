"""The ground-side planner: one round of roll plans for the whole fleet (docs/planning.md).

Each round is planned on a fresh *planning world* (:class:`~uavmesh.plan.ExplorationSim`)
built from what the ground knows: the belief from the received winds, the GP wind estimate
(the observation's u, v channels and every predicted footprint) and each aircraft's
estimated pose at the round's start. The cells an aircraft will have flown between its last
received wind and the round's start are written into that belief as predicted footprints.

The policy is built by name (or from a trained policy directory) through the plan's registry
(:mod:`uavmesh.plan.registry`), told that the planning world's wind is an estimate:

* a policy with a critic (``sac``, a trained directory) plans in turns
  (:class:`~uavmesh.plan.turntaking.TurnTakingPlanner`);
* any other (``greedy``, ``lawnmower``, ...) -- every aircraft flies it for H steps on one
  copy of the planning world, all stepping together (no turn-taking); a lawnmower keeps its
  lanes from round to round.

The observation's time feature ``t / T`` wraps within the preset's episode, so a mission
longer than the training episode stays inside what the policy was trained on.

**Geofence.** Every plan is checked before it is sent: flown from the planned start pose and
followed by the on-board loiter (:class:`~uavmesh.sim.failsafe.SafeLoiter`, which is
what the aircraft flies when no newer plan arrives), it must stay on the map. A plan that
does not is cut after its longest prefix that does, and finished with the loiter's rolls --
so an aircraft whose uplink is lost after any plan stays on the map, and a baseline that
would fly off the map (greedy, docs/planning.md) is turned back instead.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from uavmesh.mission.config import ROUND_STEPS
from uavmesh.mission.picture import WindSamples
from uavmesh.mission.predict import Pose
from uavmesh.plan.aircraft import Aircraft
from uavmesh.plan.belief import BeliefMap
from uavmesh.plan.policies import (
    IndependentPlanner,
    Policy,
    PolicyContext,
    ValuePolicy,
    planner_for,
)
from uavmesh.plan.presets import Preset
from uavmesh.plan.registry import PolicySpec, build_policy
from uavmesh.plan.sim import ExplorationSim
from uavmesh.plan.turntaking import TurnTakingPlanner
from uavmesh.sim.failsafe import SafeLoiter

__all__ = ["RoundInput", "RoundPlanner", "RoundPlanning"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
GEOFENCE_MARGIN = 1.0
"""Cells a checked plan keeps from the map's edge (the edge cells' centres)."""


@dataclass(frozen=True)
class RoundInput:
    """What a round is planned from, besides belief and wind estimate."""

    step: int
    """Planner steps of mission time at the round's start."""
    poses: Sequence[Pose | None]
    """Each aircraft's estimated pose at the start (None: not heard from yet)."""
    predicted: Sequence[Sequence[tuple[int, int]]] = field(default_factory=tuple)
    """Cells each aircraft flies before the start whose winds have not arrived yet."""


class RoundPlanning(Protocol):
    """What the planner loop plans with: a :class:`RoundPlanner`, here or in a worker
    process (:class:`~uavmesh.mission.planworker.PlannerWorker`)."""

    geofence_cuts: list[int]
    wind: FloatArray
    """The wind estimate the last round was planned on."""

    def warm_up(self, prior: FloatArray) -> None: ...

    def plan(self, belief: BeliefMap, wind: FloatArray | WindSamples,
             rin: RoundInput) -> list[tuple[float, ...] | None]: ...


class RoundPlanner:
    """Plans H = 10 steps for every aircraft (roll angles in radians)."""

    def __init__(self, preset: Preset, n_uavs: int, policy: str, *, seed: int = 0,
                 sac_dir: Path | None = None, horizon: int = ROUND_STEPS,
                 loiter: SafeLoiter | None = None) -> None:
        self.preset = preset
        self.loiter = loiter or SafeLoiter(preset.shape, speed=preset.speed,
                                           gravity=preset.gravity, dt=preset.dt)
        self.geofence_cuts = [0] * n_uavs
        """Plans cut by the geofence, per aircraft."""
        self.wind: FloatArray = np.zeros((2, *preset.shape))
        """The wind estimate the last round was planned on."""
        self.n = n_uavs
        self.policy_name = policy
        self.horizon = horizon
        self._rng = np.random.default_rng(seed)
        self._fresh = [True] * n_uavs
        self.window = True
        self._tt: TurnTakingPlanner | None = None
        self._policies: list[Policy] = [
            build_policy(policy, PolicySpec(preset, n_uavs, i, seed, directory=sac_dir,
                                            round_steps=horizon, wind_known=False),
                         mission=True)
            for i in range(n_uavs)
        ]
        critics = [p for p in self._policies if isinstance(p, ValuePolicy)]
        if len(critics) == n_uavs:
            # A trained policy says which observation it was trained on (windowed or full map).
            self.window = bool(getattr(critics[0], "window", True))
            self._tt = TurnTakingPlanner(critics, horizon=self.horizon)

    def warm_up(self, prior: FloatArray) -> None:
        """Plan one throw-away round and fit a wind estimate once, before the clock starts:
        the first ONNX run and the SciPy import take a second or more, which the
        mission's clock (and every radio thread, for the import holds the GIL) cannot spare."""
        from uavmesh.plan.wind_estimate import fit_wind, warm_up

        p = self.preset
        centre = Pose(0.0, (p.map_x - 1) / 2.0, (p.map_y - 1) / 2.0, 0.0)
        warm_up(p.shape)
        wind = fit_wind(np.array([[1.0, 1.0, 0.1, 0.1], [5.0, 3.0, -0.1, 0.2]]), p.shape)
        fresh = list(self._fresh)
        self.plan(BeliefMap.from_preset(p, prior), wind, RoundInput(0, [centre] * self.n))
        self._fresh = fresh

    # -- the planning world ----------------------------------------------------------------------

    def world(self, belief: BeliefMap, wind: FloatArray, rin: RoundInput) -> ExplorationSim:
        """The planning world of one round (see the module docstring)."""
        p = self.preset
        world = ExplorationSim(p, self.n, window=self.window)
        poses, alive = self._poses(rin.poses)
        world.reset(self._rng, wind=wind, confidence=belief.confidence, poses=poses)
        world.alive = alive
        world.steps = rin.step % max(1, p.n_steps - self.horizon)
        assert world.belief is not None
        world.belief.raise_to_footprints(
            [(cx, cy) for cells in rin.predicted for cx, cy in cells
             if 0 <= cx < p.map_x and 0 <= cy < p.map_y], wind)
        return world

    def _poses(self, poses: Sequence[Pose | None]) -> tuple[list[tuple[float, float, float]],
                                                            list[bool]]:
        """Poses for the world (clamped onto the map) and which aircraft can be planned."""
        nx, ny = self.preset.shape
        out, alive = [], []
        for pose in poses:
            if pose is None:
                out.append(((nx - 1) / 2.0, (ny - 1) / 2.0, 0.0))
                alive.append(False)
                continue
            on = 0 <= round(pose.x) < nx and 0 <= round(pose.y) < ny
            out.append((min(max(pose.x, 0.0), nx - 1.0), min(max(pose.y, 0.0), ny - 1.0),
                        pose.psi))
            alive.append(on)
        return out, alive

    # -- planning --------------------------------------------------------------------------------

    def plan(self, belief: BeliefMap, wind: FloatArray | WindSamples,
             rin: RoundInput) -> list[tuple[float, ...] | None]:
        """Roll plans (radians, ``horizon`` each) per aircraft; None where none can be made.
        ``wind``: the estimate, or the samples to fit it to first (then :attr:`wind`)."""
        self.wind = wind.fit(self.preset.shape) if isinstance(wind, WindSamples) else wind
        world = self.world(belief, self.wind, rin)
        for i in range(self.n):
            if not world.alive[i]:
                self._fresh[i] = True
        actions = self._sac(world) if self._tt is not None else self._baseline(world)
        scale = self.preset.max_roll
        out: list[tuple[float, ...] | None] = []
        for i, a in enumerate(actions):
            if a is None:
                out.append(None)
                continue
            rolls = [float(np.clip(x, -1, 1)) * scale for x in a]
            pose = world.aircraft[i]
            out.append(tuple(self.geofence(i, (pose.x, pose.y, pose.psi), rolls)))
        return out

    # -- the geofence ----------------------------------------------------------------------------

    def _stays_on(self, pose: tuple[float, float, float], rolls: list[float],
                  tail: int) -> tuple[bool, Aircraft, float]:
        """Fly ``rolls`` then ``tail`` loiter steps: on the map all along? (and the state after
        the rolls, and their last roll)."""
        a = Aircraft(*pose, self.preset.speed, self.preset.gravity)
        dt = self.preset.dt
        roll = self.loiter.loiter_roll
        for roll in rolls:
            a.step(roll, dt)
            if not self._inside(a):
                return False, a, roll
        after = a.copy()
        probe = a.copy()
        last = roll
        for _ in range(tail):
            last = self.loiter(Pose(0.0, probe.x, probe.y, probe.psi, last))
            probe.step(last, dt)
            if not self._inside(probe):
                return False, after, roll
        return True, after, roll

    def _inside(self, a: Aircraft) -> bool:
        """On the map with :data:`GEOFENCE_MARGIN` to spare (the pose is an estimate)."""
        m = GEOFENCE_MARGIN
        return m <= a.x <= self.preset.map_x - 1 - m and m <= a.y <= self.preset.map_y - 1 - m

    def geofence(self, i: int, pose: tuple[float, float, float],
                 rolls: list[float]) -> list[float]:
        """``rolls`` cut after their longest prefix from which the loiter stays on the map."""
        tail = 3 * self.horizon
        if self._stays_on(pose, rolls, tail)[0]:
            return rolls
        self.geofence_cuts[i] += 1
        for keep in range(len(rolls) - 1, -1, -1):
            ok, a, last = self._stays_on(pose, rolls[:keep], tail)
            if ok or keep == 0:
                break
        out = rolls[:keep]
        while len(out) < len(rolls):
            last = self.loiter(Pose(0.0, a.x, a.y, a.psi, last))
            a.step(last, self.preset.dt)
            out.append(last)
        return out

    def _pad(self, actions: list[float]) -> list[float]:
        if not actions:
            return [0.0] * self.horizon
        return (actions + [actions[-1]] * self.horizon)[: self.horizon]

    def _sac(self, world: ExplorationSim) -> list[list[float] | None]:
        assert self._tt is not None
        contexts = [PolicyContext(world, i, self._rng) for i in range(self.n)]
        plan = self._tt.plan_round(world, contexts)
        return [self._pad(plan.actions[i]) if i in plan.actions else None for i in range(self.n)]

    def _baseline(self, world: ExplorationSim) -> list[list[float] | None]:
        sim = world.copy()
        contexts = [PolicyContext(sim, i, self._rng) for i in range(self.n)]
        for i, ctx in enumerate(contexts):
            if sim.alive[i] and self._fresh[i]:
                self._policies[i].reset(ctx)
                self._fresh[i] = False
        planned = [sim.alive[i] for i in range(self.n)]
        actions: list[list[float]] = [[] for _ in range(self.n)]
        stepper = planner_for(self._policies)
        if not isinstance(stepper, IndependentPlanner):
            stepper.reset(sim, contexts)  # a joint planner plans each round's world afresh
        from uavmesh.plan.lookahead import LookaheadPlanner  # (numba: only where it plans)

        if isinstance(stepper, LookaheadPlanner):
            ahead = stepper.actions_ahead(sim, contexts, self.horizon)
            if ahead is not None:  # the round's search made every plan: nothing to step
                return [self._pad(ahead[i]) if planned[i] else None for i in range(self.n)]
        for _ in range(self.horizon):
            if sim.done:
                break
            step = stepper.actions(sim, contexts)
            for i, a in enumerate(step):
                if a is not None:
                    actions[i].append(a)
            sim.step(step)
        return [self._pad(actions[i]) if planned[i] else None for i in range(self.n)]
