"""The on-board guard: no uplinked plan takes the aircraft off the map, whatever it says."""

from __future__ import annotations

import math

import numpy as np

from uavmesh.clock import ManualClock
from uavmesh.plan import Aircraft
from uavmesh.sim import Plan, PlanGuard, SafeLoiter, SimFlight
from uavmesh.sim.guard import GuardCounts, Verdict
from uavmesh.uav.gpstime import unix_to_gps

SHAPE = (100, 50)
T0 = 1_700_000_000.0
DT = 0.2


def guarded_flight(pose: tuple[float, float, float]) -> tuple[SimFlight, ManualClock]:
    clock = ManualClock(T0)
    flight = SimFlight(clock, pose, map_size=SHAPE, dt=DT)
    loiter = SafeLoiter(SHAPE, dt=DT)
    flight.fallback = loiter
    flight.guard = PlanGuard(loiter, stale_after_s=2.0)
    return flight, clock


def on_map(flight: SimFlight) -> bool:
    return all(0 <= round(s.x) < SHAPE[0] and 0 <= round(s.y) < SHAPE[1]
               for s in flight.trajectory)


def test_a_plan_straight_off_the_map_is_cut_and_the_aircraft_loiters_inside() -> None:
    flight, clock = guarded_flight((90.0, 25.0, 0.0))  # 10 cells from the east edge, heading east
    start = unix_to_gps(T0)
    flight.apply_plan(Plan(start, DT, (0.0,) * 60, 1))  # 24 cells straight on: off the map
    assert flight.guard is not None and flight.guard.counts.cut == 1
    clock.advance(60.0)
    flight.advance()
    assert on_map(flight) and flight.left_map_at is None


def test_without_the_guard_the_same_plan_leaves_the_map() -> None:
    """The check above can fail: unguarded, the plan does fly off."""
    clock = ManualClock(T0)
    flight = SimFlight(clock, (90.0, 25.0, 0.0), map_size=SHAPE, dt=DT)
    flight.fallback = SafeLoiter(SHAPE, dt=DT)
    flight.apply_plan(Plan(unix_to_gps(T0), DT, (0.0,) * 60, 1))
    clock.advance(60.0)
    flight.advance()
    assert flight.left_map_at is not None


def test_a_plan_inside_the_map_is_flown_unchanged() -> None:
    flight, clock = guarded_flight((50.0, 25.0, 0.0))
    plan = Plan(unix_to_gps(T0), DT, (0.1,) * 20, 1)
    flight.apply_plan(plan)
    assert flight.guard is not None and flight.guard.counts.accepted == 1
    clock.advance(4.0)
    flight.advance()
    rolls = [round(s.roll, 9) for s in list(flight.trajectory)[1:21]]
    assert rolls == [0.1] * 20


def test_a_plan_whose_start_passed_more_than_a_round_ago_is_dropped() -> None:
    flight, clock = guarded_flight((50.0, 25.0, 0.0))
    clock.advance(10.0)
    flight.apply_plan(Plan(unix_to_gps(T0 + 5.0), DT, (0.5,) * 50, 1))  # started 5 s ago
    assert flight.guard is not None and flight.guard.counts.stale == 1
    clock.advance(2.0)
    flight.advance()
    assert len(flight.trajectory) > 55 and all(s.roll != 0.5 for s in flight.trajectory)


def test_no_random_plan_takes_the_aircraft_off_the_map() -> None:
    rng = np.random.default_rng(11)
    flight, clock = guarded_flight((50.0, 25.0, 0.0))
    for k in range(150):  # 150 rounds of 2 s: random rolls, often towards an edge
        start = unix_to_gps(clock.now()) + rng.uniform(-1.0, 1.0)
        rolls = tuple(rng.uniform(-math.radians(40), math.radians(40), 20) * rng.choice([0, 1]))
        flight.apply_plan(Plan(start, DT, rolls, k))
        clock.advance(2.0)
        flight.advance()
    assert on_map(flight) and flight.left_map_at is None
    counts = flight.guard.counts if flight.guard is not None else None
    assert counts is not None and counts.checked == 150 and counts.cut + counts.refused > 0


def bare_guard() -> PlanGuard:
    return PlanGuard(SafeLoiter(SHAPE, dt=DT), stale_after_s=2.0)


def no_older_plan(_t: float, _a: Aircraft) -> None:
    return None


def test_each_verdict_is_counted_once_per_plan() -> None:
    guard = bare_guard()
    centre, near_edge = Aircraft(50.0, 25.0, 0.0), Aircraft(92.0, 25.0, 0.0)
    for _ in range(2):
        assert guard.vet((0.1,) * 5, 0.0, DT, 0.0, centre, DT, no_older_plan) == Verdict(5, "ok")
        # Two rolls held 2 s each from 8 cells before the east edge: only the first is safe.
        assert guard.vet((0.0, 0.0), 0.0, 2.0, 0.0, near_edge, DT, no_older_plan) == Verdict(
            1, "cut")
        assert guard.vet((0.0,) * 5, 0.0, DT, 0.0, Aircraft(99.0, 25.0, 0.0), DT,
                         no_older_plan) == Verdict(0, "would leave no loiter inside the map")
        assert guard.vet((0.1,) * 5, 0.0, DT, 9.0, centre, DT, no_older_plan) == Verdict(
            0, "stale")
    # One more refusal, so that no two counters end equal by chance.
    assert guard.vet((0.0,), 0.0, DT, 0.0, Aircraft(99.0, 25.0, 0.0), DT, no_older_plan).keep == 0
    assert guard.counts == GuardCounts(checked=9, accepted=2, cut=2, refused=3, stale=2)


def test_staleness_bounds() -> None:
    guard = bare_guard()
    centre = Aircraft(50.0, 25.0, 0.0)
    # Started exactly stale_after_s ago and still running: flown.
    assert guard.vet((0.1,) * 20, 8.0, DT, 10.0, centre, DT, no_older_plan).keep > 0
    # Started 1 s ago, ten rolls of 0.2 s: it ends 1 s from now, so it is not over.
    assert guard.vet((0.1,) * 10, 9.0, DT, 10.0, centre, DT, no_older_plan).keep > 0
    # Ended exactly now: nothing left to fly.
    assert guard.vet((0.1,) * 5, 9.0, DT, 10.0, centre, DT, no_older_plan) == Verdict(0, "stale")


def test_in_flight_backstop_counts_each_step_off_the_map() -> None:
    guard = bare_guard()
    assert guard.in_flight(0.0, Aircraft(50.0, 25.0, 0.0), DT)
    assert not guard.in_flight(0.0, Aircraft(99.4, 25.0, 0.0), DT)
    assert not guard.in_flight(0.0, Aircraft(99.4, 25.0, 0.0), DT)
    assert guard.counts.in_flight == 2
