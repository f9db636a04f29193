"""The lookahead policy (one UAV) and planner (a fleet, in turns on the shared prediction).

Receding horizon: a plan of ``horizon`` steps is searched (:func:`search`), its first
``replan_every`` steps are flown, then the next plan starts from where the UAV is, warm
started from the rest of the last one. Each accepted plan ends loiter-safe and the last
plan's remainder plus its loiter is always a candidate, so a UAV never leaves the map.

With several UAVs (:class:`LookaheadPlanner`) all replan at the same steps. They are
ranked by the predicted value of their fallback (last plan's remainder) on the current
belief, best first; each plans on the shared predicted belief and then writes its plan's
footprints into it, so the next one plans around them (docs/planning.md, as turn-taking).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from uavmesh.plan.belief import BeliefMap
from uavmesh.plan.errors import PolicyError
from uavmesh.plan.lookahead.rollout import BatchRollout, FootprintTable
from uavmesh.plan.lookahead.search import LookaheadConfig, RollPlan, fallback_actions, search
from uavmesh.plan.lookahead.terminal import TerminalValue
from uavmesh.plan.policies import PolicyContext
from uavmesh.plan.sim import ExplorationSim, Observation

__all__ = ["LookaheadPlanner", "LookaheadPolicy"]

FloatArray = NDArray[np.float64]


class LookaheadPolicy:
    """Receding-horizon search on the belief for one UAV (plans alone on the current belief).

    :class:`LookaheadPlanner` drives several of these in turns; ``plan_seconds`` collects
    the time of every plan made.
    """

    name = "lookahead"
    needs_observation = False

    def __init__(self, config: LookaheadConfig | None = None) -> None:
        self.config = config or LookaheadConfig()
        self.plan: RollPlan | None = None
        self.plan_start = 0
        self.plan_seconds: list[float] = []
        self.table: FootprintTable | None = None
        """The footprints of the last wind planned on (a planner shares one between UAVs)."""

    @staticmethod
    def joint_planner(policies: Sequence[LookaheadPolicy]) -> LookaheadPlanner:
        """Several lookahead UAVs plan in turns on the shared prediction."""
        return LookaheadPlanner(policies)

    def reset(self, ctx: PolicyContext) -> None:
        self.plan = None
        self.plan_start = 0
        self.plan_seconds = []
        self.table = None

    def due(self, sim: ExplorationSim) -> bool:
        """Whether this step needs a new plan."""
        return self.plan is None or sim.steps - self.plan_start >= self.config.replan_every

    def rollout(self, sim: ExplorationSim, belief: BeliefMap) -> BatchRollout:
        """A batch evaluator on ``belief`` and the world's wind (footprints cached per wind)."""
        rollout = BatchRollout(
            sim.preset, belief.confidence, sim.wind_grid, sim.steps, self.table
        )
        self.table = rollout.table
        return rollout

    def terminal(
        self, sim: ExplorationSim, belief: BeliefMap, claims: Sequence[tuple[float, float]]
    ) -> TerminalValue | None:
        """The terminal value on ``belief`` (None when its weight is 0)."""
        c = self.config
        if c.terminal_weight <= 0:
            return None
        return TerminalValue(
            sim.preset, belief.confidence, c.terminal_weight, c.terminal_radius, claims,
            c.territory_sigma,
        )

    def replan(
        self,
        sim: ExplorationSim,
        uav: int,
        belief: BeliefMap,
        ctx: PolicyContext,
        claims: Sequence[tuple[float, float]] = (),
    ) -> RollPlan:
        """Search a new plan from UAV ``uav``'s pose on ``belief`` (``claims``: the end
        positions of the UAVs that planned before, see :class:`TerminalValue`)."""
        started = time.perf_counter()
        rollout = self.rollout(sim, belief)
        shift = sim.steps - self.plan_start
        plan = search(
            rollout, sim.aircraft[uav].pose, self.config, ctx.generator(), self.plan, shift,
            self.terminal(sim, belief, claims),
        )
        self.plan = plan
        self.plan_start = sim.steps
        self.plan_seconds.append(time.perf_counter() - started)
        return plan

    def fallback(self, sim: ExplorationSim) -> FloatArray:
        """The last plan's remainder and loiter (straight flight without one), ``horizon``
        steps."""
        actions = fallback_actions(self.plan, sim.steps - self.plan_start, self.config.horizon)
        return np.zeros(self.config.horizon) if actions is None else actions

    def fallback_value(self, sim: ExplorationSim, uav: int, belief: BeliefMap) -> float:
        """Predicted reward of the last plan's remainder (and loiter) on ``belief``."""
        pose = sim.aircraft[uav].pose
        actions = self.fallback(sim)[None, :]
        gains, _traj, _on_map = self.rollout(sim, belief).evaluate(pose, actions)
        return float(gains.sum())

    def current_action(self, sim: ExplorationSim) -> float:
        assert self.plan is not None
        return float(self.plan.actions[sim.steps - self.plan_start])

    def act(self, observation: Observation | None, ctx: PolicyContext) -> float:
        sim = ctx.sim
        if self.due(sim):
            assert sim.belief is not None
            self.replan(sim, ctx.uav, sim.belief, ctx)
        return self.current_action(sim)


