"""The on-board guard: no uplinked plan takes the aircraft off the map, whatever it says."""

from __future__ import annotations

import math

import numpy as np

from uavmesh.clock import ManualClock
from uavmesh.plan import Aircraft
from uavmesh.sim import FlightState, Plan, PlanGuard, SafeLoiter, SimFlight
from uavmesh.sim.guard import GuardCounts, PlanOnSteps, RollLaw, Verdict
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


def on_map(flight: SimFlight, shape: tuple[int, int] = SHAPE) -> bool:
    return all(0 <= round(s.x) < shape[0] and 0 <= round(s.y) < shape[1]
               for s in flight.trajectory)


def test_a_plan_straight_off_the_map_is_cut_and_the_aircraft_loiters_inside() -> None:
    flight, clock = guarded_flight((90.0, 25.0, 0.0))  # 10 cells from the east edge, heading east
    start = unix_to_gps(T0)
    flight.apply_plan(Plan(start, DT, (0.0,) * 60, 1))  # 24 cells straight on: off the map
    assert flight.guard is not None and flight.guard.counts.cut == 1
    clock.advance(60.0)
    flight.advance()
    assert on_map(flight) and flight.left_map_at is None
    assert flight.guard.counts.in_flight == 0  # the cut plan flew as checked: no backstop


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


def loiter_law(guard: PlanGuard) -> RollLaw:
    """The law of a guarded flight: the scheduled roll, else the guard's loiter."""

    def law(_step: int, scheduled: float | None, a: Aircraft, last: float) -> float:
        if scheduled is not None:
            return scheduled
        return guard.loiter(FlightState(0.0, a.x, a.y, a.psi, last))

    return law


def laid(guard: PlanGuard, aircraft: Aircraft, n_rolls: int, start: float, plan_dt: float,
         now: float, roll: float = 0.0) -> PlanOnSteps:
    """A plan of ``n_rolls`` on steps of ``DT`` from GPS ``now``, no older plan."""
    times = [now + k * DT for k in range(round((start + n_rolls * plan_dt - now) / DT) + 1)]
    lead = [None for t in times if t < start]
    indices = [int((t - start) / plan_dt) for t in times if start <= t < start + n_rolls * plan_dt]
    return PlanOnSteps(aircraft, roll, 0, DT, loiter_law(guard), lead, indices)


def vet(guard: PlanGuard, rolls: tuple[float, ...], start: float, plan_dt: float, now: float,
        aircraft: Aircraft) -> Verdict:
    return guard.vet(rolls, start, now, laid(guard, aircraft, len(rolls), start, plan_dt, now))


def test_each_verdict_is_counted_once_per_plan() -> None:
    guard = bare_guard()
    centre, near_edge = Aircraft(50.0, 25.0, 0.0), Aircraft(92.0, 25.0, 0.0)
    for _ in range(2):
        assert vet(guard, (0.1,) * 5, 0.0, DT, 0.0, centre) == Verdict(5, "ok")
        # Two rolls held 2 s each from 8 cells before the east edge: only the first is safe.
        assert vet(guard, (0.0, 0.0), 0.0, 2.0, 0.0, near_edge) == Verdict(1, "cut")
        assert vet(guard, (0.0,) * 5, 0.0, DT, 0.0, Aircraft(99.0, 25.0, 0.0)) == Verdict(
            0, "would leave no loiter inside the map")
        assert vet(guard, (0.1,) * 5, 0.0, DT, 9.0, centre) == Verdict(0, "stale")
    # One more refusal, so that no two counters end equal by chance.
    assert vet(guard, (0.0,), 0.0, DT, 0.0, Aircraft(99.0, 25.0, 0.0)).keep == 0
    assert guard.counts == GuardCounts(checked=9, accepted=2, cut=2, refused=3, stale=2,
                                       in_flight=0)


def test_staleness_bounds() -> None:
    guard = bare_guard()
    centre = Aircraft(50.0, 25.0, 0.0)
    # Started exactly stale_after_s ago and still running: flown.
    assert vet(guard, (0.1,) * 20, 8.0, DT, 10.0, centre).keep > 0
    # Started 1 s ago, ten rolls of 0.2 s: it ends 1 s from now, so it is not over.
    assert vet(guard, (0.1,) * 10, 9.0, DT, 10.0, centre).keep > 0
    # Ended exactly now: nothing left to fly.
    assert vet(guard, (0.1,) * 5, 9.0, DT, 10.0, centre) == Verdict(0, "stale")


