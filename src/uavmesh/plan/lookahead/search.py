"""Cross-entropy search over knot roll sequences, on one :class:`BatchRollout`.

A candidate is ``knots`` roll values held piecewise constant over the horizon. Each
iteration samples candidates around the current mean, scores the whole batch with one
rollout, and refits mean and spread to the best (``elites``). The first batch also holds
fixed candidates: the previous plan's remainder finished with its loiter (the fallback,
safe by construction), both max-bank loiters and straight flight. A candidate counts only
if it stays on the map and ends loiter-safe; the best such one over all iterations is the
plan. With none, the fallback is kept.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from uavmesh.plan.errors import PolicyError
from uavmesh.plan.lookahead.rollout import BatchRollout, loiter_direction

__all__ = ["LookaheadConfig", "RollPlan", "fallback_actions", "search"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LookaheadConfig:
    """Parameters of the lookahead planner (defaults fit ~10 ms per UAV per step)."""

    horizon: int = 30
    """Steps each plan looks ahead."""
    knots: int = 6
    """Piecewise-constant roll segments per plan."""
    candidates: int = 48
    """Roll sequences scored per iteration (one batch)."""
    iterations: int = 2
    """Cross-entropy iterations per plan."""
    elites: int = 8
    """Best candidates the next iteration's distribution is fitted to."""
    replan_every: int = 8
    """Steps flown of each plan before the next is made."""
    init_std: float = 0.7
    """Spread of the first iteration's knot values (actions in [-1, 1])."""
    min_std: float = 0.1
    """Lower bound of the spread, so later iterations still explore."""
    round_candidates: int = 12
    """Candidates per iteration when planning a mission's rounds (:meth:`for_rounds`): a
    round plans every UAV at once, within the round's share of a loaded machine."""
    shared_belief: bool = True
    """Several UAVs plan in turn, each on the belief with the earlier ones' predicted
    footprints; False: each plans alone on the current belief."""
    terminal_weight: float = 10.0
    """Weight of the terminal value: the mean potential gain around a plan's end cell, as a
    fraction of a cell's most (:mod:`~uavmesh.plan.lookahead.terminal`); 0: none."""
    terminal_radius: int = 6
    """Half-width (cells) of the box the terminal value averages over."""
    territory_sigma: float = 15.0
    """Planning in turns: the terminal value is scaled down within about this many cells of
    the end cells of the UAVs that planned before (0: no claims)."""

    def __post_init__(self) -> None:
        if self.horizon < 1 or self.knots < 1 or self.knots > self.horizon:
            raise PolicyError("lookahead needs 1 <= knots <= horizon")
        if self.candidates < 2 or not 1 <= self.elites <= self.candidates:
            raise PolicyError("lookahead needs candidates >= 2 and 1 <= elites <= candidates")
        if self.round_candidates < 2 or self.round_candidates < self.elites:
            raise PolicyError("lookahead needs round_candidates >= 2 and >= elites")
        if self.iterations < 1:
            raise PolicyError("lookahead needs iterations >= 1")
        if not 1 <= self.replan_every <= self.horizon:
            raise PolicyError("lookahead needs 1 <= replan_every <= horizon")
        if not (self.init_std > 0 and self.min_std >= 0):
            raise PolicyError("lookahead needs init_std > 0 and min_std >= 0")
        if self.terminal_weight < 0 or self.terminal_radius < 0 or self.territory_sigma < 0:
            raise PolicyError("lookahead needs terminal_weight, radius and sigma >= 0")

    def for_rounds(self, round_steps: int) -> LookaheadConfig:
        """The configuration for a caller that plans once per round of ``round_steps`` steps
        from a fresh world (a mission): one search per round, with the round's budget."""
        return replace(
            self, replan_every=min(round_steps, self.horizon), candidates=self.round_candidates
        )


@dataclass
class RollPlan:
    """An accepted plan: rolls in [-1, 1], its predicted reward and cells, its loiter."""

    actions: FloatArray
    value: float
    cells: list[tuple[int, int]]
    loiter: int  # +1 left, -1 right: the end state's safe loiter (0: none was found)


