"""Turn-taking multi-UAV planning (docs/planning.md).

Planning proceeds in rounds of ``H`` steps. At a round's start the planner copies the world
into a shared *predicted* belief. While UAVs remain to plan, each is scored by its critic
``Q(s_i, pi(s_i))`` on that belief (a fresh observation); the best plans ``H`` steps with its
policy on a copy of the prediction (its predicted measurements use the world's current wind,
which is the planner's wind estimate), its predicted footprints are written into the shared
belief, and the next UAV plans on it. No UAV plans past the episode's end. All UAVs then fly
the round; the next round starts again from the real belief, so real measurements replace the
predictions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from uavmesh.plan.errors import PolicyError
from uavmesh.plan.policies import PolicyContext, ValuePolicy
from uavmesh.plan.sim import ExplorationSim

__all__ = ["ROUND_STEPS", "RoundPlan", "TurnTakingPlanner"]

ROUND_STEPS = 10


@dataclass
class RoundPlan:
    """The actions of one round: ``actions[i][k]`` is UAV ``i``'s roll at step ``start + k``."""

    start: int
    length: int
    order: list[int] = field(default_factory=list)
    scores: dict[int, float] = field(default_factory=dict)
    actions: dict[int, list[float]] = field(default_factory=dict)


class TurnTakingPlanner:
    """Implements the :class:`~uavmesh.plan.policies.Planner` protocol with turn-taking."""

    def __init__(self, policies: Sequence[ValuePolicy], horizon: int = ROUND_STEPS) -> None:
        if horizon < 1:
            raise PolicyError(f"the round length must be >= 1, got {horizon}")
        for policy in policies:
            if not callable(getattr(policy, "value", None)):
                raise PolicyError(
                    f"turn-taking ranks UAVs by a critic; policy {policy.name!r} has none "
                    "(use a trained SAC policy)"
                )
        self.policies = list(policies)
        self.horizon = horizon
        self.plan: RoundPlan | None = None
        self.rounds: list[RoundPlan] = []

    def reset(self, sim: ExplorationSim, contexts: Sequence[PolicyContext]) -> None:
        if len(self.policies) != sim.n_uavs or len(contexts) != sim.n_uavs:
            raise PolicyError(f"{len(self.policies)} policies for {sim.n_uavs} UAVs")
        for policy, ctx in zip(self.policies, contexts, strict=True):
            policy.reset(ctx)
        self.plan = None
        self.rounds = []

    def actions(self, sim: ExplorationSim, contexts: Sequence[PolicyContext]) -> list[float | None]:
        plan = self.plan
        if plan is None or sim.steps >= plan.start + plan.length:
            plan = self.plan_round(sim, contexts)
        k = sim.steps - plan.start
        return [
            plan.actions[i][k] if sim.alive[i] and i in plan.actions else None
            for i in range(sim.n_uavs)
        ]

    def score(self, world: ExplorationSim, i: int) -> float:
        """``Q(s_i, pi(s_i))`` on the world's belief."""
        obs = world.observe(i)
        policy = self.policies[i]
        ctx = PolicyContext(world, i)
        return float(policy.value(obs, policy.act(obs, ctx)))

    def plan_round(self, sim: ExplorationSim, contexts: Sequence[PolicyContext]) -> RoundPlan:
        """Plan the next round from the real world's current state."""
        length = min(self.horizon, sim.preset.n_steps - sim.steps)
        plan = RoundPlan(start=sim.steps, length=length)
        shared = sim.copy()
        remaining = sim.live_uavs()
        while remaining:
            scores = {i: self.score(shared, i) for i in remaining}
            best = max(remaining, key=lambda i: (scores[i], -i))
            plan.order.append(best)
            plan.scores[best] = scores[best]
            plan.actions[best] = self._plan_uav(shared, best, length, contexts[best])
            remaining.remove(best)
        self.plan = plan
        self.rounds.append(plan)
        return plan

    def _plan_uav(
        self, shared: ExplorationSim, i: int, length: int, ctx: PolicyContext
    ) -> list[float]:
        """Fly UAV ``i`` ``length`` steps on a copy of the prediction; write its footprints back."""
        world = shared.copy()
        policy = self.policies[i]
        planned_ctx = PolicyContext(world, i, ctx.rng)
        actions: list[float] = []
        for _ in range(length):
            action = float(policy.act(world.observe(i), planned_ctx))
            actions.append(action)
            measured = world.step_alone(i, action)
            if measured is None:  # predicted to leave the map: keep the last command
                actions.extend([action] * (length - len(actions)))
                break
            assert shared.belief is not None
            shared.belief.measure(*measured)
        return actions