def test_the_backstop_sees_one_step_ahead() -> None:
    guard = bare_guard()
    assert guard.keeps_on_map(0.0, Aircraft(50.0, 25.0, 0.0), DT)
    assert not guard.keeps_on_map(0.0, Aircraft(99.4, 25.0, 0.0), DT)


def fly_history(shape: tuple[int, int], pose: tuple[float, float, float],
                history: list[tuple[float, float, tuple[float, ...], float]]) -> SimFlight:
    """Per event: advance the clock, then send a plan from ``offset`` s after the aircraft's
    time; at the end 20 s without a plan."""
    clock = ManualClock(T0)
    flight = SimFlight(clock, pose, map_size=shape, dt=DT)
    loiter = SafeLoiter(shape, dt=DT)
    flight.fallback = loiter
    flight.guard = PlanGuard(loiter, stale_after_s=2.0)
    for k, (advance, offset, rolls, plan_dt) in enumerate(history):
        clock.advance(advance)
        flight.apply_plan(Plan(unix_to_gps(flight.state.time) + offset, plan_dt, rolls, k))
    clock.advance(20.0)
    flight.advance()
    return flight


def test_a_plan_that_arrives_during_a_right_hand_loiter_is_checked_from_that_loiter() -> None:
    """Found by the property test: the guard imagined the steps before the plan's start
    loitering left (it started from roll 0), the aircraft loitered right, and the plan then
    flew it off the south edge."""
    flight = fly_history((30, 20), (3.0, 3.0, 0.0), [
        (1.763, 0.0371, (0.0,) * 3, 0.4),
        (11.0, 0.0371, (-0.125,) * 4, 1.0),  # the first has ended: the aircraft loiters right
    ])
    assert flight.trajectory[63].roll < 0  # it did loiter right when the plan came
    assert on_map(flight, (30, 20)) and flight.left_map_at is None


def test_a_plan_starting_on_a_step_flies_from_the_step_the_guard_checked() -> None:
    """Found by the property test: a plan starting exactly at a step's time (to rounding) was
    checked as starting at that step and flown from the next one."""
    flight = fly_history((30, 20), (6.0, 15.0, 0.0), [
        (3.0, 0.0, (0.0,) * 3, DT), (6.4375, 0.0, (-0.375,), DT), (1.5, 0.0, (0.0,) * 2, DT),
        (25.5, DT, (0.0, 0.0), 1.0),
    ])
    assert on_map(flight, (30, 20)) and flight.left_map_at is None


MAX = math.radians(40)


def test_an_older_plan_that_leaves_the_map_before_the_new_one_starts_refuses_it() -> None:
    guard = bare_guard()
    steps = PlanOnSteps(Aircraft(97.0, 25.0, 0.0), 0.0, 0, DT, loiter_law(guard),
                        [0.0] * 10, [0] * 5)  # 2 s straight east first: off the map
    assert guard.vet((0.5,), 2.0, 0.0, steps) == Verdict(0, "would leave no loiter inside the map")
    assert guard.counts.refused == 1


def test_a_cut_may_keep_a_single_step() -> None:
    assert vet(bare_guard(), (0.0,) * 5, 0.0, DT, 0.0, Aircraft(98.5, 25.0, 0.0)) == Verdict(
        1, "cut")


def test_a_cut_ends_where_a_roll_ends_never_inside_one() -> None:
    """Half-way into the second roll (a hard turn) the loiter could take over, but the plan can
    only be cut between rolls: after the first (straight at the edge) it cannot."""
    assert vet(bare_guard(), (0.0, MAX, 0.0), 0.0, 1.0, 0.0, Aircraft(97.5, 25.0, 0.0)) == Verdict(
        0, "would leave no loiter inside the map")


