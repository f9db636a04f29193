"""Several UAVs on one shared belief map as a PettingZoo AEC environment.

Agents ``uav_0 .. uav_{n-1}`` act in turn; when the last live agent of a cycle has acted the
world steps once for all of them (:meth:`ExplorationSim.step`: all move, the map decays,
each measures in index order), so every agent of a cycle acts on the same belief -- the
"no turn-taking" setting. Rewards of that step go to every agent (its own gain, -20 if it
left the map, the time bonus at expiry). A UAV that leaves the map is terminated and
removed after its final ``step(None)``; the others fly on. At time expiry every remaining
agent is truncated.

::

    env = MultiExplorationEnv(n_uavs=3, preset="uavmesh")
    env.reset(seed=0)
    for agent in env.agent_iter():
        obs, reward, terminated, truncated, info = env.last()
        env.step(None if terminated or truncated else policy(obs))

Observation and action spaces are those of ``uavmesh/Exploration-v0``; ``info`` carries
``crashed``, ``cell``, ``entropy`` (the shared map's) and ``gain``.
"""

from __future__ import annotations

import logging
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numpy.typing import NDArray
from pettingzoo import AECEnv

from uavmesh.plan.env import make_preset, observation_space
from uavmesh.plan.errors import StateError
from uavmesh.plan.presets import Preset
from uavmesh.plan.sim import ExplorationSim, Observation

logger = logging.getLogger(__name__)

__all__ = ["MultiExplorationEnv"]


class MultiExplorationEnv(AECEnv[str, Observation, NDArray[np.float32] | None]):
    """``n_uavs`` UAVs, one shared belief map, PettingZoo AEC API (see module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "uavmesh_exploration_v0",
        "render_modes": [],
        "is_parallelizable": True,
    }

    def __init__(
        self,
        n_uavs: int = 2,
        preset: str | Preset = "uavmesh",
        window: bool = True,
        map_size: tuple[int, int] | None = None,
        episode_s: float | None = None,
        wind_period_s: float | None = None,
        render_mode: str | None = None,
    ) -> None:
        super().__init__()
        if render_mode is not None:
            raise StateError("MultiExplorationEnv has no render modes")
        self.render_mode = render_mode
        self.preset = make_preset(preset, map_size, episode_s)
        self.sim = ExplorationSim(self.preset, n_uavs, window=window, wind_period_s=wind_period_s)
        self.possible_agents = [f"uav_{i}" for i in range(n_uavs)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        obs_space = observation_space(self.sim.image_shape)
        act_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._obs_spaces = {a: obs_space for a in self.possible_agents}
        self._act_spaces = {a: act_space for a in self.possible_agents}
        self._np_random: np.random.Generator | None = None
        self.agents: list[str] = []
        self.rewards: dict[str, float] = {}
        self._cumulative_rewards: dict[str, float] = {}
        self.terminations: dict[str, bool] = {}
        self.truncations: dict[str, bool] = {}
        self.infos: dict[str, dict[str, Any]] = {}
        self.agent_selection = self.possible_agents[0]
        self._pending: dict[str, float] = {}

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self._act_spaces[agent]

    @property
    def np_random(self) -> np.random.Generator:
        if self._np_random is None:
            self._np_random, _ = seeding.np_random()
        return self._np_random

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> None:
        """Start an episode; ``options`` as the single-UAV env, with ``poses`` (one per UAV)."""
        if seed is not None or self._np_random is None:
            self._np_random, _ = seeding.np_random(seed)
        opts = dict(options or {})
        unknown = set(opts) - {"wind", "confidence", "poses"}
        if unknown:
            logger.warning(
                "ignoring unknown reset options %s (known: %s)",
                sorted(unknown),
                "wind, confidence, poses",
            )
        self.sim.reset(
            self.np_random,
            wind=opts.get("wind"),
            confidence=opts.get("confidence"),
            poses=opts.get("poses"),
        )
        self.agents = list(self.possible_agents)
        self.rewards = {a: 0.0 for a in self.agents}
        self._cumulative_rewards = {a: 0.0 for a in self.agents}
        self.terminations = {a: False for a in self.agents}
        self.truncations = {a: False for a in self.agents}
        entropy = self._entropy()
        self.infos = {
            a: {
                "crashed": False,
                "cell": self.sim.aircraft[i].cell,
                "entropy": entropy,
                "gain": 0.0,
            }
            for i, a in enumerate(self.agents)
        }
        self._pending = {}
        self._skip_agent_selection = None
        self.agent_selection = self.agents[0]

    def _entropy(self) -> float:
        belief = self.sim.belief
        assert belief is not None
        return belief.entropy()

    def observe(self, agent: str) -> Observation:
        return self.sim.observe(self._index[agent])

    def state(self) -> NDArray[np.float32]:
        """The whole map (3, X, Y): wind u, v (clipped to [-1, 1]) and confidence."""
        belief = self.sim.belief
        assert belief is not None
        state = np.empty((3, *self.preset.shape), dtype=np.float32)
        np.clip(self.sim.wind_grid, -1.0, 1.0, out=state[0:2], casting="same_kind")
        state[2] = belief.confidence
        return state

    def step(self, action: NDArray[np.float32] | None) -> None:
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            self._was_dead_step(action)
            return
        if action is None:
            raise StateError(f"{agent} is flying and needs an action")
        self._cumulative_rewards[agent] = 0.0
        self._pending[agent] = float(np.asarray(action, dtype=np.float64).reshape(-1)[0])
        live = [a for a in self.agents if not (self.terminations[a] or self.truncations[a])]
        if agent == live[-1]:
            self._step_world()
        else:
            self._clear_rewards()
            self.agent_selection = live[live.index(agent) + 1]
        self._accumulate_rewards()

    def _step_world(self) -> None:
        sim = self.sim
        actions: list[float | None] = [None] * sim.n_uavs
        for a, act in self._pending.items():
            actions[self._index[a]] = act
        self._pending = {}
        out = sim.step(actions)
        entropy = self._entropy()
        for a in self.agents:
            i = self._index[a]
            self.rewards[a] = float(out.rewards[i])
            self.terminations[a] = bool(out.crashed[i])
            self.truncations[a] = bool(out.expired and not out.crashed[i])
            self.infos[a] = {
                "crashed": bool(out.crashed[i]),
                "cell": out.cells[i],
                "entropy": entropy,
                "gain": float(out.gains[i]),
            }
        dead = [a for a in self.agents if self.terminations[a] or self.truncations[a]]
        live = [a for a in self.agents if a not in dead]
        if dead:
            # Finished agents take their final step(None) first; then the next cycle
            # starts with the first agent still flying (AECEnv._was_dead_step).
            self._skip_agent_selection = live[0] if live else None  # type: ignore[assignment]
            self.agent_selection = dead[0]
        else:
            self.agent_selection = self.agents[0]

    def render(self) -> None:
        return None

    def close(self) -> None:
        pass
