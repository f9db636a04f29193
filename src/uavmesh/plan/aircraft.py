"""Fixed-wing kinematics of the planner (docs/planning.md): constant speed, roll sets the turn rate.

One step of ``dt`` updates the yaw first, then the position with the new yaw::

    psi += g / v * tan(phi) * dt
    x   += v * cos(psi) * dt
    y   += v * sin(psi) * dt

``psi`` is kept in ``[-pi, pi)``. Positions are in cells; the UAV is in cell
``(rint(x), rint(y))`` (round half to even, as :func:`numpy.rint` and :func:`round`) and has
left an ``X x Y`` map when that cell is outside ``[0, X-1] x [0, Y-1]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["MAX_ROLL", "MAX_ROLL_DEG", "Aircraft", "cell_of", "on_map", "wrap_angle"]

TWO_PI = 2.0 * math.pi
MAX_ROLL_DEG = 40.0
"""The aircraft's roll limit in degrees (docs/planning.md): an action of +-1 is this roll."""
MAX_ROLL = math.radians(MAX_ROLL_DEG)
"""The roll limit in radians."""


def wrap_angle(psi: float) -> float:
    """An angle in ``[-pi, pi)``."""
    return (psi + math.pi) % TWO_PI - math.pi


def cell_of(x: float, y: float) -> tuple[int, int]:
    """The cell ``(rint(x), rint(y))`` a position lies in."""
    return round(x), round(y)


def on_map(cell: tuple[int, int], shape: tuple[int, int]) -> bool:
    """Whether a cell lies on an ``(X, Y)`` map."""
    return 0 <= cell[0] < shape[0] and 0 <= cell[1] < shape[1]


@dataclass
class Aircraft:
    """A fixed-wing UAV's pose ``(x, y, psi)`` and constant speed.

    >>> a = Aircraft(10.0, 20.0, 0.0)
    >>> a.step(math.radians(20), 0.2)
    >>> a.cell
    (10, 20)
    """

    x: float
    y: float
    psi: float
    speed: float = 2.0
    gravity: float = 9.81

    def __post_init__(self) -> None:
        self.x = float(self.x)
        self.y = float(self.y)
        self.psi = wrap_angle(float(self.psi))

    @property
    def pose(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.psi)

    @property
    def cell(self) -> tuple[int, int]:
        return round(self.x), round(self.y)

    def turn_rate(self, roll: float) -> float:
        """Yaw rate ``g / v * tan(roll)`` in rad/s for a roll angle in radians."""
        return self.gravity / self.speed * math.tan(roll)

    def roll_for_turn_rate(self, rate: float) -> float:
        """The roll angle (radians) that gives a yaw rate ``rate`` (rad/s)."""
        return math.atan(rate * self.speed / self.gravity)

    def step(self, roll: float, dt: float) -> None:
        """Fly ``dt`` seconds at roll ``roll`` (radians): yaw first, then position."""
        self.x, self.y, self.psi = self.next_pose(roll, dt)

    def next_pose(self, roll: float, dt: float) -> tuple[float, float, float]:
        """The pose after :meth:`step` without changing this aircraft.

        The arithmetic (``(g / v * dt) * tan(roll)``, ``(v * dt) * cos(psi)``) is the same,
        operation for operation, as :meth:`uavmesh.plan.sim.ExplorationSim.step`'s.
        """
        turn = self.gravity / self.speed * dt
        psi = (self.psi + turn * math.tan(roll) + math.pi) % TWO_PI - math.pi
        dist = self.speed * dt
        return self.x + dist * math.cos(psi), self.y + dist * math.sin(psi), psi

    def on_map(self, shape: tuple[int, int]) -> bool:
        """Whether the aircraft's cell lies on an ``(X, Y)`` map."""
        cx, cy = round(self.x), round(self.y)
        return 0 <= cx < shape[0] and 0 <= cy < shape[1]

    def copy(self) -> Aircraft:
        return Aircraft(self.x, self.y, self.psi, self.speed, self.gravity)
