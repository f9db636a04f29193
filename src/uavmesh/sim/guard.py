"""The aircraft guards its own geofence: every uplinked plan is checked on board.

The ground plans from poses that are seconds old and its plans cross a lossy radio; nothing
it sends may take the aircraft off the map (as ArduPilot's fence acts on board, not on the
ground station). Before a plan is accepted the aircraft flies it in its head, from its own
current state, with the planner's kinematics: a plan that would leave the map, or end where
no loiter circle fits inside, is cut after its last roll that leaves a loiter (the on-board
:class:`~uavmesh.sim.failsafe.SafeLoiter` then flies); a plan with no such roll is refused,
and one whose start passed more than ``stale_after_s`` ago is dropped. While flying, a
planned roll whose next step would leave the map is replaced by the loiter's (a backstop for
what the model did not foresee: gusts, on hardware).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from uavmesh.plan.aircraft import Aircraft
from uavmesh.sim.failsafe import SafeLoiter

__all__ = ["GuardCounts", "PlanGuard", "Verdict"]


@dataclass
class GuardCounts:
    """What the guard did to the plans it saw."""

    checked: int = 0
    accepted: int = 0
    cut: int = 0
    """Accepted shortened: their tail would have left no loiter inside the map."""
    refused: int = 0
    """Not flown at all: even their first roll left no loiter inside."""
    stale: int = 0
    """Dropped: their start had passed by more than ``stale_after_s``."""
    in_flight: int = 0
    """Steps where a planned roll was replaced by the loiter's while flying."""


@dataclass(frozen=True)
class Verdict:
    """The guard's answer: the rolls to keep (``keep`` of the plan's, 0 = none) and why."""

    keep: int
    reason: str


RollLaw = Callable[[float, Aircraft], "float | None"]
"""The roll the aircraft flies at GPS time ``t`` without the new plan (older plans), or None
where only the loiter flies."""


@dataclass
class PlanGuard:
    """Checks plans against the map (``loiter.map_size``) from the aircraft's own state."""

    loiter: SafeLoiter
    stale_after_s: float
    counts: GuardCounts = field(default_factory=GuardCounts)

    def can_hold(self, a: Aircraft) -> bool:
        """Whether a loiter circle (either way round) fits inside the map from ``a``."""
        return any(self.loiter.circle_fits(*self.loiter.centre(a.x, a.y, a.psi, sign))
                   for sign in (1.0, -1.0))

    def vet(self, rolls: Sequence[float], start: float, plan_dt: float, now: float,
            aircraft: Aircraft, step_s: float, before: RollLaw) -> Verdict:
        """How many of a plan's ``rolls`` (from GPS ``start``, each held ``plan_dt``) to fly,
        flying from ``aircraft`` at GPS ``now`` in steps of ``step_s``; ``before`` gives the
        roll between now and the plan's start. Counts the verdict."""
        self.counts.checked += 1
        verdict = self._verdict(rolls, start, plan_dt, now, aircraft, step_s, before)
        if verdict.reason == "stale":
            self.counts.stale += 1
        elif verdict.keep == 0:
            self.counts.refused += 1
        elif verdict.keep < len(rolls):
            self.counts.cut += 1
        else:
            self.counts.accepted += 1
        return verdict

    def _verdict(self, rolls: Sequence[float], start: float, plan_dt: float, now: float,
                 aircraft: Aircraft, step_s: float, before: RollLaw) -> Verdict:
        end = start + plan_dt * len(rolls)
        if start < now - self.stale_after_s or end <= now:
            return Verdict(0, "stale")
        a = aircraft.copy()
        safe = 0  # rolls flown so far that leave a loiter inside
        t, last = now, 0.0
        while t < end - 1e-9:
            index = int((t - start) / plan_dt + 1e-9) if t >= start else -1
            roll = rolls[index] if index >= 0 else before(t, a)
            if roll is None:
                roll = self.loiter(_Pose(a.x, a.y, a.psi, last))
            last = roll
            a.step(roll, step_s)
            t += step_s
            if not a.on_map(self.loiter.map_size):
                return Verdict(safe, "leaves the map")
            if index >= 0 and self.can_hold(a):
                safe = index + 1
        if safe == len(rolls):
            return Verdict(safe, "ok")
        return Verdict(safe, "ends with no loiter inside")

    def in_flight(self, roll: float, aircraft: Aircraft, step_s: float) -> bool:
        """Whether flying ``roll`` for one step keeps the aircraft on the map; counts a no."""
        x, y, _psi = aircraft.next_pose(roll, step_s)
        nx, ny = self.loiter.map_size
        ok = 0 <= round(x) < nx and 0 <= round(y) < ny
        self.counts.in_flight += int(not ok)
        return ok


@dataclass(frozen=True)
class _Pose:
    x: float
    y: float
    psi: float
    roll: float
