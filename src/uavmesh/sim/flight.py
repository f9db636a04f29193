"""A simulated flight: the Dubins aircraft of the planner, flown on the node's clock.

The aircraft model is :class:`uavmesh.plan.aircraft.Aircraft` (the planner's own kinematics,
so a plan flies as the planner predicted it). Without a plan the aircraft holds a fixed
loiter roll, or flies the roll its :attr:`SimFlight.fallback` picks from its state (a mission
sets a geofenced loiter). Uplinked
``uavmesh_msgs/msg/RollPlan`` messages (``header.stamp``: GPS time at which ``roll[0]``
starts; each roll held ``dt`` seconds) replace the loiter while they last; a newer plan
overrides an older one from its start on. A plan is laid on the flight's own steps once, on
receipt (each step flies the roll planned at the GPS time it begins), and those steps are
what flies: the on-board guard (:attr:`SimFlight.guard`) checks exactly them, with the same
roll law, from the aircraft's state and roll at receipt.

Positions are map cells (1 cell = 10 m), ``x`` east and ``y`` north; :attr:`SimFlight.cell`
is the cell the aircraft is in. The flight advances lazily to the clock's time in fixed steps
of ``dt`` whenever it is read, so sensors and the lock-step runner see the same trajectory.
"""

from __future__ import annotations

import logging
import math
import threading
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavmesh.clock import Clock
from uavmesh.msgs import ROLL_PLAN_TYPE
from uavmesh.plan.aircraft import MAX_ROLL, Aircraft
from uavmesh.sim.guard import PlanGuard, PlanOnSteps
from uavmesh.uav.bus import Bus, BusMessage, Subscription
from uavmesh.uav.gpstime import unix_to_gps
from uavmesh.uav.messages import time_seconds
from uavmesh.world.sensors import CELL_M

__all__ = ["FlightState", "Plan", "SimFlight"]

log = logging.getLogger(__name__)

_TIME_EPS = 1e-6
"""Seconds of slack when comparing step times (Unix-epoch floats carry ~2e-7 s of rounding)."""


@dataclass(frozen=True)
class FlightState:
    """The aircraft at system time ``time``: cells, heading (rad), roll (rad)."""

    time: float
    x: float
    y: float
    psi: float
    roll: float

    @property
    def cell(self) -> tuple[int, int]:
        return round(self.x), round(self.y)

    @property
    def position_m(self) -> tuple[float, float]:
        """Metres east and north of the map origin."""
        return self.x * CELL_M, self.y * CELL_M


@dataclass(frozen=True)
class Plan:
    """Roll commands from GPS time ``start``, each held ``dt`` seconds."""

    start: float
    dt: float
    rolls: tuple[float, ...]
    round_id: int = 0

    @property
    def end(self) -> float:
        return self.start + self.dt * len(self.rolls)

    def index_at(self, gps_time: float) -> int | None:
        """The index of the roll flying at ``gps_time`` (None: before or after the plan)."""
        if not self.start <= gps_time < self.end:
            return None
        return min(int((gps_time - self.start) / self.dt), len(self.rolls) - 1)

    def roll_at(self, gps_time: float) -> float | None:
        index = self.index_at(gps_time)
        return None if index is None else self.rolls[index]

    @classmethod
    def from_msg(cls, msg: Any) -> Plan:
        """From a ``uavmesh_msgs/msg/RollPlan``."""
        rolls = tuple(float(r) for r in np.asarray(msg.roll, dtype=np.float64))
        return cls(time_seconds(msg.header.stamp), float(msg.dt), rolls, int(msg.round_id))


