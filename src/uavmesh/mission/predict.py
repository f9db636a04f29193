"""What the ground knows each aircraft flies, and where that puts it.

The ground planner commanded every roll it sent (:class:`CommandLog`: the plans, and between
them the on-board loiter of :mod:`uavmesh.sim.failsafe`), so from a few received fixes it
can estimate an aircraft's pose without differentiating noisy positions: it flies the
commanded rolls from an unknown pose, which gives the trajectory's shape, and fits that shape
to the fixes by a rigid 2-D alignment (rotation + translation, least squares, closed form).
The roll changes on the aircraft's own step grid, which the fixes' stamps show (each fix is
stamped at the step it reports, as the simulated sensors do).
:func:`estimate_pose` returns the pose at the latest fix; :func:`extrapolate` flies it on to
a plan's start time. Both use the planner's own kinematics (:class:`~uavmesh.plan.Aircraft`).
"""

from __future__ import annotations

import bisect
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from uavmesh.mission.tracks import Fix
from uavmesh.plan.aircraft import Aircraft
from uavmesh.sim import Plan
from uavmesh.sim.failsafe import SafeLoiter

__all__ = ["CommandLog", "Pose", "Step", "estimate_pose", "extrapolate"]

logger = logging.getLogger(__name__)

FIT_WINDOW_S = 2.0
SUSPECT_RMS = 0.15
"""Cells: a fit this poor (GPS noise is 0.05) suggests a plan was lost."""
MAX_FIT_RMS = 0.3
"""Cells: a worse fit means the aircraft did not fly what we think; use the chord instead."""
MIN_SPREAD = 0.2
_EPS = 1e-9
_LOOKUP_EPS = 1e-6
"""Step times are sums of floats: look a roll up just after the step's start."""
_GRID_EPS = 1e-6
KEEP_S = 600.0
"""Plans older than this are forgotten (no fix that old is ever fitted)."""


@dataclass(frozen=True)
class Pose:
    """An aircraft at GPS time ``t``: cells, heading (rad), and the roll it last flew."""

    t: float
    x: float
    y: float
    psi: float
    roll: float = 0.0


@dataclass(frozen=True)
class Step:
    """One predicted step: the pose reached at ``t`` (after flying ``roll``)."""

    t: float
    x: float
    y: float
    psi: float
    roll: float


RollLaw = Callable[[Pose], float]


class CommandLog:
    """The plans sent to one aircraft, and the loiter it flies when none is active."""

    def __init__(self, loiter: SafeLoiter, dt: float, phase: float | None = None) -> None:
        self.loiter = loiter
        self.dt = dt
        self.phase = phase
        """A GPS time at which the aircraft updates its roll (its step grid is ``phase + k dt``);
        None: it updates at the start of every flown interval."""
        self.plans: list[Plan] = []
        """Sorted by start; among equal starts, in the order sent (the newer wins)."""
        self._starts: list[float] = []
        self._longest = 0.0
        self.lost: set[Plan] = set()
        """Plans the fixes show were not flown (lost on the way): the loiter flew instead."""

    def add(self, plan: Plan) -> None:
        """A sent plan (newer plans override older ones from their start, as on board)."""
        keep = bisect.bisect_left(self._starts, plan.start - KEEP_S - self._longest)
        if keep:  # older plans end before anything the fits ever look at
            del self.plans[:keep], self._starts[:keep]
        at = bisect.bisect_right(self._starts, plan.start)
        self.plans.insert(at, plan)
        self._starts.insert(at, plan.start)
        self._longest = max(self._longest, plan.end - plan.start)

    def _started_by(self, t: float) -> int:
        """How many plans start at or before ``t`` (the newest candidates for ``t``)."""
        return bisect.bisect_right(self._starts, t)

    def planned_roll(self, t: float) -> float | None:
        """The roll commanded for GPS time ``t``, or None where no plan (not lost) flies.

        Only plans that started within the longest plan's length before ``t`` can cover it,
        so the lookup costs the same at any point of a mission (it runs on every predicted
        step: a walk over every plan ever sent slowed long missions down).
        """
        for i in range(self._started_by(t) - 1, -1, -1):
            plan = self.plans[i]
            if plan.start < t - self._longest:
                break
            roll = plan.roll_at(t)
            if roll is not None and plan not in self.lost:
                limit = self.loiter.max_roll
                return min(max(float(roll), -limit), limit)
        return None

    def overlapping(self, t0: float, t1: float) -> list[Plan]:
        """The plans (not known lost) flying some time in ``[t0, t1]``, newest first."""
        out = []
        for i in range(self._started_by(t1) - 1, -1, -1):
            plan = self.plans[i]
            if plan.start < t0 - self._longest:
                break
            if plan.end > t0 and plan not in self.lost:
                out.append(plan)
        return out

    def roll_before(self, t: float) -> float:
        """The roll flown just before ``t`` (planned, else the loiter's initial left turn)."""
        roll = self.planned_roll(t - self.dt)
        if roll is not None:
            return roll
        latest = self._latest_ended(t)
        if latest is not None and latest.rolls[-1] < 0:
            return -self.loiter.loiter_roll
        return self.loiter.loiter_roll

    def _latest_ended(self, t: float) -> Plan | None:
        """The last-sent plan (not lost) that ended by ``t``."""
        for i in range(self._started_by(t) - 1, -1, -1):
            plan = self.plans[i]
            if plan.end <= t and plan not in self.lost:
                return plan
        return None

    def loiter_law(self, pose: Pose) -> float:
        """The on-board loiter (geofenced): needs the pose in map coordinates."""
        return self.loiter(pose)

    def steady_law(self, pose: Pose) -> float:
        """The loiter's roll without the geofence: for fitting in a relative frame."""
        return self.loiter.loiter_roll if pose.roll >= 0 else -self.loiter.loiter_roll

    def fly(self, start: Pose, until: float, law: RollLaw | None = None,
            craft: Aircraft | None = None) -> list[Step]:
        """Fly from ``start`` to GPS time ``until``.

        The roll changes only on the aircraft's step grid (``phase + k dt``; without a phase,
        ``start.t + k dt``): there it takes the planned roll, else the loiter ``law``'s. The
        steps end on the grid (the first and last may be shorter).
        """
        law = law or self.loiter_law
        a = craft or Aircraft(start.x, start.y, start.psi)
        origin = start.t if self.phase is None else self.phase
        grid = origin + math.floor((start.t - origin) / self.dt + _GRID_EPS) * self.dt
        pose, out = start, []
        roll = self._decide(grid, pose, law)
        while pose.t < until - _EPS:
            grid_next = grid + self.dt
            t_next = min(grid_next, until)
            a.x, a.y, a.psi = pose.x, pose.y, pose.psi
            a.step(roll, t_next - pose.t)
            pose = Pose(t_next, a.x, a.y, a.psi, roll)
            out.append(Step(pose.t, pose.x, pose.y, pose.psi, roll))
            if t_next >= grid_next - _EPS:
                grid = grid_next
                roll = self._decide(grid, pose, law)
        return out

    def _decide(self, grid: float, pose: Pose, law: RollLaw) -> float:
        roll = self.planned_roll(grid + _LOOKUP_EPS)
        return law(pose) if roll is None else roll


