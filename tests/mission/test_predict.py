"""The command log's lookups: the same answers as a walk over every plan, at any log length."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from uavmesh.mission.predict import CommandLog
from uavmesh.sim.failsafe import SafeLoiter
from uavmesh.sim.flight import Plan

DT = 0.2
LOITER = SafeLoiter((100, 50))


def reference_roll(plans: list[Plan], lost: set[Plan], t: float) -> float | None:
    """The rule: the newest plan (in send order) flying at ``t`` and not lost commands it."""
    for plan in reversed(plans):
        roll = plan.roll_at(t)
        if roll is not None and plan not in lost:
            return max(-LOITER.max_roll, min(LOITER.max_roll, roll))
    return None


plan_specs = st.lists(
    st.tuples(st.floats(0.0, 5.0), st.integers(1, 40), st.floats(-1.0, 1.0), st.booleans()),
    min_size=1, max_size=30)


@settings(max_examples=150, deadline=None)
@given(plan_specs, st.lists(st.floats(-5.0, 200.0), min_size=1, max_size=20))
def test_lookups_match_a_walk_over_every_plan(specs: list[tuple[float, int, float, bool]],
                                              times: list[float]) -> None:
    log = CommandLog(LOITER, DT)
    sent: list[Plan] = []
    start = 0.0
    for k, (gap, steps, roll, lost) in enumerate(specs):
        start += gap  # plans are sent in round order: starts never go back
        plan = Plan(start, DT, tuple(roll * (1 + i % 3) / 3 for i in range(steps)), k)
        log.add(plan)
        sent.append(plan)
        if lost:
            log.lost.add(plan)
    for t in times:
        assert log.planned_roll(t) == reference_roll(sent, log.lost, t)
        expected = [p for p in reversed(sent)
                    if p not in log.lost and p.start <= t + 1.0 and p.end > t]
        assert log.overlapping(t, t + 1.0) == expected


def test_roll_before_a_loiter_follows_the_last_plan_that_ended() -> None:
    log = CommandLog(LOITER, DT)
    log.add(Plan(0.0, DT, (0.3,) * 10, 1))   # ends at 2.0, turning right
    log.add(Plan(2.0, DT, (-0.3,) * 10, 2))  # ends at 4.0, turning left
    assert log.roll_before(10.0) == -LOITER.loiter_roll
    log.lost.add(Plan(2.0, DT, (-0.3,) * 10, 2))
    assert log.roll_before(10.0) == LOITER.loiter_roll
    assert math.isclose(log.roll_before(1.0), 0.3)


def test_old_plans_are_forgotten() -> None:
    log = CommandLog(LOITER, DT)
    for k in range(5000):
        log.add(Plan(2.0 * k, DT, (0.1,) * 10, k))
    assert len(log.plans) < 400  # KEEP_S = 600 s of 2-s rounds, plus one plan
    assert log.planned_roll(2.0 * 4999 + 0.1) == 0.1
