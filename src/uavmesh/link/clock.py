"""The clock the link sessions run on: any callable returning seconds as a float."""

from __future__ import annotations

from typing import Protocol


class Clock(Protocol):
    """Seconds as a float; ``time.monotonic`` is one. Sessions never read time any other way."""

    def __call__(self) -> float: ...


class ManualClock:
    """A clock that moves only when told to: for tests and simulations."""

    def __init__(self, start: float = 0.0) -> None:
        self.now = float(start)

    def __call__(self) -> float:
        return self.now

    def advance(self, seconds: float) -> float:
        """Move forward by ``seconds`` (never backwards) and return the new time."""
        if seconds < 0:
            raise ValueError(f"a clock does not run backwards ({seconds} s)")
        self.now += seconds
        return self.now

    def __repr__(self) -> str:
        return f"ManualClock({self.now!r})"
