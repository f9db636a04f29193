"""The on-board loiter without a plan (lost uplink): a loiter circle that stays on the map.

An aircraft whose last plan ran out holds a loiter at ``loiter_roll``, turning the way it
already turns, as long as that circle (plus ``margin``) lies inside the map; else the other
way if that circle does; else it steers for the map centre at the largest roll until one
does. The law is a pure function of the flight state, so the ground planner predicts it
exactly (:mod:`uavmesh.mission.predict`) and the simulated flight flies it
(:attr:`uavmesh.sim.SimFlight.fallback`).

Turn radius in the planner's kinematics (docs/planning.md): ``R = v^2 / (g tan(roll))`` in cells
(0.7 cells at 30°), so a loiter needs little room.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from uavmesh.plan.aircraft import MAX_ROLL

if TYPE_CHECKING:
    from uavmesh.plan.presets import Preset

__all__ = ["SafeLoiter"]


class _State(Protocol):
    @property
    def x(self) -> float: ...
    @property
    def y(self) -> float: ...
    @property
    def psi(self) -> float: ...
    @property
    def roll(self) -> float: ...


@dataclass(frozen=True)
class SafeLoiter:
    """The roll (radians) to fly without a plan; ``SafeLoiter(...)(state)``."""

    map_size: tuple[int, int]
    loiter_roll: float = math.radians(30.0)
    max_roll: float = MAX_ROLL
    speed: float = 2.0
    gravity: float = 9.81
    margin: float = 1.5
    dt: float = 0.2

    def __post_init__(self) -> None:
        if not 0.0 < self.loiter_roll <= self.max_roll < math.pi / 2:
            raise ValueError("need 0 < loiter_roll <= max_roll < 90 degrees")

    @classmethod
    def for_preset(cls, preset: Preset, loiter_roll_deg: float = 30.0) -> SafeLoiter:
        """The loiter of an aircraft with the preset's kinematics."""
        return cls(preset.shape, math.radians(loiter_roll_deg), preset.max_roll, preset.speed,
                   preset.gravity, dt=preset.dt)

    @property
    def radius(self) -> float:
        """Radius of the loiter circle, cells."""
        return self.speed**2 / (self.gravity * math.tan(self.loiter_roll))

    def centre(self, x: float, y: float, psi: float, sign: float) -> tuple[float, float]:
        """Centre of the loiter circle turning left (``sign`` +1) or right (-1)."""
        r = self.radius
        return x - sign * r * math.sin(psi), y + sign * r * math.cos(psi)

    def circle_fits(self, cx: float, cy: float) -> bool:
        reach = self.radius + self.margin
        nx, ny = self.map_size
        return reach <= cx <= nx - 1 - reach and reach <= cy <= ny - 1 - reach

    def settled(self, x: float, y: float, psi: float) -> bool:
        """Whether the loiter from this pose flies a circle that fits (either way round): it
        then holds that circle, on the map, for as long as it flies without a plan."""
        return any(self.circle_fits(*self.centre(x, y, psi, sign)) for sign in (1.0, -1.0))

    def __call__(self, state: _State) -> float:
        first = 1.0 if state.roll >= 0 else -1.0
        for sign in (first, -first):
            if self.circle_fits(*self.centre(state.x, state.y, state.psi, sign)):
                return sign * self.loiter_roll
        return self.towards_centre(state.x, state.y, state.psi)

    def towards_centre(self, x: float, y: float, psi: float) -> float:
        """Steer for the map centre: the roll that turns onto it in one step, clipped."""
        nx, ny = self.map_size
        desired = math.atan2((ny - 1) / 2.0 - y, (nx - 1) / 2.0 - x)
        error = (desired - psi + math.pi) % (2.0 * math.pi) - math.pi
        roll = math.atan(error / self.dt * self.speed / self.gravity)
        return max(-self.max_roll, min(self.max_roll, roll))
