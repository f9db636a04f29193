"""The turn-taking planner: order by Q, predicted footprints shared, rounds bounded."""

from __future__ import annotations

import numpy as np
import pytest

from uavmesh.plan.errors import PolicyError
from uavmesh.plan.policies import GreedyPolicy, PolicyContext
from uavmesh.plan.presets import get_preset
from uavmesh.plan.sim import ExplorationSim, Observation
from uavmesh.plan.turntaking import TurnTakingPlanner


class ScriptedValuePolicy:
    """Test double: flies straight; its critic prefers UAVs further east (larger x)."""

    name = "scripted"
    needs_observation = True

    def __init__(self) -> None:
        self.seen_confidence: list[float] = []

    def reset(self, ctx: PolicyContext) -> None:
        pass

    def act(self, observation: Observation | None, ctx: PolicyContext) -> float:
        assert observation is not None
        return 0.0

    def value(self, observation: Observation, action: float) -> float:
        self.seen_confidence.append(float(observation["image"][2].sum()))
        return float(observation["vector"][0])


def make_sim(n: int, poses: list[tuple[float, float, float]]) -> ExplorationSim:
    sim = ExplorationSim(get_preset("uavmesh"), n_uavs=n)
    sim.reset(np.random.default_rng(5), poses=poses)
    return sim


def contexts(sim: ExplorationSim) -> list[PolicyContext]:
    return [PolicyContext(sim, i) for i in range(sim.n_uavs)]


def test_order_follows_q() -> None:
    sim = make_sim(3, [(30.0, 25.0, 0.0), (70.0, 25.0, 0.0), (50.0, 25.0, 0.0)])
    policies = [ScriptedValuePolicy() for _ in range(3)]
    planner = TurnTakingPlanner(policies)
    planner.reset(sim, contexts(sim))
    actions = planner.actions(sim, contexts(sim))
    assert planner.plan is not None
    assert planner.plan.order == [1, 2, 0]  # x = 70, 50, 30
    assert actions == [0.0, 0.0, 0.0]
    scores = planner.plan.scores
    assert scores[1] > scores[2] > scores[0]


def test_later_uavs_see_earlier_predicted_footprints() -> None:
    # Two UAVs at the same spot: the second to plan must see the first one's footprint.
    sim = make_sim(2, [(50.0, 25.0, 0.0), (50.0, 25.0, 0.0)])
    policy = ScriptedValuePolicy()
    planner = TurnTakingPlanner([policy, policy])
    planner.reset(sim, contexts(sim))
    before = float(sim.belief._c.sum())  # type: ignore[union-attr]
    planner.actions(sim, contexts(sim))
    first_round, second_round = policy.seen_confidence[0], policy.seen_confidence[-1]
    assert second_round > first_round
    # ...while the real belief is untouched by the prediction
    assert float(sim.belief._c.sum()) == before  # type: ignore[union-attr]


def test_rounds_have_h_steps_and_replan() -> None:
    sim = make_sim(2, [(30.0, 25.0, 0.0), (60.0, 20.0, 1.0)])
    planner = TurnTakingPlanner([ScriptedValuePolicy(), ScriptedValuePolicy()], horizon=10)
    planner.reset(sim, contexts(sim))
    for _ in range(25):
        sim.step(planner.actions(sim, contexts(sim)))
    assert [r.start for r in planner.rounds] == [0, 10, 20]
    assert all(r.length == 10 for r in planner.rounds)


def test_nobody_plans_past_the_episode_end() -> None:
    sim = make_sim(1, [(50.0, 25.0, 0.0)])
    for _ in range(sim.preset.n_steps - 4):
        sim.step([0.3])
    planner = TurnTakingPlanner([ScriptedValuePolicy()])
    planner.reset(sim, contexts(sim))
    planner.actions(sim, contexts(sim))
    assert planner.plan is not None and planner.plan.length == 4
    assert len(planner.plan.actions[0]) == 4


def test_policy_without_critic_is_refused() -> None:
    with pytest.raises(PolicyError, match="critic"):
        TurnTakingPlanner([GreedyPolicy()])  # type: ignore[list-item]
