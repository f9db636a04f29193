"""Evaluation harness: policies x UAV counts over fixed, reproducible episodes (docs/planning.md).

Episode ``e`` of seed ``S`` draws its world (wind, prior confidence, starts) from
``SeedSequence(S, spawn_key=(e, 0))``, so every policy and every UAV count flies the same
maps from the same starts (UAV ``i`` starts in the same place whatever the fleet size).
A policy's own randomness (``random``) comes from ``SeedSequence(S, spawn_key=(e, 1, i))``.

Per (policy, UAV count) the result has: total reward (summed over UAVs) mean and std over
episodes, reward per UAV (mean / count), crash rate (fraction of UAV flights that left
the map), fraction of the map's initial entropy removed at the end of the mission time
(when the whole fleet crashed early the map goes on decaying to the end, so policies
compare at the same time; with decay the fraction can be negative), and the RMSE of a GP
wind estimate fitted to the measurements taken against the true field, at the end.

The loop of one episode (:func:`run_episode`) is the per-step multi-UAV loop::

    planner.reset(sim, contexts)
    while not sim.done:
        actions = planner.actions(sim, contexts)   # one action per live UAV, shared belief
        outcome = sim.step(actions)

The turn-taking planner (:mod:`uavmesh.plan.turntaking`) is another
:class:`~uavmesh.plan.policies.Planner`, chosen in :func:`make_planner`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmesh.plan.errors import PolicyError
from uavmesh.plan.policies import (
    IndependentPlanner,
    Planner,
    Policy,
    PolicyContext,
    planner_for,
)
from uavmesh.plan.presets import Preset, get_preset
from uavmesh.plan.registry import PolicySpec, build_policy
from uavmesh.plan.sim import ExplorationSim

__all__ = [
    "EVAL_DECAY_RATE",
    "EpisodeResult",
    "EvalResult",
    "episode_seeds",
    "evaluate",
    "make_planner",
    "plot_results",
    "run_episode",
    "summarize",
]

logger = logging.getLogger(__name__)

EVAL_DECAY_RATE = 0.003
"""Per second: the thesis author's evaluation decay of the whole map, wind included."""

TURN_TAKING_NEEDS_CRITIC = (
    "--turn-taking needs a trained policy with a critic; the baselines have none"
)


def episode_seeds(
    seed: int, episode: int, n_uavs: int
) -> tuple[np.random.SeedSequence, list[np.random.SeedSequence]]:
    """The world's and each UAV policy's seed sequences for one episode."""
    world = np.random.SeedSequence(seed, spawn_key=(episode, 0))
    uavs = [np.random.SeedSequence(seed, spawn_key=(episode, 1, i)) for i in range(n_uavs)]
    return world, uavs


def make_planner(policies: Sequence[Policy], turn_taking: bool = False) -> Planner:
    """The planner for one episode: independent (no turn-taking) or turn-taking.

    Lookahead policies always plan in turns on the shared predicted belief (their own
    turn-taking, no critic needed; ``turn_taking`` changes nothing for them).
    """
    joint = planner_for(policies)
    if not isinstance(joint, IndependentPlanner):
        return joint
    if turn_taking:
        if not all(callable(getattr(p, "value", None)) for p in policies):
            raise PolicyError(TURN_TAKING_NEEDS_CRITIC)
        from uavmesh.plan.turntaking import TurnTakingPlanner

        planner: Planner = TurnTakingPlanner(policies)  # type: ignore[arg-type]
        return planner
    return IndependentPlanner(policies)


@dataclass
class EpisodeResult:
    """One episode of one policy with ``n_uavs`` UAVs."""

    policy: str
    n_uavs: int
    episode: int
    rewards: list[float]  # total per UAV
    crashed: list[bool]
    initial_entropy: float
    final_entropy: float
    wind_rmse: float
    steps: int
    trajectories: list[NDArray[np.float64]] | None = None  # per UAV, (n, 2) positions
    initial_confidence: NDArray[np.float64] | None = None
    final_confidence: NDArray[np.float64] | None = None

    @property
    def total_reward(self) -> float:
        return float(sum(self.rewards))

    @property
    def entropy_removed(self) -> float:
        """Fraction of the initial map entropy removed by the end of the episode."""
        if self.initial_entropy <= 0:
            return 0.0
        return (self.initial_entropy - self.final_entropy) / self.initial_entropy