def _relative_track(fixes: Sequence[Fix], log: CommandLog) -> tuple[np.ndarray, list[float]]:
    """Positions at each fix time flying the commanded rolls from (0, 0, 0), and headings."""
    t0 = fixes[0].t
    pose = Pose(t0, 0.0, 0.0, 0.0, log.roll_before(t0))
    points, headings = [(0.0, 0.0)], [0.0]
    for fix in fixes[1:]:
        steps = log.fly(pose, fix.t, log.steady_law)
        if steps:
            s = steps[-1]
            pose = Pose(s.t, s.x, s.y, s.psi, s.roll)
        points.append((pose.x, pose.y))
        headings.append(pose.psi)
    return np.array(points), headings


def _align(model: np.ndarray, seen: np.ndarray) -> tuple[float, np.ndarray, float]:
    """Rotation angle and translation that best map ``model`` points onto ``seen``; RMS."""
    mc, sc = model.mean(axis=0), seen.mean(axis=0)
    a, b = model - mc, seen - sc
    theta = math.atan2(float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])),
                       float(np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])))
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    shift = sc - rot @ mc
    fitted = model @ rot.T + shift
    rms = float(np.sqrt(np.mean(np.sum((fitted - seen) ** 2, axis=1))))
    return theta, shift, rms


_Fit = tuple[np.ndarray, list[float], tuple[float, np.ndarray, float]]


def _find_lost(recent: Sequence[Fix], seen: np.ndarray, log: CommandLog, fit: _Fit) -> _Fit:
    """A poor fit: was a plan of the window lost? Try each without it (newest first) and
    keep it lost when that halves the residual."""
    for plan in log.overlapping(recent[0].t, recent[-1].t):
        log.lost.add(plan)
        model, headings = _relative_track(recent, log)
        aligned = _align(model, seen)
        if aligned[2] < 0.5 * fit[2][2]:
            fit = (model, headings, aligned)
            logger.debug("plan of round %d (GPS %.1f) looks lost: the fixes fit the loiter",
                       plan.round_id, plan.start)
        else:
            log.lost.discard(plan)
    return fit


def estimate_pose(fixes: Sequence[Fix], log: CommandLog,
                  window_s: float = FIT_WINDOW_S) -> Pose | None:
    """The pose at the latest fix, fitted to the fixes of the last ``window_s`` seconds.

    None without a fix; with one fix (or fixes too close together) the heading is unknown
    and taken as 0.
    """
    if not fixes:
        return None
    last = fixes[-1]
    recent = [f for f in fixes if f.t >= last.t - window_s]
    seen = np.array([(f.x, f.y) for f in recent])
    if len(recent) < 2 or float(np.ptp(seen, axis=0).max()) < MIN_SPREAD:
        return Pose(last.t, last.x, last.y, 0.0, log.roll_before(last.t))
    model, headings = _relative_track(recent, log)
    theta, shift, rms = _align(model, seen)
    if rms > SUSPECT_RMS:
        model, headings, (theta, shift, rms) = _find_lost(recent, seen, log,
                                                          (model, headings, (theta, shift, rms)))
    if rms > MAX_FIT_RMS:
        prev = recent[-2]
        psi = math.atan2(last.y - prev.y, last.x - prev.x)
        return Pose(last.t, last.x, last.y, psi, log.roll_before(last.t))
    x, y = (np.array([[math.cos(theta), -math.sin(theta)],
                      [math.sin(theta), math.cos(theta)]]) @ model[-1] + shift)
    psi = (theta + headings[-1] + math.pi) % (2.0 * math.pi) - math.pi
    return Pose(last.t, float(x), float(y), psi, log.roll_before(last.t))


def extrapolate(pose: Pose, until: float, log: CommandLog) -> tuple[Pose, list[Step]]:
    """Fly ``pose`` on to GPS time ``until`` with the commanded rolls; the pose and steps."""
    steps = log.fly(pose, until)
    if not steps:
        return pose, []
    s = steps[-1]
    return Pose(s.t, s.x, s.y, s.psi, s.roll), steps