def test_the_guard_asks_the_flights_law_for_each_step_in_turn() -> None:
    guard = bare_guard()
    asked: list[int] = []
    loiter = loiter_law(guard)

    def law(step: int, scheduled: float | None, a: Aircraft, last: float) -> float:
        asked.append(step)
        return loiter(step, scheduled, a, last)

    guard.vet((0.1,) * 3, 1.0, 0.0, PlanOnSteps(Aircraft(50.0, 25.0, 0.0), 0.0, 7, DT, law,
                                                [None] * 2, [0, 1, 2]))
    # Each prefix's tail starts where the plan's flight left it: steps 7-11, then tails.
    assert asked[:5] == [7, 8, 9, 10, 11] and asked[5:7] == [12, 13]


def test_the_loiter_after_a_plan_must_settle_within_tail_steps() -> None:
    """With a loiter that fits only far from the south edge, a plan ending near it heading
    south needs that many steps of loiter to turn and reach where a circle fits: 30 (the
    default tail) from 4.4 cells in, 31 from 4.0."""
    loiter = SafeLoiter(SHAPE, margin=14.0, dt=DT)
    law = loiter_law(PlanGuard(loiter, 2.0))

    def keep(y: float, **tail: int) -> int:
        steps = PlanOnSteps(Aircraft(50.0, y, -math.pi / 2), 0.0, 0, DT, law, [], [0])
        return PlanGuard(loiter, stale_after_s=2.0, **tail).vet((0.0,), 0.0, 0.0, steps).keep

    assert (keep(4.4), keep(4.0)) == (1, 0)
    assert (keep(4.4, tail_steps=29), keep(4.4, tail_steps=31), keep(4.0, tail_steps=31)) == (
        0, 1, 1)


def test_a_plan_with_a_non_finite_time_or_roll_is_ignored() -> None:
    flight, clock = guarded_flight((50.0, 25.0, 0.0))
    start = unix_to_gps(T0)
    for plan in (Plan(start, DT, (0.1, math.nan), 1), Plan(math.inf, DT, (0.1,), 2),
                 Plan(start, math.inf, (0.1,), 3)):
        flight.apply_plan(plan)
    assert flight.guard is not None and flight.guard.counts.checked == 0
    assert flight.plans_received == 0
    clock.advance(2.0)
    assert all(s.roll != 0.1 for s in flight.trajectory)


def test_the_backstop_replaces_a_roll_the_guard_did_not_check_and_counts_it() -> None:
    """A plan accepted before the guard was on (so never checked) heads off the map: the
    backstop flies the loiter's roll instead in the step that would step off, and counts it
    (one step ahead is too late to turn from a straight run at the edge: hence the check of
    the plan before it flies)."""
    clock = ManualClock(T0)
    flight = SimFlight(clock, (95.0, 25.0, 0.0), map_size=SHAPE, dt=DT)
    loiter = SafeLoiter(SHAPE, dt=DT)
    flight.fallback = loiter
    flight.apply_plan(Plan(unix_to_gps(T0), DT, (0.0,) * 60, 1))  # straight east: off the map
    flight.guard = PlanGuard(loiter, stale_after_s=2.0)
    clock.advance(2.2)  # at x = 99.4: the next straight step would end in cell 100
    flight.advance()
    assert flight.guard.counts.in_flight == 0
    clock.advance(DT)
    flight.advance()
    assert flight.guard.counts.in_flight == 1 and flight.trajectory[-1].roll != 0.0


def test_a_plan_is_laid_from_the_first_step_at_or_after_its_start_whatever_the_clock_rate(
) -> None:
    for rate in (0.995, 1.0, 1.005):
        clock = ManualClock(T0)
        flight = SimFlight(clock, (50.0, 25.0, 0.0), map_size=SHAPE, dt=DT,
                           gps_time=lambda t, r=rate: unix_to_gps(T0) + r * (t - T0))
        start = unix_to_gps(T0) + 200.1  # ~1000 steps on, ~5 steps off by the rate
        flight.apply_plan(Plan(start, DT, (0.3,) * 5, 1))
        clock.advance(210.0)
        flight.advance()
        gps = [unix_to_gps(T0) + rate * (s.time - DT - T0) for s in flight.trajectory]
        flown = [k for k, s in enumerate(flight.trajectory) if s.roll == 0.3]
        # Each step flies the roll planned at the GPS time it begins: 4 to 5 steps of 0.3.
        assert flown == [k for k, g in enumerate(gps) if start <= g < start + 5 * DT], rate
        assert gps[flown[0] - 1] < start