def fallback_actions(previous: RollPlan | None, shift: int, horizon: int) -> FloatArray | None:
    """The previous plan after ``shift`` flown steps, finished with its loiter."""
    if previous is None or previous.loiter == 0:
        return None
    rest = previous.actions[shift:horizon]
    tail = np.full(horizon - rest.size, float(previous.loiter))
    return np.concatenate([rest, tail])


def _knot_index(horizon: int, knots: int) -> NDArray[np.int64]:
    """The knot of each step."""
    return np.minimum(np.arange(horizon) * knots // horizon, knots - 1).astype(np.int64)


def search(
    rollout: BatchRollout,
    pose: tuple[float, float, float],
    config: LookaheadConfig,
    rng: np.random.Generator,
    previous: RollPlan | None = None,
    shift: int = 0,
    terminal: Callable[[FloatArray, FloatArray], FloatArray] | None = None,
) -> RollPlan:
    """The best safe roll sequence from ``pose`` (see the module docstring); ``terminal``
    values each candidate's end position (added to its predicted reward)."""
    t, k = config.horizon, config.knots
    step_knot = _knot_index(t, k)
    starts = np.searchsorted(step_knot, np.arange(k))
    fallback = fallback_actions(previous, shift, t)
    fixed = [np.ones(t), -np.ones(t), np.zeros(t)]
    if fallback is not None:
        fixed.insert(0, fallback)
        mean = fallback[starts].copy()
    else:
        mean = np.zeros(k)
    std = np.full(k, config.init_std)
    best: RollPlan | None = None
    best_score = -math.inf
    for it in range(config.iterations):
        n_fixed = len(fixed) if it == 0 else 0
        knots = np.clip(mean + std * rng.standard_normal((config.candidates - n_fixed, k)), -1, 1)
        actions = knots[:, step_knot]
        if n_fixed:
            actions = np.vstack([np.array(fixed), actions])
            knots = actions[:, starts]
        gains, traj, on_map = rollout.evaluate(pose, actions)
        loiter = loiter_direction(traj.x[:, -1], traj.y[:, -1], traj.psi[:, -1], rollout.preset)
        reward = gains.sum(axis=1)
        score = reward.copy()
        if terminal is not None:
            score += terminal(traj.x[:, -1], traj.y[:, -1])
        score[~(on_map & (loiter != 0))] = -math.inf
        order = np.argsort(-score, kind="stable")
        top = int(order[0])
        if score[top] > best_score:
            best_score = float(score[top])
            cx, cy = traj.cells
            best = RollPlan(
                actions[top].copy(),
                float(reward[top]),
                list(zip(cx[top].tolist(), cy[top].tolist(), strict=True)),
                int(loiter[top]),
            )
        elite = order[: config.elites]
        elite = elite[np.isfinite(score[elite])]
        if elite.size:
            mean = knots[elite].mean(axis=0)
            std = np.maximum(knots[elite].std(axis=0), config.min_std)
    if best is not None:
        return best
    return _unsafe_plan(rollout, pose, fallback, t)


def _unsafe_plan(
    rollout: BatchRollout, pose: tuple[float, float, float], fallback: FloatArray | None, t: int
) -> RollPlan:
    """No candidate was safe: the fallback (safe by construction), else a loiter from here."""
    if fallback is not None:
        actions = fallback
    else:
        x, y, psi = (np.array([v]) for v in pose)
        d = loiter_direction(x, y, psi, rollout.preset)
        actions = np.full(t, float(d[0]) if d[0] else 1.0)
    gains, traj, _on_map = rollout.evaluate(pose, actions[None, :])
    loiter = loiter_direction(traj.x[:, -1], traj.y[:, -1], traj.psi[:, -1], rollout.preset)
    cx, cy = traj.cells
    return RollPlan(
        actions.copy(),
        float(gains.sum()),
        list(zip(cx[0].tolist(), cy[0].tolist(), strict=True)),
        int(loiter[0]),
    )