def run_episode(
    preset: str | Preset,
    policy: str,
    n_uavs: int,
    seed: int,
    episode: int,
    *,
    turn_taking: bool = False,
    window: bool = True,
    keep_trajectories: bool = False,
    compute_wind_rmse: bool = True,
    eval_decay: bool = False,
) -> EpisodeResult:
    """Fly one evaluation episode (see the module docstring for seeding).

    ``eval_decay``: after every step the whole world decays by ``1 - EVAL_DECAY_RATE dt``
    (:meth:`ExplorationSim.decay_world`), as in the thesis author's evaluation.
    """
    p = get_preset(preset)
    world_ss, uav_ss = episode_seeds(seed, episode, n_uavs)
    sim = ExplorationSim(p, n_uavs, window=window, record=True)
    sim.reset(np.random.default_rng(world_ss))
    policies = [
        build_policy(policy, PolicySpec(p, n_uavs, i, seed, window)) for i in range(n_uavs)
    ]
    contexts = [PolicyContext(sim, i, np.random.default_rng(uav_ss[i])) for i in range(n_uavs)]
    planner = make_planner(policies, turn_taking)
    planner.reset(sim, contexts)
    totals = [0.0] * n_uavs
    crashed = [False] * n_uavs
    paths: list[list[tuple[float, float]]] = [[(a.x, a.y)] for a in sim.aircraft]
    decay = 1.0 - EVAL_DECAY_RATE * p.dt if eval_decay else 1.0
    while not sim.done:
        actions = planner.actions(sim, contexts)
        out = sim.step(actions)
        if decay != 1.0:
            sim.decay_world(decay)
        for i in range(n_uavs):
            if out.active[i]:
                totals[i] += out.rewards[i]
                crashed[i] = crashed[i] or out.crashed[i]
                if keep_trajectories:
                    ac = sim.aircraft[i]
                    paths[i].append((ac.x, ac.y))
    belief = sim.belief
    assert belief is not None
    for _ in range(p.n_steps - sim.steps):  # fleet lost early: the map decays to mission end
        belief.decay()
        if decay != 1.0:
            sim.decay_world(decay)
    rmse = math.nan
    if compute_wind_rmse:
        from threadpoolctl import threadpool_limits

        from uavmesh.plan.wind_estimate import fit_wind, wind_rmse

        # One BLAS thread: the GP's sums then run in one order on every host and backend
        # (a Ray worker gets one thread), so the RMSE is the same to the last digit.
        with threadpool_limits(limits=1, user_api="blas"):
            rmse = wind_rmse(fit_wind(sim.measurements, p.shape), sim.wind_grid)
    result = EpisodeResult(
        policy=policy,
        n_uavs=n_uavs,
        episode=episode,
        rewards=totals,
        crashed=crashed,
        initial_entropy=sim.initial_entropy,
        final_entropy=belief.entropy(),
        wind_rmse=rmse,
        steps=sim.steps,
    )
    if keep_trajectories:
        result.trajectories = [np.array(path) for path in paths]
        result.initial_confidence = sim.initial_confidence
        result.final_confidence = belief.confidence.copy()
    return result


@dataclass
class EvalResult:
    """Summary of one (policy, UAV count): the JSON object of ``uavmesh evaluate --json``."""

    policy: str
    preset: str
    uavs: int
    turn_taking: bool
    episodes: int
    seed: int
    reward_mean: float
    reward_std: float
    reward_per_uav: float
    crash_rate: float
    entropy_removed: float
    wind_rmse: float
    eval_decay: bool = False
    sample: EpisodeResult | None = field(default=None, repr=False, compare=False)

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data.pop("sample")
        return data