class LookaheadPlanner:
    """Implements the :class:`~uavmesh.plan.policies.Planner` protocol for lookahead UAVs."""

    def __init__(self, policies: Sequence[LookaheadPolicy]) -> None:
        if not all(isinstance(p, LookaheadPolicy) for p in policies):
            raise PolicyError("the lookahead planner drives lookahead policies only")
        self.policies = list(policies)
        self.orders: list[list[int]] = []
        self.table: FootprintTable | None = None

    @property
    def plan_seconds(self) -> list[float]:
        """Time of each replanning (all UAVs), in order."""
        out: list[float] = []
        for policy in self.policies:
            out.extend(policy.plan_seconds)
        return out

    def reset(self, sim: ExplorationSim, contexts: Sequence[PolicyContext]) -> None:
        if len(self.policies) != sim.n_uavs or len(contexts) != sim.n_uavs:
            raise PolicyError(f"{len(self.policies)} policies for {sim.n_uavs} UAVs")
        for policy, ctx in zip(self.policies, contexts, strict=True):
            policy.reset(ctx)
        self.orders = []
        self.table = None

    def actions(self, sim: ExplorationSim, contexts: Sequence[PolicyContext]) -> list[float | None]:
        live = sim.live_uavs()
        if any(self.policies[i].due(sim) for i in live):
            self._replan(sim, live, contexts)
        return [
            self.policies[i].current_action(sim) if sim.alive[i] else None
            for i in range(sim.n_uavs)
        ]

    def actions_ahead(
        self, sim: ExplorationSim, contexts: Sequence[PolicyContext], steps: int
    ) -> list[list[float]] | None:
        """The actions of the next ``steps`` steps for every UAV (empty for one that no longer
        flies), read off the plans without stepping ``sim``, where no UAV would replan
        within them -- as a mission's round, one search per round; None otherwise (step the
        world with :meth:`actions` instead). Each UAV's plan is on the map all along
        (accepted plans and fallbacks are), so stepping would give the same."""
        first = self.actions(sim, contexts)
        out: list[list[float]] = []
        for i, action in enumerate(first):
            if action is None:
                out.append([])
                continue
            policy = self.policies[i]
            assert policy.plan is not None
            offset = sim.steps - policy.plan_start
            if offset + steps > policy.config.replan_every:
                return None
            out.append([float(a) for a in policy.plan.actions[offset:offset + steps]])
        return out

    def _share_table(self, uav: int) -> LookaheadPolicy:
        """UAV ``uav``'s policy, given the fleet's footprint table (one wind, one table: in a
        mission every round has a new wind estimate); call :meth:`_keep_table` after."""
        policy = self.policies[uav]
        if self.table is not None:
            policy.table = self.table
        return policy

    def _keep_table(self, uav: int) -> None:
        self.table = self.policies[uav].table

    def _fallback_values(
        self, sim: ExplorationSim, live: list[int], belief: BeliefMap
    ) -> dict[int, float]:
        """Each live UAV's :meth:`LookaheadPolicy.fallback_value`, all scored in one batch
        (one rollout step for the fleet, not one per UAV) where their horizons agree."""
        if len({self.policies[i].config.horizon for i in live}) != 1:
            values = {}
            for i in live:
                values[i] = self._share_table(i).fallback_value(sim, i, belief)
                self._keep_table(i)
            return values
        rollout = self._share_table(live[0]).rollout(sim, belief)
        self._keep_table(live[0])
        actions = np.stack([self.policies[i].fallback(sim) for i in live])
        poses = np.array([sim.aircraft[i].pose for i in live])
        gains, _traj, _on_map = rollout.evaluate(poses, actions)
        return {i: float(gains[row].sum()) for row, i in enumerate(live)}

    def _replan(
        self, sim: ExplorationSim, live: list[int], contexts: Sequence[PolicyContext]
    ) -> None:
        belief = sim.belief
        assert belief is not None
        shared = self.policies[live[0]].config.shared_belief and len(live) > 1
        if not shared:
            for i in live:
                self._share_table(i).replan(sim, i, belief, contexts[i])
                self._keep_table(i)
            return
        predicted = belief.copy()
        values = self._fallback_values(sim, live, predicted)
        order = sorted(live, key=lambda i: (-values[i], i))
        self.orders.append(order)
        wind = sim.wind_grid
        nx, ny = sim.preset.shape
        steps_left = sim.preset.n_steps - sim.steps
        claims: list[tuple[float, float]] = []
        for rank, i in enumerate(order):
            plan = self._share_table(i).replan(sim, i, predicted, contexts[i], claims)
            self._keep_table(i)
            if rank == len(order) - 1:
                break
            if plan.cells:
                claims.append(plan.cells[-1])
            predicted.raise_to_footprints(
                [(cx, cy) for cx, cy in plan.cells[:steps_left] if 0 <= cx < nx and 0 <= cy < ny],
                wind,
            )
