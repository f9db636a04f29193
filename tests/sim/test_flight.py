"""The simulated flight: the planner's aircraft flying loiters and uplinked roll plans."""

from __future__ import annotations

import math

import pytest
from rosbags.typesys.store import Typestore

from uavmesh.clock import ManualClock
from uavmesh.msgs import ROLL_PLAN_TYPE
from uavmesh.plan.aircraft import MAX_ROLL, Aircraft
from uavmesh.sim import Plan, SimFlight
from uavmesh.uav import unix_to_gps
from uavmesh.uav.messages import new_message, time_msg

T0 = 1_700_000_000.0


def test_loiter_matches_the_planner_aircraft() -> None:
    clock = ManualClock(T0)
    flight = SimFlight(clock, (20.0, 20.0, 0.0), loiter_roll=math.radians(20.0))
    reference = Aircraft(20.0, 20.0, 0.0)
    clock.advance(10.0)
    state = flight.state
    for _ in range(50):
        reference.step(math.radians(20.0), 0.2)
    assert (state.x, state.y, state.psi) == pytest.approx(reference.pose, abs=1e-9)
    assert flight.on_map and state.cell == (round(state.x), round(state.y))
    assert len(flight.trajectory) == 51


def test_a_roll_plan_is_flown_from_its_gps_start_time(typestore: Typestore) -> None:
    clock = ManualClock(T0)
    flight = SimFlight(clock, (50.0, 25.0, 0.0), loiter_roll=0.3)
    start = unix_to_gps(T0 + 1.0)
    msg = new_message(typestore, ROLL_PLAN_TYPE, round_id=3, dt=0.2, roll=[-0.5] * 10)
    msg.header.stamp = time_msg(typestore, start)
    flight.apply_plan(msg)
    clock.advance(4.0)
    flight.advance()
    rolls = [round(s.roll, 6) for s in list(flight.trajectory)[1:]]
    assert rolls[:5] == [0.3] * 5  # loiter until the plan starts
    assert rolls[5:15] == [-0.5] * 10  # ten commands of 0.2 s
    assert rolls[15:] == [0.3] * 5  # and loiter again after it
    assert Plan.from_msg(msg).end == pytest.approx(start + 2.0)


def test_rolls_are_clipped_to_the_aircraft_limit() -> None:
    clock = ManualClock(T0)
    flight = SimFlight(clock, (50.0, 25.0, 0.0))
    flight.apply_plan(Plan(unix_to_gps(T0), 0.2, (2.0,) * 10))
    clock.advance(0.4)
    assert flight.state.roll == pytest.approx(MAX_ROLL)