class SimFlight:
    """One simulated aircraft flying on ``clock``. Thread-safe."""

    def __init__(
        self,
        clock: Clock,
        start: Sequence[float] = (20.0, 20.0, 0.0),
        *,
        dt: float = 0.2,
        loiter_roll: float = math.radians(20.0),
        map_size: tuple[int, int] = (100, 50),
        speed: float = 2.0,
        gravity: float = 9.81,
        gps_time: Callable[[float], float] = unix_to_gps,
        history: int = 100_000,
        fallback: Callable[[FlightState], float] | None = None,
    ) -> None:
        if not dt > 0:
            raise ValueError("the flight's time step must be > 0")
        self.clock = clock
        self.dt = dt
        self.loiter_roll = float(np.clip(loiter_roll, -MAX_ROLL, MAX_ROLL))
        self.map_size = map_size
        self.gps_time = gps_time
        self.fallback = fallback
        """Roll (radians) when no plan is active, from the current state; None: ``loiter_roll``."""
        self.guard: PlanGuard | None = None
        """Checks every plan against the map before and while it flies (None: no checks)."""
        self.aircraft = Aircraft(float(start[0]), float(start[1]), float(start[2]), speed, gravity)
        self._t0 = clock.now()
        self._steps = 0
        self._time = self._t0
        self._roll = self.loiter_roll
        self._schedule: dict[int, float] = {}
        """Planned roll of each step to come, by step index (steps begin at ``t0 + k dt``)."""
        self._lock = threading.RLock()
        self._subscription: Subscription | None = None
        self.trajectory: deque[FlightState] = deque(maxlen=history)
        self.plans_received = 0
        self.left_map_at: float | None = None
        self.trajectory.append(self._state())

    # -- plans ---------------------------------------------------------------------------------

    def apply_plan(self, plan: Plan | Any) -> None:
        """Fly ``plan`` (a :class:`Plan` or a ``RollPlan`` message) from its start time."""
        if not isinstance(plan, Plan):
            plan = Plan.from_msg(plan)
        if not plan.rolls or not plan.dt > 0:
            log.warning("ignoring an empty roll plan (round %d)", plan.round_id)
            return
        if not all(math.isfinite(v) for v in (plan.start, plan.dt, *plan.rolls)):
            log.warning("ignoring a roll plan with a non-finite time or roll (round %d)",
                        plan.round_id)
            return
        with self._lock:
            self.advance()
            self.plans_received += 1
            first, laid = self._lay(plan)
            indices = self._guarded(plan, first, laid)
            if indices is None:
                return
            # A newer plan overrides older ones from its start on: they never fly again after
            # (older plans keep the steps before it: the next round's plan arrives before the
            # current one ends).
            for step in [k for k in self._schedule if k >= first]:
                del self._schedule[step]
            for offset, index in enumerate(indices):
                self._schedule[first + offset] = plan.rolls[index]
        log.debug(
            "plan of round %d: %d rolls from GPS %.3f", plan.round_id, len(plan.rolls), plan.start
        )

    def attach(self, bus: Bus) -> None:
        """Fly every ``RollPlan`` published on ``bus`` (whatever its topic)."""

        def on_plan(message: BusMessage) -> None:
            self.apply_plan(message.msg)

        self._subscription = bus.subscribe(None, on_plan, ROLL_PLAN_TYPE)

    def detach(self) -> None:
        if self._subscription is not None:
            self._subscription.close()
            self._subscription = None

    def _gps_of_step(self, step: int) -> float:
        """GPS time at which step ``step`` begins."""
        return self.gps_time(self._t0 + step * self.dt)

    def _lay(self, plan: Plan) -> tuple[int, list[int]]:
        """The plan on this flight's steps, once (a later change of the GPS time fit does not
        move it, so it flies as the guard checked it): the first step from now on that begins
        at or after the plan's start, and for each step from there on, while the plan lasts,
        the index of the roll it flies."""
        now = self._gps_of_step(self._steps)
        step = self._steps + max(0, math.floor((plan.start - now) / self.dt) - 1)
        while step > self._steps and self._gps_of_step(step - 1) >= plan.start:
            step -= 1
        while self._gps_of_step(step) < plan.start:
            step += 1
        first, indices = step, []
        while (index := plan.index_at(self._gps_of_step(step))) is not None:
            indices.append(index)
            step += 1
        return first, indices

    def _guarded(self, plan: Plan, first: int, indices: list[int]) -> list[int] | None:
        """The plan's steps as the guard lets them fly (maybe cut short), or None: not at all."""
        if self.guard is None:
            return indices
        lead = [self._schedule.get(k) for k in range(self._steps, first)]
        laid = PlanOnSteps(self.aircraft, self._roll, self._steps, self.dt, self._law, lead,
                           indices)
        verdict = self.guard.vet(plan.rolls, plan.start, self._gps_of_step(self._steps), laid)
        if verdict.keep == len(plan.rolls):
            return indices
        log.info("plan of round %d: %s; %s", plan.round_id, verdict.reason,
                 f"flying {verdict.keep} of its {len(plan.rolls)} rolls" if verdict.keep
                 else "not flown")
        return indices[:laid.flown(verdict.keep)] if verdict.keep else None

    def _law(self, step: int, scheduled: float | None, aircraft: Aircraft, last: float) -> float:
        """The roll flown in ``step`` (see :data:`uavmesh.sim.guard.RollLaw`), backstop aside."""
        if scheduled is not None:
            return float(np.clip(scheduled, -MAX_ROLL, MAX_ROLL))
        return self._unplanned(step, aircraft, last)

    def _unplanned(self, step: int, aircraft: Aircraft, last: float) -> float:
        if self.fallback is None:
            return self.loiter_roll
        a = aircraft
        state = FlightState(self._t0 + step * self.dt, a.x, a.y, a.psi, last)
        return float(np.clip(self.fallback(state), -MAX_ROLL, MAX_ROLL))

    # -- flying ------------------------------------------------------------------------------

    def advance(self, until: float | None = None) -> FlightState:
        """Fly up to ``until`` (default: the clock's now) in steps of ``dt``; the current state."""
        target = self.clock.now() if until is None else until
        with self._lock:
            while self._t0 + (self._steps + 1) * self.dt <= target + _TIME_EPS:
                self._step()
            return self._state()

    def _step(self) -> None:
        scheduled = self._schedule.pop(self._steps, None)
        roll = self._law(self._steps, scheduled, self.aircraft, self._roll)
        if (scheduled is not None and self.guard is not None
                and not self.guard.keeps_on_map(roll, self.aircraft, self.dt)):
            # Never where the guard's prediction holds (it flies this law): a backstop.
            self.guard.counts.in_flight += 1
            roll = self._unplanned(self._steps, self.aircraft, self._roll)
        self._roll = roll
        self.aircraft.step(self._roll, self.dt)
        self._steps += 1
        self._time = self._t0 + self._steps * self.dt
        state = self._state()
        self.trajectory.append(state)
        if self.left_map_at is None and not self.aircraft.on_map(self.map_size):
            self.left_map_at = self._time
            log.warning(
                "simulated aircraft left the %dx%d map at cell %s", *self.map_size, state.cell
            )

    def _state(self) -> FlightState:
        a = self.aircraft
        return FlightState(self._time, a.x, a.y, a.psi, self._roll)

    @property
    def state(self) -> FlightState:
        """The state at the clock's now (flying there first)."""
        return self.advance()

    @property
    def cell(self) -> tuple[int, int]:
        return self.state.cell

    @property
    def on_map(self) -> bool:
        return self.aircraft.on_map(self.map_size)

