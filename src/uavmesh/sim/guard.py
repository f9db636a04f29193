"""The aircraft guards its own geofence: every uplinked plan is checked on board.

The ground plans from poses that are seconds old and its plans cross a lossy radio; nothing
it sends may take the aircraft off the map (as ArduPilot's fence acts on board, not on the
ground station). Before a plan is accepted the aircraft flies it in its head, from its own
current state, with the planner's kinematics, followed by the on-board loiter
(:class:`~uavmesh.sim.failsafe.SafeLoiter`): a plan after which that flight would leave the
map is cut after its longest prefix that keeps it inside (the loiter then flies on); a plan
with no such prefix is refused,
and one whose start passed more than ``stale_after_s`` ago is dropped. While flying, a
planned roll whose next step would leave the map is replaced by the loiter's (a backstop for
what the model did not foresee: gusts, on hardware).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from uavmesh.plan.aircraft import Aircraft, on_map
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
    tail_steps: int = 30
    """Steps of loiter after a plan that must stay on the map too."""
    counts: GuardCounts = field(default_factory=GuardCounts)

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
        for keep in range(len(rolls), 0, -1):  # the longest safe prefix
            if self._safe(rolls[:keep], start, plan_dt, now, aircraft, step_s, before):
                return Verdict(keep, "ok" if keep == len(rolls) else "cut")
        return Verdict(0, "would leave no loiter inside the map")

    def _safe(self, rolls: Sequence[float], start: float, plan_dt: float, now: float,
              aircraft: Aircraft, step_s: float, before: RollLaw) -> bool:
        """Whether flying ``rolls`` (what comes before them, then the loiter for
        ``tail_steps``) keeps the aircraft on the map all along."""
        end = start + plan_dt * len(rolls)
        a = aircraft.copy()
        t, last, tail = now, 0.0, 0
        while tail < self.tail_steps:
            index = int((t - start) / plan_dt + 1e-9) if t >= start else -1
            roll = rolls[index] if 0 <= index < len(rolls) else None
            if roll is None and t < start:
                roll = before(t, a)
            if roll is None:
                roll = self.loiter(_Pose(a.x, a.y, a.psi, last))
            if t >= end - 1e-9:
                tail += 1
            last = roll
            a.step(roll, step_s)
            t += step_s
            if not a.on_map(self.loiter.map_size):
                return False
        return True

    def in_flight(self, roll: float, aircraft: Aircraft, step_s: float) -> bool:
        """Whether flying ``roll`` for one step keeps the aircraft on the map; counts a no."""
        x, y, _psi = aircraft.next_pose(roll, step_s)
        ok = on_map((round(x), round(y)), self.loiter.map_size)
        self.counts.in_flight += int(not ok)
        return ok


@dataclass(frozen=True)
class _Pose:
    x: float
    y: float
    psi: float
    roll: float
