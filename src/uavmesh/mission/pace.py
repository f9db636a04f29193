"""The mission's pace: simulated time runs as fast as the machine keeps up, never faster.

A mission's simulated clock runs ``speed`` times faster than real time, but one process
carries the emulated mesh, every aircraft, the station and the planner: on a loaded machine
the pipeline falls behind, samples queue on board and their simulated delays describe the
host rather than the radio. The :class:`Pacer` measures the lag in simulated seconds (the
oldest sample waiting on board, the planner's late rounds) and lowers the clock's rate while
the system is behind, raising it again, up to ``speed``, once it has caught up (as congestion
control does: cut hard; grow gently near the rate that last fell behind, fast away from it,
as TCP's slow start does before the first loss and CUBIC does far from the last one -- a
start-up that fell behind at x0.9 says nothing about x5 once it is over).

Where a part of the pipeline can say outright how fast it can go -- the planner knows how
long its rounds take, so the highest rate at which one still fits its round -- that rate is a
*ceiling*: the clock runs at most there, instead of growing past it until the lag shows and
then being cut hard.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Protocol

__all__ = ["LagSignals", "PaceConfig", "PaceSample", "Pacer", "planner_lag"]


class RateClock(Protocol):
    rate: float

    def now(self) -> float: ...

    def set_rate(self, rate: float) -> None: ...


@dataclass(frozen=True)
class PaceConfig:
    """How the pace follows the lag (simulated seconds unless named ``_wall``)."""

    max_rate: float
    """The fastest the mission may run (``--speed``)."""
    min_rate: float = 0.25
    behind_s: float = 0.6
    """A lag above this slows the clock down."""
    caught_up_s: float = 0.3
    """A lag below this lets it speed up again."""
    slow_factor: float = 0.6
    speed_up_factor: float = 1.15
    start_factor: float = 1.5
    """The growth per look away from the rate that last fell behind (before any slow-down: a
    slow start, as TCP's, from ``initial_rate`` up to what the machine carries in a few
    looks); ``speed_up_factor`` near it, from ``slow_factor`` to ``start_factor`` times it."""
    period_wall_s: float = 0.25
    """Wall seconds between two looks at the lag."""
    recovery_s: float = 1.0
    """Simulated seconds after a slow-down in which a lag holds the rate instead of cutting it
    again: a backlog drains in simulated time whatever the rate, so at a low rate the same
    lag was seen look after look and cut the clock to its floor (one cut per lag, as TCP
    cuts once per window, not once per lost packet)."""
    initial_rate: float | None = None
    """The rate to start at (a slow start, growing to ``max_rate`` if the machine keeps up);
    None: ``max_rate``."""

    def __post_init__(self) -> None:
        if not 0 < self.min_rate <= self.max_rate:
            raise ValueError(f"pace needs 0 < min_rate <= max_rate, got {self.min_rate}, "
                             f"{self.max_rate}")
        if not 0 <= self.caught_up_s < self.behind_s:
            raise ValueError("pace needs 0 <= caught_up_s < behind_s")
        if self.recovery_s < 0:
            raise ValueError("pace needs recovery_s >= 0")
        if not (0 < self.slow_factor < 1 < self.speed_up_factor <= self.start_factor):
            raise ValueError("pace needs slow_factor in (0, 1) and 1 < speed_up_factor <= "
                             "start_factor")

    @property
    def start_rate(self) -> float:
        rate = self.max_rate if self.initial_rate is None else self.initial_rate
        return min(self.max_rate, max(self.min_rate, rate))

    @property
    def fixed(self) -> bool:
        return self.min_rate == self.max_rate


@dataclass(frozen=True)
class PaceSample:
    """The clock's rate from wall time ``wall`` (since the pacer started), and the lag seen."""

    wall: float
    sim: float
    rate: float
    lag: float


