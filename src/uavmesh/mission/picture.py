"""The ground's picture of the mission, built only from the rows the ground station stored.

Rows come from the store's live feed: NavSatFix positions go into each aircraft's
:class:`~uavmesh.mission.tracks.UavTrack`; each Wind sample is located at the aircraft's
position at its sample time (interpolated between the fixes around it; a sample newer than
the last fix waits up to ``hold_s`` for the next one) and applied to the planner's
:class:`~uavmesh.plan.BeliefMap` as a footprint measurement with the measured wind; Gas
samples are located the same way and kept for the plume estimate. The belief decays once per
planner step of mission time (docs/planning.md), the same as the planner's prediction; a
measurement's footprint is applied when it is located (its few steps of age are ignored).
The wind estimate is a GP fitted to the located winds (:func:`uavmesh.plan.fit_wind`).
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from uavmesh.ground.schema import Row
from uavmesh.mission.tracks import GeoFrame, UavTrack
from uavmesh.plan.belief import BeliefMap
from uavmesh.plan.presets import Preset

__all__ = ["FIX_TYPE", "GAS_TYPE", "WIND_TYPE", "GroundPicture", "PictureCounters", "WindSamples"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
FIX_TYPE = "sensor_msgs/msg/NavSatFix"
WIND_TYPE = "environ_msgs/msg/Wind"
GAS_TYPE = "environ_msgs/msg/Gas"
HOLD_S = 2.0


@dataclass
class PictureCounters:
    """What happened to the received rows."""

    fixes: int = 0
    winds: int = 0
    gas: int = 0
    located: int = 0
    unlocated: int = 0
    off_map: int = 0
    ignored: int = 0


@dataclass(frozen=True)
class _Sample:
    t: float
    kind: str
    values: tuple[float, ...]


@dataclass
class _Uav:
    track: UavTrack = field(default_factory=UavTrack)
    pending: deque[_Sample] = field(default_factory=deque)
    last_wind_t: float = -math.inf


@dataclass(frozen=True)
class WindSamples:
    """Located winds to fit the round's wind estimate to, where the planner runs (a worker
    process fits them without holding the radio threads' interpreter)."""

    measurements: FloatArray
    """``(n, 4)`` rows ``(cx, cy, u, v)`` (:meth:`GroundPicture.wind_measurements`)."""
    max_points: int
    noise_std: float

    def fit(self, shape: tuple[int, int]) -> FloatArray:
        """The GP estimate ``(2, X, Y)`` (the same bits wherever BLAS runs on one thread, as
        in the mission's process and its planner's worker)."""
        from uavmesh.plan.wind_estimate import fit_wind

        return fit_wind(self.measurements, shape, max_points=self.max_points,
                        noise=max(self.noise_std**2, 1e-6))


