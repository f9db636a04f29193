"""The aircraft guards its own geofence: every uplinked plan is checked on board.

The ground plans from poses that are seconds old and its plans cross a lossy radio; nothing
it sends may take the aircraft off the map (as ArduPilot's fence acts on board, not on the
ground station). Before a plan is accepted the aircraft flies it in its head, from its own
current state and roll, step for step as it will really fly it (the flight lays the plan on
its own steps once, and flies exactly those steps with the same roll law), followed by the
on-board loiter (:class:`~uavmesh.sim.failsafe.SafeLoiter`). A plan after which that flight
would leave the map, or not settle on a loiter circle that fits, is cut after its longest
prefix that is safe (the loiter then flies on); a plan with no such prefix is refused, and
one whose start passed more than ``stale_after_s`` ago (or with nothing left to fly) is
dropped. Accepted plans therefore fly as predicted, and the loiter they end in holds on the
map for ever. While flying, a planned roll whose next step would leave the map is replaced by
the loiter's (a backstop for what the model did not foresee: gusts, on hardware).
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from uavmesh.plan.aircraft import Aircraft, on_map
from uavmesh.sim.failsafe import SafeLoiter

__all__ = ["GuardCounts", "PlanGuard", "PlanOnSteps", "RollLaw", "Verdict"]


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
    """Dropped: their start had passed by more than ``stale_after_s``, or no step of them was
    left to fly (they had ended)."""
    in_flight: int = 0
    """Steps where a planned roll was replaced by the loiter's while flying."""


@dataclass(frozen=True)
class Verdict:
    """The guard's answer: the rolls to keep (``keep`` of the plan's, 0 = none) and why."""

    keep: int
    reason: str


RollLaw = Callable[[int, "float | None", Aircraft, float], float]
"""The roll the aircraft flies in step ``k`` given the roll scheduled for it (None: no plan),
its state and the roll it flew last: the flight's own law, so a prediction is exact."""


@dataclass(frozen=True)
class PlanOnSteps:
    """A plan laid on a flight's steps, with what the guard needs to fly it in its head."""

    aircraft: Aircraft
    """The aircraft now (not changed)."""
    roll: float
    """The roll it flew last."""
    step: int
    """The index of the next step it flies."""
    step_s: float
    law: RollLaw
    lead: Sequence[float | None]
    """The rolls older plans schedule for the steps before the plan's first (None: none)."""
    indices: Sequence[int]
    """For each of the plan's steps, from its first on, the index of the roll it flies."""

    def flown(self, keep: int) -> int:
        """How many of the plan's steps fly its first ``keep`` rolls."""
        return bisect.bisect_left(self.indices, keep)


@dataclass
class PlanGuard:
    """Checks plans against the map (``loiter.map_size``) from the aircraft's own state."""

    loiter: SafeLoiter
    stale_after_s: float
    tail_steps: int = 30
    """Steps of loiter after a plan within which the aircraft must settle on a circle that
    fits, on the map all along (a fitting circle then holds for ever)."""
    counts: GuardCounts = field(default_factory=GuardCounts)

    def vet(self, rolls: Sequence[float], start: float, now: float,
            laid: PlanOnSteps) -> Verdict:
        """How many of a plan's ``rolls`` (the first from GPS ``start``) to fly, at GPS
        ``now``; ``laid``: the plan on the flight's steps. Counts the verdict."""
        self.counts.checked += 1
        verdict = self._verdict(rolls, start, now, laid)
        if verdict.reason == "stale":
            self.counts.stale += 1
        elif verdict.keep == 0:
            self.counts.refused += 1
        elif verdict.keep < len(rolls):
            self.counts.cut += 1
        else:
            self.counts.accepted += 1
        return verdict

    def _verdict(self, rolls: Sequence[float], start: float, now: float,
                 laid: PlanOnSteps) -> Verdict:
        indices = laid.indices
        if start < now - self.stale_after_s or not indices:  # or no step of it is left
            return Verdict(0, "stale")
        first = _Imagined(laid.aircraft.copy(), laid.roll, laid.step, laid.law, laid.step_s,
                          self.loiter.map_size)
        for scheduled in laid.lead:
            if not first.fly(scheduled):
                return Verdict(0, _REFUSED)
        # Every prefix flies the same steps up to its end: fly the whole plan once.
        points = [first]
        for index in indices:
            point = points[-1].copy()
            if not point.fly(rolls[index]):
                break
            points.append(point)
        for flown in range(len(points) - 1, 0, -1):  # the longest safe prefix
            ends_a_roll = flown == len(indices) or indices[flown] != indices[flown - 1]
            if ends_a_roll and self._settles(points[flown]):
                keep = len(rolls) if flown == len(indices) else indices[flown]
                return Verdict(keep, "ok" if keep == len(rolls) else "cut")
        return Verdict(0, _REFUSED)

    def _settles(self, point: _Imagined) -> bool:
        """Whether the loiter from ``point`` stays on the map and, within ``tail_steps``, turns
        on a circle that fits."""
        tail = point.copy()
        for _ in range(self.tail_steps):
            if not tail.fly(None):
                return False
        return self.loiter.settled(tail.aircraft.x, tail.aircraft.y, tail.aircraft.psi)

    def keeps_on_map(self, roll: float, aircraft: Aircraft, step_s: float) -> bool:
        """Whether flying ``roll`` for one step keeps the aircraft on the map."""
        x, y, _psi = aircraft.next_pose(roll, step_s)
        return on_map((round(x), round(y)), self.loiter.map_size)


_REFUSED = "would leave no loiter inside the map"


@dataclass
class _Imagined:
    """The aircraft flown in the guard's head, step by step with the flight's law."""

    aircraft: Aircraft
    roll: float
    step: int
    law: RollLaw
    step_s: float
    shape: tuple[int, int]

    def fly(self, scheduled: float | None) -> bool:
        """Fly one step; whether the aircraft is still on the map."""
        self.roll = self.law(self.step, scheduled, self.aircraft, self.roll)
        self.aircraft.step(self.roll, self.step_s)
        self.step += 1
        return self.aircraft.on_map(self.shape)

    def copy(self) -> _Imagined:
        return _Imagined(self.aircraft.copy(), self.roll, self.step, self.law, self.step_s,
                         self.shape)
