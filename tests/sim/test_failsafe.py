"""The loiter without a plan keeps an aircraft on the map; the simulated flight flies it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmesh.clock import ManualClock
from uavmesh.mission.predict import Pose
from uavmesh.plan.aircraft import Aircraft
from uavmesh.sim import Plan, SimFlight
from uavmesh.sim.failsafe import SafeLoiter
from uavmesh.uav.gpstime import unix_to_gps

SHAPE = (100, 50)
T0 = 1_700_000_000.0


def fly(loiter: SafeLoiter, pose: tuple[float, float, float], steps: int) -> list[Pose]:
    a = Aircraft(*pose)
    roll = loiter.loiter_roll
    out = []
    for _ in range(steps):
        roll = loiter(Pose(0.0, a.x, a.y, a.psi, roll))
        a.step(roll, 0.2)
        out.append(Pose(0.0, a.x, a.y, a.psi, roll))
    return out


def test_from_anywhere_inside_it_stays_inside() -> None:
    loiter = SafeLoiter(SHAPE)
    rng = np.random.default_rng(3)
    for _ in range(300):
        # anywhere at least one turn radius at full roll from the edges, any heading
        start = (rng.uniform(1.0, 98.0), rng.uniform(1.0, 48.0), rng.uniform(-math.pi, math.pi))
        for p in fly(loiter, start, 200):
            assert 0 <= round(p.x) < SHAPE[0] and 0 <= round(p.y) < SHAPE[1], start


def test_it_holds_a_circle_where_one_fits() -> None:
    loiter = SafeLoiter(SHAPE, math.radians(30.0))
    path = fly(loiter, (50.0, 25.0, 0.3), 100)
    assert {p.roll for p in path} == {loiter.loiter_roll}
    xs = [p.x for p in path]
    assert max(xs) - min(xs) == pytest.approx(2 * loiter.radius, abs=0.1)


def test_off_the_map_it_comes_back() -> None:
    loiter = SafeLoiter(SHAPE)
    path = fly(loiter, (-8.0, 25.0, math.pi), 200)
    assert 0 <= round(path[-1].x) < SHAPE[0]


def test_bad_rolls_are_refused() -> None:
    with pytest.raises(ValueError):
        SafeLoiter(SHAPE, loiter_roll=0.0)


def test_a_flight_with_the_fallback_loiters_safely_after_its_plan() -> None:
    clock = ManualClock(T0)
    loiter = SafeLoiter(SHAPE)
    flight = SimFlight(clock, (97.0, 25.0, 0.0), fallback=loiter)  # heading for the east edge
    clock.advance(30.0)
    flight.advance()
    assert flight.left_map_at is None
    assert all(0 <= s.cell[0] < 100 and 0 <= s.cell[1] < 50 for s in flight.trajectory)


def test_successive_plans_fly_back_to_back() -> None:
    """The next round's plan arrives before the current one ends: both are flown whole."""
    clock = ManualClock(T0)
    flight = SimFlight(clock, (50.0, 25.0, 0.0), loiter_roll=0.3)
    start = unix_to_gps(T0 + 0.2)
    flight.apply_plan(Plan(start, 0.2, (0.1,) * 10, 0))
    clock.advance(1.4)  # the first plan is half flown
    flight.apply_plan(Plan(start + 2.0, 0.2, (-0.2,) * 10, 1))
    clock.advance(3.0)
    flight.advance()
    rolls = [round(s.roll, 6) for s in list(flight.trajectory)[1:]]
    assert rolls[:1] == [0.3]
    assert rolls[1:11] == [0.1] * 10
    assert rolls[11:21] == [-0.2] * 10


def test_settled_where_a_loiter_circle_fits_either_way_round() -> None:
    loiter = SafeLoiter(SHAPE)
    assert loiter.settled(50.0, 25.0, 0.0)
    # Heading north by the east edge: the right-hand circle would not fit, the left one does.
    assert loiter.settled(97.0, 25.0, math.pi / 2)
    assert not loiter.settled(98.5, 25.0, math.pi / 2)
    assert not loiter.settled(1.0, 25.0, 0.0)
