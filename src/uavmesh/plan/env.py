"""``uavmesh/Exploration-v0``: the single-UAV exploration POMDP as a Gymnasium env.

::

    import gymnasium as gym
    import uavmesh.plan  # registers the env

    env = gym.make("uavmesh/Exploration-v0", preset="thesis-2022", window=True)
    obs, info = env.reset(seed=0, options={"pose": (25.0, 50.0, 0.0)})
    obs, reward, terminated, truncated, info = env.step(np.array([0.25], np.float32))

Keyword arguments: ``preset`` (``"uavmesh"`` default, ``"thesis-2022"``, or a
:class:`~uavmesh.plan.presets.Preset`), ``window`` (default True: 46 x 46 crop around the
UAV; False: the whole map), ``map_size`` ``(X, Y)``, ``episode_s``, ``wind_period_s``
(time-varying wind), ``render_mode`` (``"rgb_array"``), ``info_entropy`` (default True;
False leaves ``entropy`` out of the step ``info``, see below).

* observation ``Dict(image=Box(-1, 1, (3, H, W), float32), vector=Box(5))``: wind u, v
  (clipped to [-1, 1]), confidence; vector ``(x/X, y/Y, cos psi, sin psi, t/T)``.
* action ``Box(-1, 1, (1,))``: roll, scaled to +-40 degrees.
* reward: the measurement's gain, -20 (and ``terminated``) on leaving the map, plus the
  preset's time bonus at expiry (``truncated``, after 500 steps).
* ``info``: ``crashed`` (bool), ``cell`` ``(cx, cy)``, ``entropy`` (map, nats), ``gain``.
  With decay (``uavmesh``) every cell changes every step, so the map's exact entropy costs
  two vectorised logs over the whole map per step -- about a third of a step's time.
  Training loops that do not read it can pass ``info_entropy=False``; the rewards (local
  entropy deltas) are the same either way.
* ``reset(options=...)``: ``wind`` ``(2, X, Y)``, ``confidence`` ``(X, Y)``, ``pose``
  ``(x, y, psi)`` replace the generated state (any subset).

Randomness comes only from ``self.np_random``. The simulator is :attr:`ExplorationEnv.sim`
(baselines that need the world state read it through ``env.unwrapped.sim``).
"""

from __future__ import annotations

import logging
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from uavmesh.plan.env_id import ENV_ID
from uavmesh.plan.errors import EpisodeOverError, StateError
from uavmesh.plan.presets import Preset, get_preset
from uavmesh.plan.sim import VECTOR_SIZE, ExplorationSim, Observation

logger = logging.getLogger(__name__)

__all__ = ["ENV_ID", "ExplorationEnv", "make_preset", "observation_space"]


def make_preset(
    preset: str | Preset = "uavmesh",
    map_size: tuple[int, int] | None = None,
    episode_s: float | None = None,
) -> Preset:
    """A preset by name with optional map size and episode length overrides."""
    p = get_preset(preset)
    if map_size is not None:
        if len(map_size) != 2:
            raise StateError(f"map_size is (X, Y), got {map_size!r}")
        p = p.replace(map_x=int(map_size[0]), map_y=int(map_size[1]))
    if episode_s is not None:
        p = p.replace(episode_s=float(episode_s))
    return p


def observation_space(image_shape: tuple[int, int, int]) -> spaces.Dict:
    """The observation space for an image shape ``(3, H, W)``."""
    return spaces.Dict(
        {
            "image": spaces.Box(-1.0, 1.0, shape=image_shape, dtype=np.float32),
            "vector": spaces.Box(
                low=np.array([-1.0, -1.0, -1.0, -1.0, 0.0], dtype=np.float32),
                high=np.array([2.0, 2.0, 1.0, 1.0, 1.0], dtype=np.float32),
                shape=(VECTOR_SIZE,),
                dtype=np.float32,
            ),
        }
    )


class ExplorationEnv(gym.Env[Observation, NDArray[np.float32]]):
    """One UAV exploring the belief map (see the module docstring)."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 5}  # noqa: RUF012

    def __init__(
        self,
        preset: str | Preset = "uavmesh",
        window: bool = True,
        map_size: tuple[int, int] | None = None,
        episode_s: float | None = None,
        wind_period_s: float | None = None,
        render_mode: str | None = None,
        info_entropy: bool = True,
    ) -> None:
        self.preset = make_preset(preset, map_size, episode_s)
        self.info_entropy = bool(info_entropy)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise StateError(f"unsupported render_mode {render_mode!r}")
        self.render_mode = render_mode
        self.window = bool(window)
        self.sim = ExplorationSim(self.preset, 1, window=window, wind_period_s=wind_period_s)
        self.observation_space = observation_space(self.sim.image_shape)  # type: ignore[assignment]
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        super().reset(seed=seed)
        opts = dict(options or {})
        unknown = set(opts) - {"wind", "confidence", "pose"}
        if unknown:
            logger.warning(
                "ignoring unknown reset options %s (known: %s)",
                sorted(unknown),
                "wind, confidence, pose",
            )
        pose = opts.get("pose")
        self.sim.reset(
            self.np_random,
            wind=opts.get("wind"),
            confidence=opts.get("confidence"),
            poses=None if pose is None else [pose],
        )
        belief = self.sim.belief
        assert belief is not None
        info = {
            "crashed": False,
            "cell": self.sim.aircraft[0].cell,
            "entropy": belief.entropy(),
            "gain": 0.0,
        }
        return self.sim.observe(0), info

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[Observation, SupportsFloat, bool, bool, dict[str, Any]]:
        sim = self.sim
        if sim.done:
            raise EpisodeOverError("the episode is over; call reset()")
        try:
            a = float(action[0])
        except (TypeError, IndexError):
            a = float(action)
        reward, gain, crashed, cell, expired = sim.step_one(a)
        belief = sim.belief
        assert belief is not None
        info: dict[str, Any] = {"crashed": crashed, "cell": cell, "gain": gain}
        if self.info_entropy:
            info["entropy"] = belief.entropy()
        return sim.observe(0), reward, crashed, expired and not crashed, info

    def render(self) -> NDArray[np.uint8] | None:
        """``rgb_array``: the confidence map (grey, bright = known), UAV in red; x is across."""
        if self.render_mode != "rgb_array":
            return None
        belief = self.sim.belief
        if belief is None:
            return np.zeros((self.preset.map_y, self.preset.map_x, 3), dtype=np.uint8)
        grey = (np.clip(belief.confidence.T, 0.0, 1.0) * 255).astype(np.uint8)
        img = np.repeat(grey[::-1, :, np.newaxis], 3, axis=2)
        cx, cy = self.sim.aircraft[0].cell
        if 0 <= cx < self.preset.map_x and 0 <= cy < self.preset.map_y:
            img[self.preset.map_y - 1 - cy, cx] = (255, 0, 0)
        return img

    def close(self) -> None:
        pass

    def __repr__(self) -> str:
        return f"ExplorationEnv(preset={self.preset.name!r}, window={self.window})"
