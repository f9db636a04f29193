"""The lookahead planner: exact batch rewards, loiter safety, no crashes, turns on the shared
prediction, wiring into the policy selection. Tiny budgets throughout."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmesh.plan.belief import BeliefMap
from uavmesh.plan.errors import PolicyError
from uavmesh.plan.evaluation import make_planner
from uavmesh.plan.lookahead import (
    BatchRollout,
    FootprintTable,
    LookaheadConfig,
    LookaheadPlanner,
    LookaheadPolicy,
    RollPlan,
    fallback_actions,
    fly,
    loiter_direction,
    search,
)
from uavmesh.plan.policies import PolicyContext
from uavmesh.plan.presets import Preset, get_preset
from uavmesh.plan.registry import make_policy
from uavmesh.plan.sim import ExplorationSim

TINY = LookaheadConfig(horizon=12, knots=3, candidates=8, iterations=2, elites=3, replan_every=4)
SMALL_MAPS = [
    get_preset("uavmesh").replace(map_x=40, map_y=30, start_padding=4.0, episode_s=20.0),
    get_preset("thesis-2022").replace(map_x=30, map_y=40, start_padding=4.0, episode_s=20.0),
]


def world(preset: Preset | str, seed: int, n: int = 1) -> ExplorationSim:
    sim = ExplorationSim(get_preset(preset), n_uavs=n)
    sim.reset(np.random.default_rng(seed))
    return sim


@pytest.mark.parametrize("preset", ["uavmesh", "thesis-2022"])
def test_batch_rewards_are_the_simulators(preset: str) -> None:
    sim = world(preset, 3)
    for _ in range(7):  # start mid-episode: decay and earlier measurements in the belief
        sim.step_one(0.3)
    rng = np.random.default_rng(1)
    actions = np.clip(rng.normal(0.0, 0.7, (6, 25)), -1.0, 1.0)
    actions[0] = 1.0  # loiter: many measurements in the same few cells
    assert sim.belief is not None
    rollout = BatchRollout(sim.preset, sim.belief.confidence, sim.wind_grid, sim.steps)
    gains, traj, on_map = rollout.evaluate(sim.aircraft[0].pose, actions)
    assert on_map.all()
    for n in range(actions.shape[0]):
        flown = sim.copy()
        rewards = []
        for k, a in enumerate(actions[n]):
            reward, _gain, crashed, _cell, _expired = flown.step_one(float(a))
            assert not crashed
            rewards.append(reward)
            assert flown.aircraft[0].x == pytest.approx(traj.x[n, k], abs=1e-9)
        np.testing.assert_allclose(gains[n], rewards, rtol=1e-9, atol=1e-12)
        assert gains[n].sum() > 0


def _simulated_rewards(sim: ExplorationSim, actions: np.ndarray) -> np.ndarray:
    out = []
    for row in actions:
        flown = sim.copy()
        out.append([flown.step_one(float(a))[0] for a in row])
    return np.array(out)


def test_batch_rewards_are_the_simulators_on_a_well_mapped_belief() -> None:
    # A belief high everywhere leaves most of each footprint's box below it: the rollout
    # leaves those offsets out, and must still score as the simulator does.
    preset = get_preset("uavmesh").replace(map_x=40, map_y=30, start_padding=4.0)
    sim = ExplorationSim(preset, n_uavs=1)
    sim.reset(np.random.default_rng(6))
    assert sim.belief is not None
    confidence = np.maximum(sim.belief.confidence, 0.8)
    sim.belief = BeliefMap.from_preset(preset, confidence)
    actions = np.clip(np.random.default_rng(3).normal(0.0, 0.7, (5, 20)), -1.0, 1.0)
    rollout = BatchRollout(sim.preset, sim.belief.confidence, sim.wind_grid, sim.steps)
    gains, _traj, _on_map = rollout.evaluate(sim.aircraft[0].pose, actions)
    np.testing.assert_allclose(gains, _simulated_rewards(sim, actions), rtol=1e-9, atol=1e-12)
    assert (gains.sum(axis=1) > 0).all()


def test_nothing_to_raise_scores_zero() -> None:
    sim = world("uavmesh", 7)
    assert sim.belief is not None
    high = np.full(sim.preset.shape, 0.999)  # above every footprint's peak
    sim.belief = BeliefMap.from_preset(sim.preset, high)
    actions = np.clip(np.random.default_rng(4).normal(0.0, 0.7, (4, 15)), -1.0, 1.0)
    rollout = BatchRollout(sim.preset, sim.belief.confidence, sim.wind_grid, sim.steps)
    gains, _traj, _on_map = rollout.evaluate(sim.aircraft[0].pose, actions)
    assert (gains == 0).all()
    far_off, _traj, on_map = rollout.evaluate((-500.0, -500.0, 0.0), actions)
    assert (far_off == 0).all() and not on_map.any()


def test_candidates_from_several_poses_score_as_each_alone() -> None:
    # Near the edge and in the middle: patches with different corners, some cells off the map.
    sim = world("uavmesh", 4, n=3)
    for _ in range(5):
        sim.step([0.2, -0.4, 0.0])
    assert sim.belief is not None
    rollout = BatchRollout(sim.preset, sim.belief.confidence, sim.wind_grid, sim.steps)
    poses = np.array([(2.0, 3.0, 2.5), (50.0, 25.0, 0.3), (97.0, 48.0, -0.7)])
    actions = np.clip(np.random.default_rng(2).normal(0.0, 0.7, (3, 20)), -1.0, 1.0)
    gains, traj, _on_map = rollout.evaluate(poses, actions)
    for n in range(3):
        alone, alone_traj, _ = rollout.evaluate(tuple(poses[n]), actions[n : n + 1])
        np.testing.assert_array_equal(gains[n], alone[0])
        np.testing.assert_array_equal(traj.x[n], alone_traj.x[0])
    assert (gains.sum(axis=1) > 0).all()


def test_the_fleets_fallback_values_are_each_uavs() -> None:
    sim = world("uavmesh", 5, n=3)
    policies = [LookaheadPolicy(TINY) for _ in range(3)]
    ctxs = [PolicyContext(sim, i, np.random.default_rng(i)) for i in range(3)]
    planner = LookaheadPlanner(policies)
    planner.reset(sim, ctxs)
    for _ in range(TINY.replan_every + 2):  # plans to fall back on, partly flown
        sim.step(planner.actions(sim, ctxs))
    assert sim.belief is not None
    batched = planner._fallback_values(sim, [0, 1, 2], sim.belief)
    alone = {i: policies[i].fallback_value(sim, i, sim.belief) for i in range(3)}
    assert batched == alone and all(v > 0 for v in alone.values())


def test_gains_stop_at_the_episode_end_and_off_the_map() -> None:
    sim = world("thesis-2022", 2)
    sim.reset(np.random.default_rng(2), poses=[(2.0, 50.0, math.pi)])  # heading off the map
    assert sim.belief is not None
    rollout = BatchRollout(sim.preset, sim.belief.confidence, sim.wind_grid, sim.preset.n_steps - 3)
    gains, _traj, on_map = rollout.evaluate(sim.aircraft[0].pose, np.zeros((1, 10)))
    assert not on_map[0]
    assert (gains[0, 3:] == 0).all()


def test_fly_matches_the_aircraft() -> None:
    sim = world("uavmesh", 0)
    actions = np.linspace(-1, 1, 9)[None, :]
    traj = fly(sim.aircraft[0].pose, actions, sim.preset)
    for k, a in enumerate(actions[0]):
        sim.step_one(float(a))
        assert (sim.aircraft[0].x, sim.aircraft[0].y) == pytest.approx(
            (traj.x[0, k], traj.y[0, k]), abs=1e-12
        )


def test_loiter_check_is_right_both_ways() -> None:
    preset = get_preset("uavmesh")
    rng = np.random.default_rng(0)
    n = 300
    x = rng.uniform(-0.4, 3.0, n)  # near the west edge: both outcomes occur
    y = rng.uniform(5.0, 45.0, n)
    psi = rng.uniform(-math.pi, math.pi, n)
    direction = loiter_direction(x, y, psi, preset)
    assert (direction == 0).any() and (direction != 0).any()
    left_out = 0
    for k in range(n):
        for sign in (1, -1):
            flown = fly((x[k], y[k], psi[k]), np.full((1, 40), float(sign)), preset)
            stays = bool((np.rint(flown.x) >= 0).all())
            if direction[k] == sign:
                assert stays
            left_out += not stays
    assert left_out > 0  # the edge poses do include loiters that leave


def test_a_safe_loiter_flown_by_the_simulator_never_leaves() -> None:
    preset = get_preset("thesis-2022").replace(map_x=12, map_y=12, start_padding=1.0)
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(60):
        pose = (rng.uniform(0.0, 11.0), rng.uniform(0.0, 11.0), rng.uniform(-math.pi, math.pi))
        d = loiter_direction(*(np.array([v]) for v in pose), preset)[0]
        if d == 0:
            continue
        sim = ExplorationSim(preset)
        sim.reset(np.random.default_rng(0), poses=[pose])
        for _ in range(200):
            if sim.done:
                break
            _r, _g, crashed, _c, _e = sim.step_one(float(d))
            assert not crashed
        checked += 1
    assert checked > 20


def test_fallback_is_the_rest_of_the_plan_then_its_loiter() -> None:
    plan = RollPlan(np.arange(6, dtype=float) / 10, 1.0, [], loiter=-1)
    np.testing.assert_array_equal(
        fallback_actions(plan, 4, 6), [0.4, 0.5, -1.0, -1.0, -1.0, -1.0]
    )
    assert fallback_actions(None, 0, 6) is None


def test_search_accepts_only_safe_plans_and_beats_straight_flight() -> None:
    sim = world("uavmesh", 6)
    assert sim.belief is not None
    rollout = BatchRollout(sim.preset, sim.belief.confidence, sim.wind_grid, 0)
    plan = search(rollout, sim.aircraft[0].pose, TINY, np.random.default_rng(0))
    assert plan.loiter in (1, -1) and plan.actions.shape == (TINY.horizon,)
    straight, _t, _ok = rollout.evaluate(sim.aircraft[0].pose, np.zeros((1, TINY.horizon)))
    assert plan.value >= straight.sum() - 1e-12
    flown = sim.copy()
    total = sum(flown.step_one(float(a))[0] for a in plan.actions)
    assert total == pytest.approx(plan.value, rel=1e-9)


@pytest.mark.parametrize("preset", SMALL_MAPS, ids=lambda p: p.name)
def test_no_crash_over_many_steps_and_episodes(preset: Preset) -> None:
    crashes = steps = 0
    for episode in range(3):
        sim = ExplorationSim(preset, n_uavs=2)
        sim.reset(np.random.default_rng(episode))
        policies = [LookaheadPolicy(TINY) for _ in range(2)]
        ctxs = [PolicyContext(sim, i, np.random.default_rng(i)) for i in range(2)]
        planner = LookaheadPlanner(policies)
        planner.reset(sim, ctxs)
        while not sim.done:
            out = sim.step(planner.actions(sim, ctxs))
            crashes += sum(out.crashed)
            steps += 1
    assert steps == 3 * preset.n_steps
    assert crashes == 0


def test_turns_write_earlier_plans_into_the_shared_prediction() -> None:
    # Two UAVs at one spot: planning alone both expect the same; in turns the second expects
    # less, for the first one's footprints are already in its belief.
    preset = get_preset("uavmesh")
    poses = [(50.0, 25.0, 0.0), (50.0, 25.0, 0.0)]
    values = {}
    for shared in (False, True):
        sim = ExplorationSim(preset, n_uavs=2)
        sim.reset(np.random.default_rng(3), poses=poses)
        config = LookaheadConfig(**{**TINY.__dict__, "shared_belief": shared})
        policies = [LookaheadPolicy(config) for _ in range(2)]
        ctxs = [PolicyContext(sim, i, np.random.default_rng(0)) for i in range(2)]
        planner = LookaheadPlanner(policies)
        planner.reset(sim, ctxs)
        planner.actions(sim, ctxs)
        values[shared] = [p.plan.value for p in policies if p.plan is not None]
        if shared:
            assert planner.orders == [[0, 1]]
    alone, turns = values[False], values[True]
    assert alone[0] == pytest.approx(alone[1])
    assert turns[1] < 0.9 * turns[0]


def test_policy_interface_and_selection() -> None:
    policy = make_policy("lookahead")
    assert isinstance(policy, LookaheadPolicy) and policy.name == "lookahead"
    assert isinstance(make_planner([make_policy("lookahead")] * 2), LookaheadPlanner)
    assert isinstance(make_planner([make_policy("lookahead")], turn_taking=True), LookaheadPlanner)
    sim = world(SMALL_MAPS[0], 1)
    alone = LookaheadPolicy(TINY)
    ctx = PolicyContext(sim, 0, np.random.default_rng(0))
    alone.reset(ctx)
    for _ in range(9):
        sim.step_one(alone.act(None, ctx))
    assert len(alone.plan_seconds) == 3  # steps 0, 4, 8


@pytest.mark.parametrize(
    "changes",
    [{"knots": 0}, {"knots": 40}, {"elites": 0}, {"candidates": 1}, {"replan_every": 0},
     {"iterations": 0}, {"init_std": 0.0}],
)
def test_config_is_validated(changes: dict[str, int]) -> None:
    with pytest.raises(PolicyError):
        LookaheadConfig(**changes)  # type: ignore[arg-type]


def test_footprint_factors_computed_on_demand_are_the_whole_tables() -> None:
    sim = world("uavmesh", 9)
    lazy = FootprintTable(sim.preset, sim.wind_grid)
    cx, cy = np.array([[0, 5, 99], [50, 5, 0]]), np.array([[0, 7, 49], [25, 7, 3]])
    ex, ey = lazy.factors(cx, cy)
    whole = FootprintTable(sim.preset, sim.wind_grid)
    np.testing.assert_array_equal(ex, whole.ex[cx, cy])
    np.testing.assert_array_equal(ey, whole.ey[cx, cy])
    np.testing.assert_array_equal(lazy.ex, whole.ex)  # the rest filled when asked for
    assert (whole.ex[0, 0, : whole.half] == 0).all()  # off the map


def _fleet(sim: ExplorationSim) -> tuple[LookaheadPlanner, list[PolicyContext]]:
    planner = LookaheadPlanner([LookaheadPolicy(TINY) for _ in range(sim.n_uavs)])
    ctxs = [PolicyContext(sim, i, np.random.default_rng(i)) for i in range(sim.n_uavs)]
    planner.reset(sim, ctxs)
    return planner, ctxs


def test_actions_ahead_are_what_stepping_the_world_would_fly() -> None:
    sim = world("uavmesh", 5, n=3)
    sim.alive[2] = False  # a UAV that no longer flies gets none
    flown = sim.copy()
    stepped, ctxs = _fleet(flown)
    rows: list[list[float]] = [[], [], []]
    for _ in range(TINY.replan_every):
        step = stepped.actions(flown, ctxs)
        for i, a in enumerate(step):
            if a is not None:
                rows[i].append(a)
        flown.step(step)
    planner, ahead_ctxs = _fleet(sim)
    ahead = planner.actions_ahead(sim, ahead_ctxs, TINY.replan_every)
    assert ahead == rows and ahead[2] == [] and len(ahead[0]) == TINY.replan_every
    assert sim.steps == 0  # nothing was stepped


def test_no_actions_ahead_past_the_next_replanning() -> None:
    sim = world("uavmesh", 5, n=2)
    planner, ctxs = _fleet(sim)
    assert planner.actions_ahead(sim, ctxs, TINY.replan_every + 1) is None
