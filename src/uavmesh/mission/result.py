"""What a mission produced: per-aircraft link and plan statistics, the map metrics, files."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from uavmesh.mission.config import MissionConfig, speed_label
from uavmesh.mission.fleet import ReceivedPlan
from uavmesh.plan.aircraft import MAX_ROLL
from uavmesh.sim import FlightState

__all__ = ["MissionResult", "PlanFollowing", "UavSummary", "keep_up_warnings", "plan_following"]


@dataclass(frozen=True)
class PlanFollowing:
    """How one aircraft flew its received plans."""

    steps: int
    """Steps flown in the mission."""
    covered: float
    """Fraction of the steps a received plan covered (the rest: the loiter)."""
    followed: float
    """Fraction of the covered steps flown with exactly the plan's roll."""


@dataclass(frozen=True)
class UavSummary:
    """One aircraft: link (uplink rows), plans, where it flew."""

    uav: str
    packets: int
    drops: int
    drop_rate: float
    delay_mean: float | None
    delay_q1: float | None
    delay_median: float | None
    delay_q3: float | None
    delay_p95: float | None
    plans_sent: int
    plans_received: int | None = None
    plans_late: int | None = None
    geofence_cuts: int = 0
    """Plans the geofence cut short (they would have led off the map)."""
    onboard_cuts: int = 0
    """Plans the aircraft's own guard cut short or refused (they would have led off the map)."""
    onboard_stale: int = 0
    """Plans the aircraft dropped because their start had passed by more than a round."""
    onboard_refused: int = 0
    """Of ``onboard_cuts``, the plans refused whole (not even their first roll was safe)."""
    onboard_backstop: int = 0
    """Steps where the aircraft replaced a planned roll by its loiter's while flying (the next
    step would have left the map: never where the guard's check of the plan holds)."""
    plan_covered: float | None = None
    plan_followed: float | None = None
    off_map_steps: int | None = None
    left_map_at: float | None = None
    """Mission time (s) the aircraft first left the map, None if it never did."""


@dataclass
class MissionResult:
    """Everything :func:`uavmesh.mission.run_mission` reports (``summary.json``)."""

    config: MissionConfig
    out_dir: Path
    wall_s: float
    mission_s: float
    entropy_removed: float
    """Net fraction of the prior's entropy removed by the end (decay included)."""
    entropy_measured: float
    """Fraction the received measurements removed (the sum of their gains, decay aside)."""
    information_gain: float
    wind_rmse: float | None
    wind_measurements: int
    rounds: int
    late_rounds: int
    uavs: list[UavSummary]
    plume: dict[str, Any] = field(default_factory=dict)
    counters: dict[str, int] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)
    interrupted: bool = False
    planner_error: str | None = None
    warnings: list[str] = field(default_factory=list)
    speed_achieved: float | None = None
    """Simulated seconds flown per wall second (the paced clock's average)."""
    pace_slowdowns: int = 0
    """Times the mission slowed its clock because the pipeline fell behind."""
    pace_causes: dict[str, int] = field(default_factory=dict)
    """The slow-downs by the lag signal that caused them (``ground queueing``, ...)."""
    round_wall_s: tuple[float, float] | None = None
    """Wall seconds a planning round took (refresh, plan, send): median and maximum."""
    fleet_error: str | None = None
    """Why the fleet ended the mission early (a child process of ``--processes`` exited)."""
    plan_resends: int = 0
    """Plans sent again after the radio reported them undelivered."""

    def uav(self, name: str) -> UavSummary:
        return next(u for u in self.uavs if u.uav == name)

    def summary(self) -> dict[str, Any]:
        """The JSON object of ``summary.json``."""
        c = self.config
        sent = sum(u.plans_sent for u in self.uavs)
        received = [u.plans_received for u in self.uavs if u.plans_received is not None]
        return {
            "uavs": c.uavs, "duration": c.duration_s, "mission_s": self.mission_s,
            "policy": c.policy, "preset": c.preset, "seed": c.seed, "speed": c.speed,
            "speed_achieved": _finite(self.speed_achieved), "pace_slowdowns": self.pace_slowdowns,
            "pace_causes": dict(self.pace_causes),
            "relay": c.relay, "wall_s": self.wall_s, "entropy_removed": self.entropy_removed,
            "entropy_measured": self.entropy_measured,
            "information_gain": self.information_gain,
            "wind_rmse": _finite(self.wind_rmse), "wind_measurements": self.wind_measurements,
            "rounds": self.rounds, "late_rounds": self.late_rounds,
            "round_wall_s": None if self.round_wall_s is None else
            {"median": self.round_wall_s[0], "max": self.round_wall_s[1]},
            "plans": {"sent": sent, "applied": sum(received) if received else None,
                      "resent": self.plan_resends},
            "plume": self.plume, "counters": self.counters,
            "per_uav": {u.uav: {k: _finite(v) for k, v in asdict(u).items() if k != "uav"}
                        for u in self.uavs},
            "files": {k: str(v) for k, v in self.files.items()},
            "interrupted": self.interrupted, "planner_error": self.planner_error,
            "fleet_error": self.fleet_error, "processes": c.processes,
            "warnings": self.warnings,
        }

    def write_summary(self, path: Path) -> Path:
        path.write_text(json.dumps(self.summary(), indent=2) + "\n")
        return path


SLOW_DELAY_S = 1.0
LATE_FRACTION = 0.1


def keep_up_warnings(uavs: Sequence[UavSummary], speed: float) -> list[str]:
    """What says the machine could not keep up with the mission's clock."""
    out = []
    medians = [u.delay_median for u in uavs if u.delay_median is not None]
    if medians and sorted(medians)[len(medians) // 2] > SLOW_DELAY_S:
        out.append(f"median uplink delay above {SLOW_DELAY_S:g} s at {speed_label(speed)}: the"
                   " mesh could not keep up (queues on board); try a lower --speed")
    received = sum(u.plans_received or 0 for u in uavs)
    late = sum(u.plans_late or 0 for u in uavs)
    if received and late / received > LATE_FRACTION:
        out.append(f"{late} of {received} plans arrived after their start at {speed_label(speed)};"
                   " try a lower --speed")
    return out


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def plan_following(states: Sequence[FlightState], plans: Sequence[ReceivedPlan], dt: float,
                   to_gps: Any, since: float, until: float) -> PlanFollowing:
    """Compare the rolls flown (``states``, system times) with the plans received on board.

    A step starting at system time ``t`` was covered by the newest plan received by ``t``
    whose interval holds ``to_gps(t)``; it followed that plan if it flew its roll.
    """
    steps = covered = followed = 0
    ordered = sorted(plans, key=lambda p: p.arrived)
    for state in states:
        start = state.time - dt
        if not since <= start < until:
            continue
        steps += 1
        roll = _planned(ordered, start, to_gps(start))
        if roll is None:
            continue
        covered += 1
        followed += int(abs(roll - state.roll) < 1e-6)
    return PlanFollowing(steps, covered / steps if steps else 0.0,
                         followed / covered if covered else 0.0)


def _planned(plans: Sequence[ReceivedPlan], system_time: float, gps: float) -> float | None:
    for received in reversed(plans):
        if received.arrived > system_time:
            continue
        roll = received.plan.roll_at(gps)
        if roll is not None:
            return max(-MAX_ROLL, min(MAX_ROLL, roll))
    return None