def summarize(
    episodes: Sequence[EpisodeResult],
    *,
    preset: str,
    seed: int,
    turn_taking: bool,
    eval_decay: bool = False,
) -> EvalResult:
    """Aggregate the episodes of one (policy, UAV count)."""
    if not episodes:
        raise ValueError("no episodes to summarize")
    totals = np.array([e.total_reward for e in episodes])
    n = episodes[0].n_uavs
    crashes = sum(sum(e.crashed) for e in episodes)
    rmses = np.array([e.wind_rmse for e in episodes])
    sample = min(episodes, key=lambda e: e.episode)
    return EvalResult(
        policy=episodes[0].policy,
        preset=preset,
        uavs=n,
        turn_taking=turn_taking,
        episodes=len(episodes),
        seed=seed,
        reward_mean=float(totals.mean()),
        reward_std=float(totals.std()),
        reward_per_uav=float(totals.mean() / n),
        crash_rate=crashes / (len(episodes) * n),
        entropy_removed=float(np.mean([e.entropy_removed for e in episodes])),
        wind_rmse=float(np.nanmean(rmses)) if np.isfinite(rmses).any() else math.nan,
        eval_decay=eval_decay,
        sample=sample if sample.trajectories is not None else None,
    )


def _run_task(args: tuple[Any, ...]) -> EpisodeResult:
    preset, policy, n, seed, episode, turn_taking, window, keep, rmse, eval_decay = args
    return run_episode(
        preset,
        policy,
        n,
        seed,
        episode,
        turn_taking=turn_taking,
        window=window,
        keep_trajectories=keep,
        compute_wind_rmse=rmse,
        eval_decay=eval_decay,
    )


def evaluate(
    policies: Sequence[str],
    uavs: Sequence[int] = (1, 2, 3),
    *,
    episodes: int = 100,
    seed: int = 0,
    preset: str | Preset = "uavmesh",
    turn_taking: bool = False,
    workers: int = 1,
    window: bool = True,
    compute_wind_rmse: bool = True,
    keep_trajectories: bool = True,
    progress: Callable[[int], None] | None = None,
    eval_decay: bool = False,
    ray_address: str | None = None,
) -> list[EvalResult]:
    """Evaluate every policy with every UAV count; one :class:`EvalResult` each, in order.

    ``progress(n)`` is called as episodes finish. With ``keep_trajectories`` the first
    episode of each pair keeps its trajectories (``result.sample``) for plots. With
    ``ray_address`` (``"local"`` or a cluster's address) the episodes run as Ray tasks
    (:mod:`uavmesh.plan.cluster`) instead of ``workers`` processes; the results are the same.
    """
    p = get_preset(preset)
    if episodes < 1:
        raise ValueError("episodes must be >= 1")
    for name in policies:
        make_planner([build_policy(name, PolicySpec(p, window=window))], turn_taking)  # fail early
    tasks = [
        (
            p,
            name,
            n,
            seed,
            e,
            turn_taking,
            window,
            keep_trajectories and e == 0,
            compute_wind_rmse,
            eval_decay,
        )
        for name in policies
        for n in uavs
        for e in range(episodes)
    ]
    done: dict[tuple[str, int], list[EpisodeResult]] = {
        (name, n): [] for name in policies for n in uavs
    }
    if ray_address is not None:
        from uavmesh.plan.cluster import ray_map

        for r in ray_map(_run_task, tasks, ray_address, progress):
            done[(r.policy, r.n_uavs)].append(r)
    elif workers <= 1:
        for task in tasks:
            r = _run_task(task)
            done[(r.policy, r.n_uavs)].append(r)
            if progress is not None:
                progress(1)
    else:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as pool:
            for r in pool.map(_run_task, tasks, chunksize=4):
                done[(r.policy, r.n_uavs)].append(r)
                if progress is not None:
                    progress(1)
    return [
        summarize(
            done[(name, n)],
            preset=p.name,
            seed=seed,
            turn_taking=turn_taking,
            eval_decay=eval_decay,
        )
        for name in policies
        for n in uavs
    ]


