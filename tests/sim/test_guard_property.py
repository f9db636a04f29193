"""Property: whatever the ground sends (or fails to send), the guarded aircraft stays on the map.

Random start states (near the edges too, heading out), hostile plans (random rolls, plans that
leave the map, start times past, future or on the step grid, duplicated, out of order), long
silences (lost uplink) and random stepping of the clock (stalls that the flight catches up in
one go, and reads between steps).
"""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uavmesh.clock import ManualClock
from uavmesh.plan.aircraft import MAX_ROLL
from uavmesh.sim import Plan, PlanGuard, SafeLoiter, SimFlight
from uavmesh.uav.gpstime import unix_to_gps

SHAPE = (30, 20)
T0 = 1_700_000_000.0
DT = 0.2
EDGE = 2.5
"""Cells from the edge a start may lie: room for the tightest turn back inside."""

rolls = st.floats(-MAX_ROLL, MAX_ROLL, allow_nan=False)
roll_sequences = st.one_of(
    st.lists(rolls, min_size=1, max_size=40),
    st.tuples(rolls, st.integers(1, 60)).map(lambda rn: [rn[0]] * rn[1]),  # constant: arcs, lines
)
plan_starts = st.one_of(
    st.floats(-3.0, 4.0, allow_nan=False),  # seconds from now: past or future
    st.integers(-10, 15).map(lambda k: k * DT),  # on the step grid: every step at a seam
)
plan_dts = st.sampled_from([DT, 0.4, 1.0])
events = st.lists(
    st.tuples(
        st.one_of(st.floats(0.0, 3.0), st.integers(0, 20).map(lambda k: k * DT),
                  st.floats(5.0, 30.0)),  # clock advance: a read, a stall, a silence
        st.one_of(st.none(), st.tuples(plan_starts, roll_sequences, plan_dts)),
        st.integers(1, 3),  # copies of the plan (duplicates)
    ),
    min_size=1, max_size=12,
)
starts = st.tuples(
    st.floats(EDGE, SHAPE[0] - 1 - EDGE),
    st.floats(EDGE, SHAPE[1] - 1 - EDGE),
    st.floats(-math.pi, math.pi, exclude_max=True),
)


@settings(deadline=None, max_examples=100, suppress_health_check=[HealthCheck.too_slow])
@given(start=starts, history=events)
def test_the_guarded_aircraft_never_leaves_the_map(
    start: tuple[float, float, float],
    history: list[tuple[float, tuple[float, list[float], float] | None, int]],
) -> None:
    clock = ManualClock(T0)
    flight = SimFlight(clock, start, map_size=SHAPE, dt=DT)
    loiter = SafeLoiter(SHAPE, dt=DT)
    flight.fallback = loiter
    flight.guard = PlanGuard(loiter, stale_after_s=2.0)
    sent: list[Plan] = []
    for k, (advance, plan, copies) in enumerate(history):
        clock.advance(advance)
        if plan is not None:
            offset, sequence, plan_dt = plan
            now = unix_to_gps(flight.state.time)
            sent.append(Plan(now + offset, plan_dt, tuple(sequence), k))
            for _ in range(copies):
                flight.apply_plan(sent[-1])
        if len(sent) > 1 and copies == 3:  # an old plan arriving late, out of order
            flight.apply_plan(sent[-2])
        flight.advance()
    clock.advance(20.0)  # and then the uplink is lost
    flight.advance()
    off = [s for s in flight.trajectory if not (0 <= round(s.x) < SHAPE[0]
                                                and 0 <= round(s.y) < SHAPE[1])]
    assert not off, f"left the map at {off[0]}"
