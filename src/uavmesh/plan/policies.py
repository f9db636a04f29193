"""Policies (baselines now, trained ones later) and the per-step multi-UAV planner.

A **policy** flies one UAV: :meth:`Policy.act` maps an observation to a roll action in
``[-1, 1]``. Baselines that need the simulator's state (greedy tries actions on it, the
lawnmower reads its pose and the wind) get it through the :class:`PolicyContext`; a
trained policy (SAC actor exported to ONNX) only uses the observation. A policy with a
critic also implements :meth:`ValuePolicy.value` ``Q(s, a)`` -- the turn-taking planner
ranks UAVs by ``Q(s_i, pi(s_i))``.

A **planner** turns the policies of all UAVs into one step's actions over the shared
belief. :class:`IndependentPlanner` is "no turn-taking": every live UAV acts on the same
current belief. A turn-taking planner (docs/planning.md: rounds of H = 10 steps, UAVs ranked by
the critic, each plans H steps on a copy of the world -- :meth:`ExplorationSim.copy` -- into
which the earlier UAVs' predicted footprints were written) implements the same
:class:`Planner` protocol and keeps its round's plan between calls.

Policies here are stateful per UAV: build one per UAV (by name through
:mod:`uavmesh.plan.registry`) and call
:meth:`Policy.reset` at the start of each episode.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from uavmesh.plan.errors import PolicyError
from uavmesh.plan.presets import Preset
from uavmesh.plan.sim import ExplorationSim, Observation

__all__ = [
    "GREEDY_ROLLS",
    "GreedyPolicy",
    "IndependentPlanner",
    "LawnmowerPolicy",
    "Planner",
    "Policy",
    "PolicyContext",
    "RandomPolicy",
    "ValuePolicy",
    "lawnmower_spacing",
]

#: The greedy baseline's K = 17 candidate actions: rolls -40°..40°, 5° apart.
GREEDY_ROLLS: tuple[float, ...] = tuple(float(a) for a in np.linspace(-1.0, 1.0, 17))


@dataclass
class PolicyContext:
    """What a policy may use besides its observation: the world, its UAV, its randomness."""

    sim: ExplorationSim
    uav: int = 0
    rng: np.random.Generator | None = None

    def generator(self) -> np.random.Generator:
        if self.rng is None:
            self.rng = np.random.default_rng()
        return self.rng


@runtime_checkable
class Policy(Protocol):
    """Flies one UAV. ``needs_observation=False`` lets callers pass ``None`` to :meth:`act`."""

    name: str
    needs_observation: bool

    def reset(self, ctx: PolicyContext) -> None:
        """Start of an episode (the sim is already reset)."""
        ...

    def act(self, observation: Observation | None, ctx: PolicyContext) -> float:
        """The roll action in ``[-1, 1]`` for this step."""
        ...


@runtime_checkable
class ValuePolicy(Policy, Protocol):
    """A policy with a critic ``Q(s, a)`` (trained SAC policies)."""

    def value(self, observation: Observation, action: float) -> float:
        """The critic's value of taking ``action`` in ``observation``."""
        ...


class GreedyPolicy:
    """Try K = 17 roll angles 5° apart, simulate one step each, take the best immediate reward.

    The step is the real one (move, decay, measure; -20 off the map; time bonus), at the
    same ``dt`` as every other policy; what other UAVs measure in the same step is ignored.
    Ties (several rolls reach the same cell) go to the smallest ``|roll|``, then the
    leftmost.
    """

    name = "greedy"
    needs_observation = False

    def __init__(self, actions: Sequence[float] = GREEDY_ROLLS) -> None:
        self.actions = tuple(float(a) for a in actions)
        if not self.actions:
            raise PolicyError("greedy needs at least one candidate action")
        # Candidates in tie-break order: smallest |a| first, then the leftmost.
        self._order = sorted(range(len(self.actions)), key=lambda k: (abs(self.actions[k]), k))

    def reset(self, ctx: PolicyContext) -> None:
        pass

    def scores(self, ctx: PolicyContext) -> list[float]:
        """Immediate reward of every candidate action (same order as :attr:`actions`)."""
        return ctx.sim.candidate_rewards(ctx.uav, self.actions)

    def act(self, observation: Observation | None, ctx: PolicyContext) -> float:
        scores = self.scores(ctx)
        best = self._order[0]
        for k in self._order[1:]:
            if scores[k] > scores[best]:
                best = k
        return self.actions[best]


