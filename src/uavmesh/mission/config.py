"""The settings of one mission (:class:`MissionConfig`), validated when built.

Every number a mission uses lives here, so the command line, the tests and a script all build
the same object; a bad value raises :class:`MissionConfigError` naming the setting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

from uavmesh.mission.errors import MissionConfigError
from uavmesh.plan.aircraft import MAX_ROLL_DEG
from uavmesh.plan.registry import DEFAULT_MISSION_POLICY
from uavmesh.uav.config import DEFAULT_ORIGIN

__all__ = ["MAX_SPEED", "MAX_UAVS", "ROUND_STEPS", "MissionConfig", "ViewMode", "speed_label"]

ViewMode = Literal["auto", "tty", "plain", "off"]

ROUND_STEPS = 10
"""Steps of one planning round (H, docs/planning.md); a ``RollPlan`` carries this many rolls."""
MAX_UAVS = 16
MAX_SPEED = 100.0
"""The fastest a mission may run (``--speed max``: as fast as the machine keeps up)."""


def speed_label(speed: float) -> str:
    """``x5`` for a cap of 5, ``--speed max`` for the fastest (as fast as it keeps up)."""
    return "--speed max" if speed >= MAX_SPEED else f"x{speed:g}"


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise MissionConfigError(f"{name} must be a positive number, got {value!r}")


def _non_negative(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0):
        raise MissionConfigError(f"{name} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class MissionConfig:
    """One mission: fleet, duration, clock speed, policy, radio geometry and outputs.

    Times are simulated seconds; ``speed`` is how many simulated seconds pass per second of
    wall time (the radio's modelled delays scale with it). Positions are metres in the map's
    frame (cell ``(0, 0)`` at the origin, 1 cell = 10 m, x east, y north).
    """

    uavs: int = 3
    duration_s: float = 300.0
    speed: float = 5.0
    policy: str = DEFAULT_MISSION_POLICY
    """A policy registered for missions (:mod:`uavmesh.plan.registry`) or a trained policy
    directory."""
    preset: str = "uavmesh"
    relay: bool = False
    seed: int = 1
    out_dir: Path = Path("mission")
    db_url: str | None = None
    realtime: bool = False
    paced: bool = True
    """Slow the clock below ``speed`` while the pipeline falls behind (``mission.pace``);
    False: run at exactly ``speed`` (the delays then describe the host's load)."""
    plan_process: bool = True
    """Plan each round in a worker process (:mod:`.planworker`), so the search does not hold
    the GIL the radio's and the fleet's threads need; False: on the planner thread."""
    processes: bool = False
    """Run the mesh emulator and each aircraft as its own process (``uavmesh mesh``, ``uavmesh
    uav``: :mod:`.procfleet`); False: all of them as threads of the mission's process."""
    # -- radio geometry ------------------------------------------------------------------------
    ground_distance_m: float = 2000.0
    """How far south of the map's southern edge (centre) the ground station stands."""
    altitude_m: float = 100.0
    max_range_m: float = 4000.0
    # -- on-board sensors (Hz) -----------------------------------------------------------------
    gps_hz: float = 2.0
    wind_hz: float = 2.0
    gas_hz: float = 2.0
    pth_hz: float = 0.5
    # -- planning and uplink -------------------------------------------------------------------
    uplink_lead_s: float = 0.6
    """Simulated seconds a plan is sent before it starts (besides the planning time)."""
    plan_copies: int = 2
    """Each plan is sent at most this many times: once, and again while the radio reports it
    undelivered and half its round is still ahead (a lost plan misleads the ground's pose
    estimate of that aircraft until its next fixes; DigiMesh's own retries still lose 1-4 %
    at 2 km)."""
    cut_uplink_at_s: float | None = None
    """Mission time after which the planner sends no more plans (a lost uplink)."""
    loiter_roll_deg: float = 30.0
    """Roll of the on-board loiter flown without a plan (geofenced, see ``failsafe``)."""
    wind_noise: float = 0.02
    """Standard deviation of the wind probe, cells/s: the simulated probe's noise and the
    noise level of the planner's GP wind estimate (exact measurements would make it ring)."""
    wind_points: int = 150
    """Measurements the planner's GP wind estimate uses (O(n^3) per refit)."""
    final_wind_points: int = 300
    """Measurements of the final wind estimate in the report."""
    origin: tuple[float, float, float] = DEFAULT_ORIGIN
    view: ViewMode = "auto"
    sac_policy_dir: Path | None = field(default=None)
    """A trained policy directory for ``sac`` (default: the one shipped for the preset)."""

    def __post_init__(self) -> None:
        if not 1 <= self.uavs <= MAX_UAVS:
            raise MissionConfigError(f"uavs must be in 1..{MAX_UAVS}, got {self.uavs}")
        _positive("duration", self.duration_s)
        if self.duration_s < 5.0:
            raise MissionConfigError(f"duration must be at least 5 s, got {self.duration_s}")
        _positive("speed", self.speed)
        if self.speed > MAX_SPEED:
            raise MissionConfigError(f"speed must be at most {MAX_SPEED:g}, got {self.speed}")
        if self.realtime and self.speed != 1.0:
            raise MissionConfigError("realtime runs at speed 1; do not give another speed")
        self._check_policy()
        self._check_preset()
        self._check_numbers()
        if self.view not in ("auto", "tty", "plain", "off"):
            raise MissionConfigError(f"view must be auto, tty, plain or off, got {self.view!r}")

    def _check_policy(self) -> None:
        from uavmesh.plan.errors import PolicyError
        from uavmesh.plan.registry import resolve_policy

        try:
            resolve_policy(self.policy, mission=True)
        except PolicyError as exc:
            raise MissionConfigError(f"policy: {exc}") from exc

    def _check_preset(self) -> None:
        from uavmesh.plan.presets import PRESETS

        if self.preset not in PRESETS:
            raise MissionConfigError(
                f"preset must be one of {', '.join(sorted(PRESETS))}, got {self.preset!r}"
            )

    def _check_numbers(self) -> None:
        for name in ("gps_hz", "wind_hz", "gas_hz", "pth_hz", "max_range_m", "altitude_m"):
            _positive(name, getattr(self, name))
        for name in ("ground_distance_m", "uplink_lead_s", "wind_noise"):
            _non_negative(name, getattr(self, name))
        if self.cut_uplink_at_s is not None:
            _non_negative("cut_uplink_at", self.cut_uplink_at_s)
        if not 5.0 <= self.loiter_roll_deg <= MAX_ROLL_DEG:
            raise MissionConfigError(
                f"loiter roll must be in [5, {MAX_ROLL_DEG:g}] degrees, got {self.loiter_roll_deg}"
            )
        if not 1 <= self.plan_copies <= 5:
            raise MissionConfigError(f"plan_copies must be in 1..5, got {self.plan_copies}")
        if self.wind_points < 10 or self.final_wind_points < 10:
            raise MissionConfigError("wind_points and final_wind_points must be >= 10")

    # -- derived ---------------------------------------------------------------------------------

    @property
    def hostnames(self) -> tuple[str, ...]:
        return tuple(f"uav{i + 1}" for i in range(self.uavs))

    @property
    def db(self) -> str:
        """The store URL: ``db_url`` or ``sqlite:///<out_dir>/mission.sqlite``."""
        if self.db_url:
            return self.db_url
        return f"sqlite:///{self.out_dir / 'mission.sqlite'}"

    @property
    def flights_dir(self) -> Path:
        return self.out_dir / "flights"

    @property
    def dt(self) -> float:
        """The planner's (and the aircraft's) time step."""
        from uavmesh.plan.presets import get_preset

        return get_preset(self.preset).dt

    @property
    def round_s(self) -> float:
        return ROUND_STEPS * self.dt

    def replace(self, **changes: object) -> MissionConfig:
        """A validated copy with some settings changed."""
        return replace(self, **changes)  # type: ignore[arg-type]
