"""The live terminal view: a fleet table and the mission's progress.

On a terminal the view redraws in place (ANSI cursor movement) a few times a second;
otherwise (a pipe, a CI log) it prints one progress line every ``plain_interval_s`` seconds.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TextIO

from uavmesh.mission.config import ViewMode

__all__ = ["FleetLine", "LiveView", "ViewState"]

PLAIN_INTERVAL_S = 5.0
TTY_INTERVAL_S = 0.25


@dataclass(frozen=True)
class FleetLine:
    """One aircraft in the table."""

    uav: str
    last_seen_s: float | None
    packets: int
    drops: int
    delay_p50: float | None
    delay_p95: float | None
    plan_round: int | None
    plans: int
    x: float | None = None
    y: float | None = None
    status: str = ""


@dataclass(frozen=True)
class ViewState:
    """What the view shows at one moment."""

    t: float
    duration: float
    wall_s: float
    policy: str
    rounds: int
    entropy_removed: float | None
    wind_rmse: float | None
    fleet: Sequence[FleetLine]
    speed: float | None = None
    information_gain: float | None = None
    """The clock's rate now (the mission slows it when the machine falls behind)."""


def _ms(value: float | None) -> str:
    return "-" if value is None else f"{value * 1e3:.0f}"


def _num(value: float | None, fmt: str) -> str:
    return "-" if value is None or value != value else format(value, fmt)


def progress_line(s: ViewState) -> str:
    pct = 100.0 * min(1.0, s.t / s.duration) if s.duration else 100.0
    packets = sum(f.packets for f in s.fleet)
    drops = sum(f.drops for f in s.fleet)
    gain = "-" if s.information_gain is None else f"{100 * s.information_gain:.1f}%"
    return (f"t {s.t:6.1f}/{s.duration:.0f} s ({pct:3.0f}%)  wall {s.wall_s:5.1f} s  "
            f"x{_num(s.speed, '.1f')}  "
            f"{s.policy} round {s.rounds}  rows {packets}  drops {drops}  "
            f"information gain {gain}  wind RMSE {_num(s.wind_rmse, '.3f')}")


def table_lines(s: ViewState) -> list[str]:
    lines = [f"{'uav':<8} {'seen':>6} {'packets':>8} {'drops':>6} {'p50 ms':>7} {'p95 ms':>7}"
             f" {'plan':>5} {'plans':>6} {'x':>6} {'y':>6}  status"]
    for f in s.fleet:
        seen = "-" if f.last_seen_s is None else f"{f.last_seen_s:.1f}s"
        plan = "-" if f.plan_round is None else str(f.plan_round)
        lines.append(
            f"{f.uav:<8} {seen:>6} {f.packets:>8} {f.drops:>6} {_ms(f.delay_p50):>7}"
            f" {_ms(f.delay_p95):>7} {plan:>5} {f.plans:>6} {_num(f.x, '.1f'):>6}"
            f" {_num(f.y, '.1f'):>6}  {f.status}"
        )
    return lines


class LiveView:
    """Shows :class:`ViewState` snapshots on ``stream`` (mode ``auto``: redraw on a TTY)."""

    def __init__(self, stream: TextIO | None = None, mode: ViewMode = "auto",
                 plain_interval_s: float = PLAIN_INTERVAL_S) -> None:
        self.stream = stream if stream is not None else sys.stdout
        if mode == "auto":
            mode = "tty" if self.stream.isatty() else "plain"
        self.mode = mode
        self.plain_interval_s = plain_interval_s
        self._drawn = 0
        self._last = -float("inf")

    @property
    def interval(self) -> float:
        return TTY_INTERVAL_S if self.mode == "tty" else self.plain_interval_s

    def show(self, state: ViewState, *, force: bool = False) -> None:
        now = time.monotonic()
        if self.mode == "off" or (not force and now - self._last < self.interval):
            return
        self._last = now
        if self.mode == "tty":
            self._redraw([progress_line(state), *table_lines(state)])
        else:
            self.stream.write(progress_line(state) + "\n")
            self.stream.flush()

    def _redraw(self, lines: list[str]) -> None:
        out = []
        if self._drawn:
            out.append(f"\x1b[{self._drawn}F")
        out.extend("\x1b[2K" + line + "\n" for line in lines)
        self.stream.write("".join(out))
        self.stream.flush()
        self._drawn = len(lines)

    def final(self, state: ViewState) -> None:
        """The last state: the full table, whatever the mode (except ``off``)."""
        if self.mode == "off":
            return
        if self.mode == "tty":
            self._redraw([progress_line(state), *table_lines(state)])
        else:
            lines = [progress_line(state), *table_lines(state)]
            self.stream.write("\n".join(lines) + "\n")
            self.stream.flush()
