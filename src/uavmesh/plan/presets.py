"""The numbers of the exploration POMDP, one frozen :class:`Preset` per variant (docs/planning.md).

========================  =============================  ==================================
quantity                  ``uavmesh`` (default)          ``thesis-2022``
========================  =============================  ==================================
map X x Y (cells)         100 x 50                       50 x 100
wind control points       5 x 3 (1 per 25 cells, +1),    3 x 5, same
                          uniform [-0.5, 0.5], cubic
prior confidence          11 x 6 (1 per 10, +1), cubic,  6 x 11, cubic, clipped to [0, 1]
                          scaled min-max to [0.5, 0.95]
footprint f               0.5 + 0.45 exp(-q/2)           0.95 exp(-q/2)
covariance                diag(20|u|, 20|v|), each variance floored at 0.5 cell²
update                    c <- max(c, f)                 c <- max(c, f)
decay (per step)          c <- 0.5 + (c-0.5)(1-0.003 dt) none
reward                    entropy decrease (nats)        increase of summed confidence
leaving the map           -20, terminated                -20, terminated
time expiry               +20, truncated                 0, truncated
aircraft                  v = 2 cells/s, g = 9.81, dt = 0.2 s, roll in [-40°, 40°]
episode                   100 s = 500 steps
start                     uniform with 10 cells of padding, heading uniform
window                    radius 23 = int(log_0.95(0.05) v dt): 46 x 46 crop, outside = -1
========================  =============================  ==================================

``q = dx² / var_x + dy² / var_y`` with ``(dx, dy)`` the offset in cells from the measured
cell. The footprint is evaluated only within ``cutoff_sigmas`` standard deviations per axis:
beyond that a cell's change is below 1e-13 of the reward's unit (entropy preset: the gain of
raising a cell by < 1e-7 from 0.5 is < 1e-13 nats; confidence preset: < 1e-11).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

from uavmesh.plan.aircraft import MAX_ROLL_DEG
from uavmesh.plan.errors import PresetError

__all__ = ["PRESETS", "THESIS_2022", "UAVMESH", "GainKind", "Preset", "get_preset"]

GainKind = Literal["entropy", "confidence"]


@dataclass(frozen=True)
class Preset:
    """All numbers of one POMDP variant; derive variants with :meth:`replace`."""

    name: str
    map_x: int
    map_y: int
    # world generation
    wind_spacing: int = 25
    wind_amplitude: float = 0.5
    confidence_spacing: int = 10
    confidence_low: float = 0.5
    confidence_high: float = 0.95
    confidence_mode: Literal["scale", "clip"] = "scale"
    # measurement
    footprint_base: float = 0.5
    footprint_amp: float = 0.45
    cov_scale: float = 20.0
    var_floor: float = 0.5
    cutoff_sigmas: float = 5.5
    gain: GainKind = "entropy"
    decay_rate: float = 0.003  # per second
    # rewards
    crash_reward: float = -20.0
    expiry_reward: float = 20.0
    # aircraft and time
    speed: float = 2.0  # cells/s
    gravity: float = 9.81
    dt: float = 0.2
    episode_s: float = 100.0
    max_roll_deg: float = MAX_ROLL_DEG
    start_padding: float = 10.0
    window_radius: int = 23

    def __post_init__(self) -> None:
        if self.map_x < 1 or self.map_y < 1:
            raise PresetError(f"map size must be positive, got {self.map_x} x {self.map_y}")
        if not self.dt > 0 or not self.episode_s > 0:
            raise PresetError("dt and episode_s must be > 0")
        if self.n_steps < 1:
            raise PresetError("an episode must last at least one step")
        if not self.speed > 0:
            raise PresetError("speed must be > 0")
        if not 0 < self.max_roll_deg < 90:
            raise PresetError("max_roll_deg must be in (0, 90)")
        if self.gain not in ("entropy", "confidence"):
            raise PresetError(f"unknown gain kind {self.gain!r}")
        if self.window_radius < 1:
            raise PresetError("window_radius must be >= 1")
        if not 0 <= self.decay_rate * self.dt < 1:
            raise PresetError("decay_rate * dt must be in [0, 1)")
        pad = self.start_padding
        if 2 * pad > self.map_x - 1 or 2 * pad > self.map_y - 1:
            raise PresetError(
                f"start padding {pad} leaves no room on a {self.map_x} x {self.map_y} map"
            )

    @property
    def shape(self) -> tuple[int, int]:
        """Map size ``(X, Y)``."""
        return (self.map_x, self.map_y)

    @property
    def n_steps(self) -> int:
        """Steps per episode: ``round(episode_s / dt)``."""
        return round(self.episode_s / self.dt)

    @property
    def max_roll(self) -> float:
        """Largest roll angle in radians (action +-1)."""
        return math.radians(self.max_roll_deg)

    @property
    def decay_factor(self) -> float:
        """Per-step factor ``1 - decay_rate * dt`` applied to ``c - 0.5``."""
        return 1.0 - self.decay_rate * self.dt

    @property
    def decays(self) -> bool:
        return self.decay_rate > 0.0

    @property
    def window_size(self) -> int:
        """Side of the observation window, ``2 * window_radius``."""
        return 2 * self.window_radius

    def replace(self, **changes: object) -> Preset:
        """A copy with some fields changed (``preset.replace(map_x=60, map_y=40)``)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    @staticmethod
    def window_radius_for(gamma: float, eps: float, speed: float, dt: float) -> int:
        """``int(log_gamma(eps) * v * dt)``: how far the UAV flies before rewards fade to eps."""
        return int(math.log(eps) / math.log(gamma) * speed * dt)


UAVMESH = Preset(name="uavmesh", map_x=100, map_y=50)

THESIS_2022 = Preset(
    name="thesis-2022",
    map_x=50,
    map_y=100,
    confidence_low=0.0,
    confidence_high=1.0,
    confidence_mode="clip",
    footprint_base=0.0,
    footprint_amp=0.95,
    cutoff_sigmas=7.0,
    gain="confidence",
    decay_rate=0.0,
    expiry_reward=0.0,
)

PRESETS: dict[str, Preset] = {p.name: p for p in (UAVMESH, THESIS_2022)}


def get_preset(preset: str | Preset) -> Preset:
    """Look a preset up by name (``"uavmesh"``, ``"thesis-2022"``) or pass one through."""
    if isinstance(preset, Preset):
        return preset
    try:
        return PRESETS[preset]
    except KeyError:
        raise PresetError(
            f"unknown preset {preset!r}; choose one of {', '.join(sorted(PRESETS))}"
        ) from None
