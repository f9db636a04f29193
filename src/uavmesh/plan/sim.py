"""The exploration world: one or more UAVs over one shared belief map (docs/planning.md).

:class:`ExplorationSim` is the single source of the POMDP's dynamics; the Gymnasium env
(:mod:`uavmesh.plan.env`), the PettingZoo env (:mod:`uavmesh.plan.multi`), the baselines
and the evaluation all drive it. One :meth:`~ExplorationSim.step`:

1. every live UAV moves (yaw first, then position) with its roll action;
2. the whole map decays once (if the preset decays);
3. every live UAV, in index order, measures in its new cell with the true wind there
   (at the new time) -- or, if that cell is off the map, crashes: reward ``crash_reward``
   (-20), removed from the flight, no measurement;
4. when the episode's time is up (``n_steps`` steps), every UAV still flying gets
   ``expiry_reward`` (+20 in ``uavmesh``, 0 in ``thesis-2022``) and the episode is over.

A UAV's reward is its own measurement's gain (UAVs measuring later in the same step see
the earlier ones' updates, so overlapping footprints are not counted twice) plus those
terminal terms.

Observations (per UAV): ``{"image": (3, H, W) float32, "vector": (5,) float32}``. The image
holds wind u, wind v (clipped to [-1, 1]) and confidence, either over a window of
``2r x 2r`` cells -- map cells ``cx - r .. cx + r - 1`` by ``cy - r .. cy + r - 1``, so the
UAV's cell is at index ``(r, r)`` -- with -1 where the window is off the map, or over the
whole map (``H, W = X, Y``; axis 1 is x, axis 2 is y). The vector is
``(x / X, y / Y, cos psi, sin psi, t / T)``.

A turn-taking planner can plan on a prediction: :meth:`ExplorationSim.copy` gives an
independent world (belief, aircraft, clock; wind shared read-only) to step ahead on, and
:meth:`~ExplorationSim.observe` builds a UAV's observation on any belief map.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavmesh.plan.aircraft import Aircraft
from uavmesh.plan.belief import BeliefMap
from uavmesh.plan.errors import EpisodeOverError, StateError
from uavmesh.plan.presets import Preset
from uavmesh.world.fields import WindField, cubic_interpolate, random_confidence, random_wind

__all__ = ["VECTOR_SIZE", "ExplorationSim", "Measurement", "Observation", "StepOutcome"]

Observation = dict[str, NDArray[np.float32]]
VECTOR_SIZE = 5
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, slots=True)
class Measurement:
    """One measurement: step, UAV index, cell, true wind there."""

    step: int
    uav: int
    cx: int
    cy: int
    u: float
    v: float


@dataclass(slots=True)
class StepOutcome:
    """What one :meth:`ExplorationSim.step` did, per UAV (index = UAV)."""

    rewards: list[float]
    gains: list[float]
    crashed: list[bool]
    cells: list[tuple[int, int]]
    active: list[bool]  # flew this step (alive before it)
    expired: bool  # the episode's time ran out with this step
    done: bool = field(default=False)  # no UAV flies any more (all crashed or time out)


class ExplorationSim:
    """``n_uavs`` fixed-wing UAVs exploring one shared :class:`BeliefMap`.

    ``window`` picks the observation image (window or whole map); ``wind_period_s`` makes
    the wind time-varying (key frames that far apart); ``record`` keeps every measurement
    in :attr:`measurements` (the evaluation fits its wind estimate to them).

    Usage::

        sim = ExplorationSim(UAVMESH, n_uavs=2)
        sim.reset(np.random.default_rng(0))
        while not sim.done:
            out = sim.step([0.1, -0.3])       # roll actions in [-1, 1]; None for a crashed UAV
        obs = sim.observe(0)
    """

    def __init__(
        self,
        preset: Preset,
        n_uavs: int = 1,
        *,
        window: bool = True,
        wind_period_s: float | None = None,
        record: bool = False,
    ) -> None:
        if n_uavs < 1:
            raise StateError(f"need at least one UAV, got {n_uavs}")
        self.preset = preset
        self.n_uavs = int(n_uavs)
        self.window = bool(window)
        self.wind_period_s = wind_period_s
        self.record = record
        nx, ny = preset.shape
        r = preset.window_radius
        self._r = r
        self._pad = r + 1  # so a UAV one cell off the map still gets a window
        self.image_shape: tuple[int, int, int] = (3, 2 * r, 2 * r) if window else (3, nx, ny)
        self._dt = preset.dt
        self._speed = preset.speed
        self._turn = preset.gravity / preset.speed * preset.dt
        self._max_roll = preset.max_roll
        self._n_steps = preset.n_steps
        self._inv_t = 1.0 / preset.episode_s
        self._inv_x = 1.0 / nx
        self._inv_y = 1.0 / ny
        self._nx = nx
        self._ny = ny
        self._dist = preset.speed * preset.dt
        self._varying = False
        self.steps = 0
        self.wind: WindField | None = None
        self.belief: BeliefMap | None = None
        self.aircraft: list[Aircraft] = []
        self.alive: list[bool] = []
        self.measurements: list[Measurement] = []
        self.initial_entropy = 0.0
        self.initial_confidence: NDArray[np.float64] | None = None
        self._wind_grid: NDArray[np.float64] = np.zeros((2, nx, ny))
        # Channels u, v, c of the window image, padded with -1 around the map; u, v are
        # loaded with the wind, c is refreshed from the belief around a UAV when it observes.
        self._stack_pad: NDArray[np.float32] = np.full(
            (3, nx + 2 * self._pad, ny + 2 * self._pad), -1.0, dtype=np.float32
        )
        self._wind32: NDArray[np.float32] = np.zeros((2, nx, ny), dtype=np.float32)
        self._wind_t = 0.0
        self._done = True

    # -- reset ----------------------------------------------------------------------------

    def reset(
        self,
        rng: np.random.Generator,
        *,
        wind: ArrayLike | WindField | None = None,
        confidence: ArrayLike | None = None,
        poses: Sequence[Sequence[float] | None] | None = None,
    ) -> None:
        """Start an episode: draw the world from ``rng``, then apply any given state.

        The draws always happen, in this order -- wind control values, confidence control
        values, then each UAV's start ``(x, y, psi)`` -- so the same generator state gives
        the same maps and the same first starts whatever is replaced or however many UAVs
        fly. ``wind`` is a ``(2, X, Y)`` array (or a :class:`WindField`), ``confidence`` an
        ``(X, Y)`` array in ``[footprint_base, 1]``, ``poses`` one ``(x, y, psi)`` (or None
        to keep the drawn one) per UAV.
        """
        p = self.preset
        shape = p.shape
        frames = 1
        if self.wind_period_s is not None:
            frames = math.ceil(p.episode_s / self.wind_period_s) + 1
        wind_ctrl = random_wind(
            rng, shape, spacing=p.wind_spacing, amplitude=p.wind_amplitude, frames=frames
        )
        conf = random_confidence(
            rng,
            shape,
            spacing=p.confidence_spacing,
            low=p.confidence_low,
            high=p.confidence_high,
            mode=p.confidence_mode,
        )
        pad = p.start_padding
        drawn: list[tuple[float, float, float]] = []
        for _ in range(self.n_uavs):
            x = float(rng.uniform(pad, shape[0] - 1 - pad))
            y = float(rng.uniform(pad, shape[1] - 1 - pad))
            psi = float(rng.uniform(-math.pi, math.pi))
            drawn.append((x, y, psi))

        if wind is None:
            self.wind = WindField(
                cubic_interpolate(wind_ctrl, shape),
                period_s=self.wind_period_s if frames > 1 else None,
                control=wind_ctrl,
            )
        elif isinstance(wind, WindField):
            if wind.shape != shape:
                raise StateError(f"wind field is {wind.shape}, the map is {shape}")
            self.wind = wind
        else:
            arr = np.asarray(wind, dtype=np.float64)
            if arr.shape != (2, *shape):
                raise StateError(f"wind must be (2, {shape[0]}, {shape[1]}), got {arr.shape}")
            self.wind = WindField.from_grid(arr)
        if confidence is not None:
            conf = np.asarray(confidence, dtype=np.float64)
            if conf.shape != shape:
                raise StateError(f"confidence must be {shape}, got {conf.shape}")
        self.belief = BeliefMap.from_preset(p, conf)
        if poses is not None:
            if len(poses) != self.n_uavs:
                raise StateError(f"{len(poses)} poses given for {self.n_uavs} UAVs")
            for i, pose in enumerate(poses):
                if pose is not None:
                    vals = tuple(float(v) for v in pose)
                    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
                        raise StateError(f"a pose is three finite numbers (x, y, psi), got {pose}")
                    drawn[i] = (vals[0], vals[1], vals[2])
        self.aircraft = [Aircraft(x, y, psi, p.speed, p.gravity) for x, y, psi in drawn]
        for i, a in enumerate(self.aircraft):
            if not a.on_map(shape):
                raise StateError(f"UAV {i} starts off the map at ({a.x}, {a.y})")
        self.alive = [True] * self.n_uavs
        self.steps = 0
        self.measurements = []
        self.initial_confidence = self.belief.confidence.copy()
        self.initial_entropy = self.belief.entropy()
        self._varying = self.wind.time_varying
        self._load_wind(0.0, force=True)
        self._done = False

    def _load_wind(self, t: float, *, force: bool = False) -> None:
        assert self.wind is not None
        if not force and not self.wind.time_varying:
            return
        grid = self.wind.grid(t)
        self._wind_grid = grid
        np.clip(grid, -1.0, 1.0, out=self._wind32, casting="same_kind")
        pad = self._pad
        nx, ny = self.preset.shape
        self._stack_pad[0:2, pad : pad + nx, pad : pad + ny] = self._wind32
        self._wind_t = t

    # -- state ----------------------------------------------------------------------------

    @property
    def t(self) -> float:
        """Mission time in seconds (``steps * dt``)."""
        return self.steps * self._dt

    @property
    def done(self) -> bool:
        """Whether the episode is over (time up, or no UAV flies)."""
        return self._done

    @property
    def expired(self) -> bool:
        return self.steps >= self._n_steps

    @property
    def wind_grid(self) -> NDArray[np.float64]:
        """The true wind ``(2, X, Y)`` at the current time."""
        return self._wind_grid

    def decay_world(self, factor: float) -> None:
        """Scale the whole world once: confidence towards the footprint base, wind, by ``factor``.

        The thesis author's *evaluation* decay (``--eval-decay``; never part of a step):
        ``c <- base + (c - base) * factor`` -- ``c * factor`` in ``thesis-2022`` -- and
        ``(u, v) <- (u, v) * factor``. A static wind only.
        """
        if not 0.0 < factor <= 1.0:
            raise StateError(f"a decay factor is in (0, 1], got {factor}")
        assert self.belief is not None and self.wind is not None, "reset() first"
        if self.wind.time_varying:
            raise StateError("the evaluation decay scales a static wind only")
        base = self.preset.footprint_base
        c = self.belief.confidence
        self.belief.set_confidence((c - base) * factor + base)
        self.wind = WindField.from_grid(self._wind_grid * factor)
        self._load_wind(self.t, force=True)

    def live_uavs(self) -> list[int]:
        return [i for i, a in enumerate(self.alive) if a]

    def copy(self) -> ExplorationSim:
        """An independent copy to plan ahead on (wind shared, everything else copied)."""
        new = ExplorationSim.__new__(ExplorationSim)
        new.__dict__.update(self.__dict__)
        if self.belief is not None:
            new.belief = self.belief.copy()
        new.aircraft = [a.copy() for a in self.aircraft]
        new.alive = list(self.alive)
        new.measurements = list(self.measurements)
        new._stack_pad = self._stack_pad.copy()
        new._wind32 = self._wind32.copy()
        return new

    # -- observation ----------------------------------------------------------------------

    def observe(self, i: int, belief: BeliefMap | None = None) -> Observation:
        """UAV ``i``'s observation (fresh arrays) on ``belief`` (default: the shared map)."""
        b = self.belief if belief is None else belief
        assert b is not None, "reset() first"
        a = self.aircraft[i]
        c = b.confidence
        if self.window:
            r = self._r
            pad = self._pad
            cx = round(a.x)
            cy = round(a.y)
            nx, ny = c.shape
            xs0 = cx - r if cx > r else 0
            xs1 = cx + r if cx + r < nx else nx
            ys0 = cy - r if cy > r else 0
            ys1 = cy + r if cy + r < ny else ny
            stack = self._stack_pad
            if xs1 > xs0 and ys1 > ys0:
                stack[2, xs0 + pad : xs1 + pad, ys0 + pad : ys1 + pad] = c[xs0:xs1, ys0:ys1]
            image = stack[:, cx - r + pad : cx + r + pad, cy - r + pad : cy + r + pad].copy()
        else:
            image = np.empty(self.image_shape, dtype=np.float32)
            image[0:2] = self._wind32
            image[2] = c
        vector = np.array(
            (
                a.x * self._inv_x,
                a.y * self._inv_y,
                math.cos(a.psi),
                math.sin(a.psi),
                self.steps * self._dt * self._inv_t,
            ),
            dtype=np.float32,
        )
        return {"image": image, "vector": vector}

    # -- dynamics -------------------------------------------------------------------------

    def _fly(self, i: int, act: object) -> None:
        """Move UAV ``i`` one step with roll action ``act`` (clipped to [-1, 1])."""
        if act is None:
            raise StateError(f"UAV {i} flies and needs an action")
        a = act if type(act) is float else float(np.asarray(act).reshape(-1)[0])
        if a > 1.0:
            a = 1.0
        elif a < -1.0:
            a = -1.0
        elif a != a:
            raise StateError(f"UAV {i}'s action is NaN")
        ac = self.aircraft[i]
        psi = (ac.psi + self._turn * math.tan(a * self._max_roll) + math.pi) % TWO_PI - math.pi
        ac.psi = psi
        dist = self._dist
        ac.x += dist * math.cos(psi)
        ac.y += dist * math.sin(psi)

    def _advance_clock(self) -> None:
        self.steps += 1
        assert self.belief is not None
        self.belief.decay()
        if self._varying:
            self._load_wind(self.steps * self._dt)

    def _land(self, i: int) -> tuple[float, tuple[int, int], bool]:
        """Measure for UAV ``i`` in its cell (or crash it): ``(gain or penalty, cell, crashed)``."""
        ac = self.aircraft[i]
        cx = round(ac.x)
        cy = round(ac.y)
        if 0 <= cx < self._nx and 0 <= cy < self._ny:
            grid = self._wind_grid
            u = float(grid[0, cx, cy])
            v = float(grid[1, cx, cy])
            assert self.belief is not None
            g = self.belief.measure(cx, cy, u, v)
            if self.record:
                self.measurements.append(Measurement(self.steps, i, cx, cy, u, v))
            return g, (cx, cy), False
        self.alive[i] = False
        return self.preset.crash_reward, (cx, cy), True

    def step_one(self, action: object) -> tuple[float, float, bool, tuple[int, int], bool]:
        """:meth:`step` for a one-UAV world: ``(reward, gain, crashed, cell, expired)``."""
        if self._done:
            raise EpisodeOverError("the episode is over; call reset()")
        if self.n_uavs != 1:
            raise StateError("step_one() is for a one-UAV world; use step()")
        self._fly(0, action)
        self._advance_clock()
        value, cell, crashed = self._land(0)
        gain = 0.0 if crashed else value
        reward = value
        expired = self.steps >= self._n_steps
        if expired and not crashed:
            reward += self.preset.expiry_reward
        self._done = expired or crashed
        return reward, gain, crashed, cell, expired

    def step_alone(self, i: int, action: object) -> tuple[int, int, float, float] | None:
        """Advance UAV ``i`` alone one step (the others hold still), for planning on a copy.

        Same dynamics as :meth:`step` (fly, clock and decay, measure); returns the measurement
        ``(cx, cy, u, v)``, or None when the UAV left the map. No terminal rewards.
        """
        self._fly(i, action)
        self._advance_clock()
        _value, (cx, cy), crashed = self._land(i)
        if crashed:
            return None
        grid = self._wind_grid
        return cx, cy, float(grid[0, cx, cy]), float(grid[1, cx, cy])

    def step(self, actions: Sequence[object]) -> StepOutcome:
        """Advance every live UAV one ``dt`` with its roll action in [-1, 1] (clipped).

        ``actions[i]`` is ignored (may be None) for a UAV that no longer flies.
        """
        if self._done:
            raise EpisodeOverError("the episode is over; call reset()")
        n = self.n_uavs
        if len(actions) != n:
            raise StateError(f"{len(actions)} actions for {n} UAVs")
        alive = self.alive
        active = list(alive)
        for i in range(n):
            if alive[i]:
                self._fly(i, actions[i])
        self._advance_clock()
        rewards = [0.0] * n
        gains = [0.0] * n
        crashed = [False] * n
        cells: list[tuple[int, int]] = [(0, 0)] * n
        for i in range(n):
            if not active[i]:
                ac = self.aircraft[i]
                cells[i] = (round(ac.x), round(ac.y))
                continue
            value, cells[i], crashed[i] = self._land(i)
            rewards[i] = value
            if not crashed[i]:
                gains[i] = value
        expired = self.steps >= self._n_steps
        if expired:
            bonus = self.preset.expiry_reward
            for i in range(n):
                if alive[i]:
                    rewards[i] += bonus
        done = expired or not any(alive)
        self._done = done
        return StepOutcome(rewards, gains, crashed, cells, active, expired, done)

    def candidate_rewards(self, i: int, actions: Sequence[float]) -> list[float]:
        """UAV ``i``'s immediate reward for each roll action if it stepped now.

        Exactly what :meth:`step` would give UAV ``i`` (move, decay, measure, terminal
        terms), ignoring what other UAVs measure in the same step. Nothing changes.
        """
        belief = self.belief
        assert belief is not None and self.wind is not None
        ac = self.aircraft[i]
        nx, ny = self.preset.shape
        turn = self._turn
        max_roll = self._max_roll
        dist = self._speed * self._dt
        next_step = self.steps + 1
        t_next = next_step * self._dt
        bonus = self.preset.expiry_reward if next_step >= self._n_steps else 0.0
        decayed = self.preset.decays
        varying = self.wind.time_varying
        grid = self._wind_grid
        cache: dict[tuple[int, int], float] = {}
        out: list[float] = []
        for act in actions:
            a = min(1.0, max(-1.0, float(act)))
            psi = (ac.psi + turn * math.tan(a * max_roll) + math.pi) % TWO_PI - math.pi
            cx = round(ac.x + dist * math.cos(psi))
            cy = round(ac.y + dist * math.sin(psi))
            key = (cx, cy)
            if key not in cache:
                if 0 <= cx < nx and 0 <= cy < ny:
                    if varying:
                        u, v = self.wind.at_cell(cx, cy, t_next)
                    else:
                        u, v = float(grid[0, cx, cy]), float(grid[1, cx, cy])
                    cache[key] = belief.preview(cx, cy, u, v, decayed=decayed) + bonus
                else:
                    cache[key] = self.preset.crash_reward
            out.append(cache[key])
        return out