class LagSignals:
    """Named lag signals (simulated seconds behind each); calling it gives the largest and
    remembers which one it was (:attr:`worst`), so a slow-down can be put down to its cause."""

    def __init__(self, signals: Mapping[str, Callable[[], float]]) -> None:
        self.signals = dict(signals)
        self.worst: str | None = None

    def __call__(self) -> float:
        values = {name: signal() for name, signal in self.signals.items()}
        self.worst = max(values, key=values.__getitem__, default=None)
        return values[self.worst] if self.worst is not None else 0.0


@dataclass
class Pacer:
    """Adjusts ``clock``'s rate from ``lag()`` (seconds behind; the largest of the signals).

    Call :meth:`update` often (the mission's flight loop does); it acts at most every
    ``period_wall_s``. ``slowed`` counts the times it had to slow down; with
    :class:`LagSignals` as ``lag``, ``slowed_by`` counts them per signal. ``ceilings``: named
    rates the clock never runs above, each given ``caught_up_s`` (the lag it may have there)
    at every look; holding the rate under one is not a slow-down.
    """

    clock: RateClock
    config: PaceConfig
    lag: Callable[[], float]
    ceilings: Mapping[str, Callable[[float], float]] = field(default_factory=dict)
    history: list[PaceSample] = field(default_factory=list)
    slowed: int = 0
    slowed_by: collections.Counter[str] = field(default_factory=collections.Counter)
    _wall0: float = 0.0
    _sim0: float | None = None
    _last: float = float("-inf")
    _peak: float | None = None
    """The rate at the last slow-down (None before the first)."""
    _cut_at: float = float("-inf")
    """Simulated time of the last slow-down."""
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self) -> None:
        if self.clock.rate != self.config.start_rate:
            self.clock.set_rate(self.config.start_rate)

    def update(self) -> float:
        """Look at the lag (when due) and set the rate; returns the rate."""
        wall = time.monotonic()
        with self._lock:
            if self._sim0 is None:
                self._wall0, self._sim0 = wall, self.clock.now()
            if wall - self._last < self.config.period_wall_s:
                return self.clock.rate
            self._last = wall
            lag = self.lag()
            sim = self.clock.now()
            rate = self._next_rate(self.clock.rate, lag, recovering=sim - self._cut_at
                                   < self.config.recovery_s)
            if rate < self.clock.rate:
                self._peak, self._cut_at = self.clock.rate, sim
                self.slowed += 1
                self.slowed_by[getattr(self.lag, "worst", None) or "lag"] += 1
            for ceiling in self.ceilings.values():
                rate = min(rate, max(self.config.min_rate, ceiling(self.config.caught_up_s)))
            if rate != self.clock.rate:
                self.clock.set_rate(rate)
            self.history.append(PaceSample(wall - self._wall0, self.clock.now() - self._sim0,
                                           rate, lag))
            return rate

    def _next_rate(self, rate: float, lag: float, *, recovering: bool = False) -> float:
        c = self.config
        if lag > c.behind_s:
            return rate if recovering else max(c.min_rate, rate * c.slow_factor)
        if lag < c.caught_up_s:
            return min(c.max_rate, rate * self._growth(rate))
        return rate

    def _growth(self, rate: float) -> float:
        """Gentle near the rate that last fell behind, fast away from it."""
        c, peak = self.config, self._peak
        near = peak is not None and c.slow_factor * peak <= rate < c.start_factor * peak
        return c.speed_up_factor if near else c.start_factor

    def achieved(self) -> float | None:
        """Simulated seconds per wall second since the first update; None before."""
        with self._lock:
            if self._sim0 is None:
                return None
            wall = time.monotonic() - self._wall0
            return (self.clock.now() - self._sim0) / wall if wall > 0 else None


def planner_lag(late_rounds: Callable[[], int], round_s: float) -> Callable[[], float]:
    """A lag signal from the planner: a new late round counts as a whole round behind."""
    seen = [late_rounds()]

    def lag() -> float:
        now = late_rounds()
        behind = round_s if now > seen[0] else 0.0
        seen[0] = now
        return behind

    return lag