def plot_results(results: Sequence[EvalResult], out_dir: str | Path) -> list[Path]:
    """Write the plots (matplotlib, Agg) into ``out_dir``; returns the files written.

    * ``trajectories_<preset>_<n>uav.png`` per UAV count: the start confidence map with the
      start poses, then one panel per policy -- its first episode's trajectories over the
      confidence map at the end.
    * ``reward_<preset>.png``: total reward by policy and UAV count, with std bars.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    if not results:
        return written
    preset = get_preset(results[0].preset)
    vmin, vmax = preset.confidence_low, 1.0
    policies = list(dict.fromkeys(r.policy for r in results))
    counts = sorted({r.uavs for r in results})

    for n in counts:
        group = [r for r in results if r.uavs == n and r.sample is not None]
        if not group:
            continue
        first = group[0].sample
        assert first is not None and first.initial_confidence is not None
        wide = preset.map_x >= preset.map_y
        panel = (4.2, 2.6) if wide else (2.4, 4.2)
        fig, axes = plt.subplots(
            1,
            len(group) + 1,
            figsize=(panel[0] * (len(group) + 1) + 1.0, panel[1] + 0.8),
            squeeze=False,
            layout="constrained",
        )
        ax0 = axes[0, 0]
        im = ax0.imshow(
            first.initial_confidence.T, origin="lower", vmin=vmin, vmax=vmax, cmap="viridis"
        )
        ax0.set_title("start map")
        for path in first.trajectories or []:
            ax0.plot(path[0, 0], path[0, 1], "o", color="white", ms=4)
        for ax, r in zip(axes[0, 1:], group, strict=True):
            s = r.sample
            assert s is not None and s.final_confidence is not None
            ax.imshow(s.final_confidence.T, origin="lower", vmin=vmin, vmax=vmax, cmap="viridis")
            for k, path in enumerate(s.trajectories or []):
                ax.plot(path[:, 0], path[:, 1], "-", lw=1.0, color=f"C{(k + 1) % 10}")
                ax.plot(path[0, 0], path[0, 1], "o", color="white", ms=3)
                if s.crashed[k]:
                    ax.plot(path[-1, 0], path[-1, 1], "x", color="red", ms=6)
            ax.set_title(f"{r.policy}: {s.total_reward:.1f}")
        for ax in axes[0]:
            ax.set_xlim(-0.5, preset.map_x - 0.5)
            ax.set_ylim(-0.5, preset.map_y - 0.5)
            ax.set_xlabel("x (cells)")
            ax.tick_params(labelsize=7)
        ax0.set_ylabel("y (cells)")
        fig.colorbar(im, ax=list(axes[0]), shrink=0.9, label="confidence")
        fig.suptitle(f"{preset.name}, {n} UAV{'s' if n > 1 else ''}, episode 0")
        fname = out / f"trajectories_{preset.name}_{n}uav.png"
        fig.savefig(fname, dpi=120)
        plt.close(fig)
        written.append(fname)

    fig, ax = plt.subplots(figsize=(2.5 + 0.6 * len(counts) * max(1, len(policies)), 3.6))
    width = 0.8 / max(1, len(policies))
    xs = np.arange(len(counts))
    for k, name in enumerate(policies):
        rows = {r.uavs: r for r in results if r.policy == name}
        means = [rows[n].reward_mean if n in rows else np.nan for n in counts]
        stds = [rows[n].reward_std if n in rows else np.nan for n in counts]
        ax.bar(
            xs + (k - (len(policies) - 1) / 2) * width,
            means,
            width,
            yerr=stds,
            capsize=3,
            label=name,
        )
    ax.set_xticks(xs, [str(n) for n in counts])
    ax.set_xlabel("UAVs")
    ax.set_ylabel("total reward (mean ± std)")
    ax.set_title(f"{preset.name}: reward by policy")
    ax.legend()
    fig.tight_layout()
    fname = out / f"reward_{preset.name}.png"
    fig.savefig(fname, dpi=120)
    plt.close(fig)
    written.append(fname)
    return written