class GroundPicture:
    """Belief map, located winds and gas samples, and the wind estimate, from received rows.

    ``gps0`` is the mission's start (GPS time): the belief's decay counts steps from there.
    Not thread-safe: one thread feeds it (:meth:`add_row`, :meth:`update`).
    """

    def __init__(self, preset: Preset, prior: FloatArray, frame: GeoFrame,
                 hostnames: list[str] | tuple[str, ...], gps0: float, *,
                 hold_s: float = HOLD_S) -> None:
        self.preset = preset
        self.frame = frame
        self.gps0 = gps0
        self.hold_s = hold_s
        self.belief = BeliefMap.from_preset(preset, prior)
        self.unmeasured = BeliefMap.from_preset(preset, prior)
        """The no-flight counterfactual: the prior, decayed as the belief is, never measured."""
        self.initial_entropy = self.belief.entropy()
        self.measured = 0.0
        """Entropy (nats) the applied measurements removed, before any decay."""
        self.uavs: dict[str, _Uav] = {h: _Uav() for h in hostnames}
        self.winds: list[tuple[float, float, float, float, float]] = []
        """Located winds: ``(t, x, y, u, v)``."""
        self._wind_rows = np.zeros((0, 5))
        """:attr:`winds` so far as an array sorted as ``sorted()`` sorts the tuples (kept up to
        date by :meth:`wind_measurements`: a round's new winds only re-sort the recent end)."""
        self.gas: list[tuple[float, float, float, float]] = []
        """Located gas samples: ``(t, x, y, ppm)``."""
        self.counters = PictureCounters()
        self.steps = 0
        self.estimate: FloatArray = np.zeros((2, *preset.shape))
        self.estimate_points = 0

    # -- rows ------------------------------------------------------------------------------------

    def add_row(self, row: Row) -> None:
        """Take one stored row (other types and unknown UAVs are counted and ignored)."""
        uav = self.uavs.get(row.uav)
        f = row.fields
        t = row.t
        if uav is None:
            self.counters.ignored += 1
        elif row.type == FIX_TYPE:
            self._add_fix(uav, t, float(f["latitude"]), float(f["longitude"]))
        elif row.type == WIND_TYPE:
            self.counters.winds += 1
            uav.pending.append(_Sample(t, "wind", (float(f["u"]), float(f["v"]))))
        elif row.type == GAS_TYPE:
            self.counters.gas += 1
            uav.pending.append(_Sample(t, "gas", (float(f["ppm"]),)))
        else:
            self.counters.ignored += 1

    def _add_fix(self, uav: _Uav, t: float, lat: float, lon: float) -> None:
        if not (math.isfinite(lat) and math.isfinite(lon)):
            return
        x, y = self.frame.to_cells(lat, lon)
        uav.track.add(t, x, y)
        self.counters.fixes += 1

    def track(self, hostname: str) -> UavTrack:
        return self.uavs[hostname].track

    def last_wind_time(self, hostname: str) -> float:
        """GPS time of the newest located wind of ``hostname`` (-inf before the first)."""
        return self.uavs[hostname].last_wind_t

    # -- time ------------------------------------------------------------------------------------

    def step_of(self, gps: float) -> int:
        """Planner steps of mission time at GPS time ``gps``."""
        return max(0, math.floor((gps - self.gps0) / self.preset.dt + 1e-9))

    def update(self, now: float) -> int:
        """Decay the belief to ``now`` and apply what can be located; the measurements applied."""
        target = self.step_of(now)
        while self.steps < target:
            self.belief.decay()
            self.unmeasured.decay()
            self.steps += 1
        return sum(self._locate(uav, now) for uav in self.uavs.values())

    def locate_all(self) -> int:
        """Locate every waiting sample now (the mission is over: no fix will come)."""
        return sum(self._locate(uav, math.inf) for uav in self.uavs.values())

    def _locate(self, uav: _Uav, now: float) -> int:
        applied = 0
        keep: deque[_Sample] = deque()
        while uav.pending:
            sample = uav.pending.popleft()
            if not uav.track.covers(sample.t) and now - sample.t < self.hold_s:
                keep.append(sample)
                continue
            pos = uav.track.position_at(sample.t)
            if pos is None:
                self.counters.unlocated += 1
            elif self._apply(uav, sample, pos):
                applied += 1
        uav.pending = keep
        return applied

    def _apply(self, uav: _Uav, sample: _Sample, pos: tuple[float, float]) -> bool:
        x, y = pos
        cx, cy = round(x), round(y)
        nx, ny = self.preset.shape
        if not (0 <= cx < nx and 0 <= cy < ny):
            self.counters.off_map += 1
            return False
        self.counters.located += 1
        if sample.kind == "gas":
            self.gas.append((sample.t, x, y, sample.values[0]))
            return False
        u, v = sample.values
        if not (math.isfinite(u) and math.isfinite(v)):
            return False
        self.measured += self.belief.measure(cx, cy, u, v)
        self.winds.append((sample.t, x, y, u, v))
        uav.last_wind_t = max(uav.last_wind_t, sample.t)
        return True

    # -- estimates -------------------------------------------------------------------------------

    def wind_measurements(self) -> FloatArray:
        """Located winds as ``(n, 4)`` rows ``(cx, cy, u, v)`` in time order (cells rounded)."""
        if not self.winds:
            return np.zeros((0, 4))
        rows = self._wind_rows
        if rows.shape[0] < len(self.winds):
            new = np.array(self.winds[rows.shape[0]:], dtype=np.float64)
            # Rows older than every new one keep their place; the rest is sorted again,
            # by time, ties by x, y, u, v (the order sorted() gives the tuples).
            cut = int(np.searchsorted(rows[:, 0], new[:, 0].min(), side="left"))
            tail = np.concatenate([rows[cut:], new])
            rows = self._wind_rows = np.concatenate([rows[:cut],
                                                     tail[np.lexsort(tail.T[::-1])]])
        arr = rows[:, 1:].copy()
        arr[:, :2] = np.rint(arr[:, :2])
        return arr

    def adopt_wind(self, estimate: FloatArray, points: int) -> None:
        """Take ``estimate``, fitted elsewhere to ``points`` located winds, as the wind
        estimate (the planner fits it: :class:`WindSamples`)."""
        self.estimate = estimate
        self.estimate_points = points

    def refit_wind(self, max_points: int, noise_std: float) -> FloatArray:
        """Fit the wind estimate to the located winds (GP, ``max_points`` at most, measurement
        noise ``noise_std`` cells/s)."""
        samples = self.wind_samples(max_points, noise_std)
        self.adopt_wind(samples.fit(self.preset.shape), int(samples.measurements.shape[0]))
        return self.estimate

    def wind_samples(self, max_points: int, noise_std: float) -> WindSamples:
        """The located winds, to fit the wind estimate to here or where the planner runs."""
        return WindSamples(self.wind_measurements(), max_points, noise_std)

    def entropy_removed(self) -> float:
        """Fraction of the prior's entropy gone from the belief now: the measurements' gains
        net of the decay since the start (negative when the map decayed more than the fleet
        measured, as in ``uavmesh evaluate``)."""
        if self.initial_entropy <= 0:
            return 0.0
        return (self.initial_entropy - self.belief.entropy()) / self.initial_entropy

    def information_gain(self) -> float:
        """Fraction of the prior's entropy the received measurements removed, against the
        same map left unmeasured for as long (the prior decayed to now). Measurements only
        raise confidence and decay shrinks both maps alike, so it is >= 0 by construction."""
        if self.initial_entropy <= 0:
            return 0.0
        gained = self.unmeasured.entropy() - self.belief.entropy()
        return max(0.0, gained) / self.initial_entropy

    def entropy_measured(self) -> float:
        """Fraction of the prior's entropy the received measurements removed, decay aside
        (the sum of their gains: >= 0)."""
        return self.measured / self.initial_entropy if self.initial_entropy > 0 else 0.0

    def gas_array(self) -> FloatArray:
        """Located gas samples as ``(n, 3)`` rows ``(x, y, ppm)``."""
        if not self.gas:
            return np.zeros((0, 3))
        return np.array([(x, y, c) for _t, x, y, c in self.gas], dtype=np.float64)
