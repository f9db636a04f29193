"""One planning round for each policy, on a planning world built from the ground's picture."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmesh.mission.planner import GEOFENCE_MARGIN, RoundInput, RoundPlanner
from uavmesh.mission.predict import Pose
from uavmesh.plan.belief import BeliefMap
from uavmesh.plan.policies import lawnmower_spacing
from uavmesh.plan.presets import get_preset

PRESET = get_preset("uavmesh")


def inputs(step: int = 0) -> tuple[BeliefMap, np.ndarray, RoundInput]:
    rng = np.random.default_rng(2)
    belief = BeliefMap.from_preset(PRESET, rng.uniform(0.5, 0.9, PRESET.shape))
    wind = np.zeros((2, *PRESET.shape))
    wind[0] += 0.2
    poses = [Pose(0.0, 30.0, 25.0, 0.0), None, Pose(0.0, 70.0, 20.0, math.pi)]
    return belief, wind, RoundInput(step, poses, [[(31, 25), (32, 25)], [], []])


@pytest.mark.parametrize("policy", ["sac", "greedy", "lawnmower"])
def test_a_round_has_ten_rolls_for_each_known_aircraft(policy: str) -> None:
    planner = RoundPlanner(PRESET, 3, policy)
    belief, wind, rin = inputs()
    plans = planner.plan(belief, wind, rin)
    assert plans[1] is None  # no pose yet: nothing to plan
    for plan in (plans[0], plans[2]):
        assert plan is not None and len(plan) == 10
        assert all(abs(r) <= PRESET.max_roll + 1e-9 for r in plan)


def test_predicted_footprints_and_the_estimate_shape_the_planning_world() -> None:
    planner = RoundPlanner(PRESET, 3, "greedy")
    belief, wind, rin = inputs(step=777)
    world = planner.world(belief, wind, rin)
    assert world.belief is not None and world.wind is not None
    assert world.belief.confidence[32, 25] == pytest.approx(0.95)
    assert belief.confidence[32, 25] < 0.95  # the ground's own belief is untouched
    assert world.wind_grid[0, 10, 10] == pytest.approx(0.2)
    assert world.alive == [True, False, True]
    assert 0 <= world.steps < PRESET.n_steps - 10  # the time feature wraps


def test_an_aircraft_off_the_map_is_not_planned() -> None:
    planner = RoundPlanner(PRESET, 1, "greedy")
    belief, wind, _ = inputs()
    assert planner.plan(belief, wind, RoundInput(0, [Pose(0.0, -3.0, 10.0, 0.0)])) == [None]


def test_the_lawnmower_keeps_its_lanes_between_rounds() -> None:
    planner = RoundPlanner(PRESET, 1, "lawnmower")
    belief, wind, _ = inputs()
    first = planner.plan(belief, wind, RoundInput(0, [Pose(0.0, 30.0, 25.0, 0.0)]))
    mower = planner._policies[0]
    lane = mower._lane  # type: ignore[attr-defined]
    planner.plan(belief, wind, RoundInput(10, [Pose(0.0, 34.0, 25.0, 0.0)]))
    assert mower._lane == lane  # type: ignore[attr-defined]
    assert first[0] is not None
    assert mower._width == pytest.approx(lawnmower_spacing(PRESET))  # type: ignore[attr-defined]


def test_warm_up_leaves_no_state_behind() -> None:
    planner = RoundPlanner(PRESET, 2, "lawnmower")
    planner.warm_up(np.full(PRESET.shape, 0.6))
    assert planner._fresh == [True, True]


def _flown(pose: tuple[float, float, float], rolls: tuple[float, ...]) -> list[tuple[int, int]]:
    from uavmesh.plan.aircraft import Aircraft

    a = Aircraft(*pose)
    cells = []
    for roll in rolls:
        a.step(roll, PRESET.dt)
        cells.append(a.cell)
    return cells


def test_the_geofence_turns_back_a_plan_that_leaves_the_map() -> None:
    planner = RoundPlanner(PRESET, 1, "greedy")
    straight = [0.0] * 10
    pose = (96.0, 25.0, 0.0)  # 3 cells from the east edge, heading for it
    cut = planner.geofence(0, pose, straight)
    assert planner.geofence_cuts == [1]
    assert len(cut) == 10 and cut != straight
    assert all(0 <= x < 100 and 0 <= y < 50 for x, y in _flown(pose, tuple(cut)))
    safe = [0.0] * 10
    assert planner.geofence(0, (50.0, 25.0, 0.0), safe) == safe  # untouched in the middle
    assert planner.geofence_cuts == [1]


def _fly_then_loiter(planner: RoundPlanner, pose: Pose, plan: tuple[float, ...],
                     tail: int) -> tuple[list[tuple[float, float]], list[bool]]:
    """Fly ``plan`` from ``pose``, then ``tail`` steps of the on-board loiter: the positions
    after every step, and for each planned roll whether it is what the loiter would fly."""
    from uavmesh.plan.aircraft import Aircraft

    a = Aircraft(pose.x, pose.y, pose.psi, PRESET.speed, PRESET.gravity)
    last = planner.loiter.loiter_roll
    track, loitering = [], []
    for roll in plan:
        loitering.append(roll == planner.loiter(Pose(0.0, a.x, a.y, a.psi, last)))
        a.step(roll, PRESET.dt)
        track.append((a.x, a.y))
        last = roll
    for _ in range(tail):
        last = planner.loiter(Pose(0.0, a.x, a.y, a.psi, last))
        a.step(last, PRESET.dt)
        track.append((a.x, a.y))
    return track, loitering


def test_every_planned_round_stays_on_the_map_with_its_loiter() -> None:
    """Sent as planned or cut by the geofence, a plan followed by the loiter (a lost uplink)
    keeps the aircraft inside the geofence; a cut plan ends in the loiter's own rolls."""
    planner = RoundPlanner(PRESET, 1, "greedy")
    belief, wind, _ = inputs()
    rng = np.random.default_rng(8)
    m = GEOFENCE_MARGIN
    cuts = 0
    for _ in range(30):
        # Starts inside the fence: from outside it no prefix may be safe, and the bare loiter
        # is sent without a guarantee.
        pose = Pose(0.0, rng.uniform(2.0, 97.0), rng.uniform(2.0, 47.0), rng.uniform(-3, 3))
        before = planner.geofence_cuts[0]
        (plan,) = planner.plan(belief, wind, RoundInput(0, [pose]))
        assert plan is not None and len(plan) == 10
        track, loitering = _fly_then_loiter(planner, pose, plan, 3 * planner.horizon)
        assert all(m <= x <= PRESET.map_x - 1 - m and m <= y <= PRESET.map_y - 1 - m
                   for x, y in track), pose
        if planner.geofence_cuts[0] > before:
            cuts += 1
            assert loitering[-1], pose  # the cut plan was finished with the loiter
    assert cuts > 0  # the geofence had plans to cut (greedy flies for the edges)