class LawnmowerPolicy:
    """A boustrophedon from the start point: lanes along the map's long axis, never off the map.

    The first lane runs through the start point in the direction the UAV is heading (along
    the long axis); ``turn_margin`` cells before the edge it turns onto the next lane,
    ``spacing`` cells over (default: the full width at half maximum of the mean footprint
    across the lanes, ``2 sqrt(2 ln 2) sqrt(max(20 mean|w|, 0.5))``, so neighbouring
    footprints overlap little), first towards the side with more room, reversing at the
    map's side margin. Steering: the desired heading points along the lane and towards it
    (``atan(gain * cross-track error)``); the roll is the one that reaches it in one step,
    clipped to +-40°.
    """

    name = "lawnmower"
    needs_observation = False

    def __init__(
        self,
        spacing: float | None = None,
        turn_margin: float = 3.0,
        side_margin: float = 2.0,
        gain: float = 0.5,
    ) -> None:
        self.spacing = spacing
        self.turn_margin = float(turn_margin)
        self.side_margin = float(side_margin)
        self.gain = float(gain)
        self._axis = 0
        self._dir = 1.0
        self._lane = 0.0
        self._side = 1.0
        self._width = 4.0

    def reset(self, ctx: PolicyContext) -> None:
        sim = ctx.sim
        p = sim.preset
        ac = sim.aircraft[ctx.uav]
        self._axis = 0 if p.map_x >= p.map_y else 1
        cross = 1 - self._axis
        pos = (ac.x, ac.y)
        heading = (math.cos(ac.psi), math.sin(ac.psi))
        self._dir = 1.0 if heading[self._axis] >= 0 else -1.0
        size_c = p.shape[cross]
        lo, hi = self.side_margin, size_c - 1 - self.side_margin
        self._lane = min(max(pos[cross], lo), hi)
        self._side = 1.0 if pos[cross] < size_c / 2 else -1.0
        if self.spacing is not None:
            self._width = float(self.spacing)
        else:
            mean_abs = float(np.abs(sim.wind_grid[cross]).mean())
            sigma = math.sqrt(max(p.cov_scale * mean_abs, p.var_floor))
            self._width = 2.0 * math.sqrt(2.0 * math.log(2.0)) * sigma
        self._width = max(self._width, 1.0)

    def _next_lane(self, size_c: int) -> None:
        lo, hi = self.side_margin, size_c - 1 - self.side_margin
        lane = self._lane + self._side * self._width
        if lane > hi or lane < lo:
            self._side = -self._side
            lane = self._lane + self._side * self._width
        self._lane = min(max(lane, lo), hi)

    def act(self, observation: Observation | None, ctx: PolicyContext) -> float:
        sim = ctx.sim
        p = sim.preset
        ac = sim.aircraft[ctx.uav]
        axis = self._axis
        cross = 1 - axis
        pos = (ac.x, ac.y)
        size_a = p.shape[axis]
        along = pos[axis]
        if (self._dir > 0 and along > size_a - 1 - self.turn_margin) or (
            self._dir < 0 and along < self.turn_margin
        ):
            self._dir = -self._dir
            self._next_lane(p.shape[cross])
        err = self._lane - pos[cross]
        vec = [0.0, 0.0]
        vec[axis] = self._dir
        vec[cross] = self.gain * err
        desired = math.atan2(vec[1], vec[0])
        delta = (desired - ac.psi + math.pi) % (2.0 * math.pi) - math.pi
        rate = delta / p.dt
        roll = math.atan(rate * p.speed / p.gravity)
        return max(-1.0, min(1.0, roll / p.max_roll))


class RandomPolicy:
    """Uniform random roll actions in ``[-1, 1]`` from the context's generator."""

    name = "random"
    needs_observation = False

    def reset(self, ctx: PolicyContext) -> None:
        pass

    def act(self, observation: Observation | None, ctx: PolicyContext) -> float:
        return float(ctx.generator().uniform(-1.0, 1.0))


def lawnmower_spacing(preset: Preset) -> float:
    """Lane spacing from the prior wind: the footprint's FWHM at the expected ``|w|``.

    The lawnmower's default spacing reads the true wind; a planner that only knows the wind
    generator (the mission's ground) uses this: its control values are uniform in ``[-a, a]``,
    so ``E|w| = a / 2``.
    """
    var = max(preset.cov_scale * preset.wind_amplitude / 2.0, preset.var_floor)
    return float(2.0 * np.sqrt(2.0 * np.log(2.0)) * np.sqrt(var))


class Planner(Protocol):
    """Produces one step's actions for every UAV over the shared belief."""

    def reset(self, sim: ExplorationSim, contexts: Sequence[PolicyContext]) -> None:
        """Start of an episode."""
        ...

    def actions(self, sim: ExplorationSim, contexts: Sequence[PolicyContext]) -> list[float | None]:
        """Actions for this step, ``None`` for UAVs that no longer fly."""
        ...


class IndependentPlanner:
    """No turn-taking: each live UAV's policy acts on the same current belief."""

    def __init__(self, policies: Sequence[Policy]) -> None:
        self.policies = list(policies)

    def reset(self, sim: ExplorationSim, contexts: Sequence[PolicyContext]) -> None:
        if len(self.policies) != sim.n_uavs or len(contexts) != sim.n_uavs:
            raise PolicyError(
                f"{len(self.policies)} policies / {len(contexts)} contexts for {sim.n_uavs} UAVs"
            )
        for policy, ctx in zip(self.policies, contexts, strict=True):
            policy.reset(ctx)

    def actions(self, sim: ExplorationSim, contexts: Sequence[PolicyContext]) -> list[float | None]:
        out: list[float | None] = []
        for i, (policy, ctx) in enumerate(zip(self.policies, contexts, strict=True)):
            if not sim.alive[i]:
                out.append(None)
                continue
            obs = sim.observe(i) if policy.needs_observation else None
            out.append(float(policy.act(obs, ctx)))
        return out


def planner_for(policies: Sequence[Policy]) -> Planner:
    """The planner that drives ``policies``: a policy class may bring its own joint planner
    (a ``joint_planner(policies)`` static method, e.g. lookahead planning in turns on a shared
    prediction), used when every UAV flies that class; else each acts alone
    (:class:`IndependentPlanner`)."""
    kind = type(policies[0]) if policies else None
    joint = getattr(kind, "joint_planner", None)
    if joint is not None and all(type(p) is kind for p in policies):
        planner: Planner = joint(policies)
        return planner
    return IndependentPlanner(policies)
