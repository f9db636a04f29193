"""Exploration env benchmark: steps/s of ``uavmesh/Exploration-v0`` against a literal
implementation of the thesis equations, measured in the same run.

The literal implementation evaluates the footprint with ``scipy.stats.multivariate_normal``
over the whole map, decays the whole map and computes the whole map's entropy before and
after every measurement, and cuts the window with ``np.pad`` -- the equations as written.
Both fly one windowed UAV with a constant action (roll 0.5, a steady circle, so episodes
run their full 500 steps). Before timing, both fly the same world and the benchmark checks
that their rewards agree (exit 1 if they differ by more than 1e-9).

The default env reports the map's exact entropy in every step's ``info``; with decay that is
a whole-map pass per step, so the ``info_entropy=False`` variant is timed too.

Rates are steps per second of this process's CPU time (``time.process_time``), the best of
three runs, so that other jobs on a shared machine skew them less; both sides are measured
the same way. Prints one JSON object per result line (CONVENTIONS.md); ``--quick`` runs in
a few seconds.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
from scipy.stats import multivariate_normal

import uavmesh.plan  # noqa: F401  (registers the env)
from uavmesh.plan.presets import Preset, get_preset

ACTION = 0.5
REPEATS = 3


class LiteralExploration:
    """The thesis equations, literally: whole-map Gaussian pdf and entropy every step."""

    def __init__(self, preset: Preset) -> None:
        self.p = preset
        gx, gy = np.meshgrid(np.arange(preset.map_x), np.arange(preset.map_y), indexing="ij")
        self.points = np.dstack((gx, gy)).astype(np.float64)  # (X, Y, 2)

    def reset(
        self, wind: np.ndarray, confidence: np.ndarray, pose: tuple[float, float, float]
    ) -> None:
        self.wind = wind.copy()
        self.c = confidence.copy()
        self.x, self.y, self.psi = pose
        self.t = 0

    @staticmethod
    def entropy(c: np.ndarray) -> float:
        c = np.clip(c, 1e-300, 1 - 2**-53)
        return float(np.sum(-c * np.log(c) - (1 - c) * np.log(1 - c)))

    def observe(self, cx: int, cy: int) -> np.ndarray:
        r = self.p.window_radius
        stack = np.stack((np.clip(self.wind[0], -1, 1), np.clip(self.wind[1], -1, 1), self.c))
        padded = np.pad(stack, ((0, 0), (r + 1, r + 1), (r + 1, r + 1)), constant_values=-1.0)
        return padded[:, cx + 1 : cx + 2 * r + 1, cy + 1 : cy + 2 * r + 1].astype(np.float32)

    def step(self, action: float) -> tuple[np.ndarray, float, bool, bool]:
        p = self.p
        phi = float(np.clip(action, -1, 1)) * math.radians(p.max_roll_deg)
        self.psi = self.psi + p.gravity / p.speed * math.tan(phi) * p.dt
        self.psi = (self.psi + math.pi) % (2 * math.pi) - math.pi
        self.x += p.speed * math.cos(self.psi) * p.dt
        self.y += p.speed * math.sin(self.psi) * p.dt
        self.t += 1
        self.c = 0.5 + (self.c - 0.5) * (1 - p.decay_rate * p.dt)
        cx, cy = int(np.rint(self.x)), int(np.rint(self.y))
        expired = self.t >= p.n_steps
        if not (0 <= cx < p.map_x and 0 <= cy < p.map_y):
            return self.observe(cx, cy), p.crash_reward, True, False
        u, v = self.wind[0, cx, cy], self.wind[1, cx, cy]
        cov = np.diag(
            [max(p.cov_scale * abs(u), p.var_floor), max(p.cov_scale * abs(v), p.var_floor)]
        )
        pdf = multivariate_normal(mean=[cx, cy], cov=cov).pdf(self.points)
        g = pdf * 2 * math.pi * math.sqrt(np.linalg.det(cov))  # peak 1
        f = p.footprint_base + p.footprint_amp * g
        new = np.maximum(self.c, f)
        if p.gain == "entropy":
            reward = self.entropy(self.c) - self.entropy(new)
        else:
            reward = float(new.sum() - self.c.sum())
        self.c = new
        if expired:
            reward += p.expiry_reward
        return self.observe(cx, cy), reward, False, expired


def check_agreement(preset: Preset, steps: int) -> float:
    env = gym.make("uavmesh/Exploration-v0", preset=preset)
    env.reset(seed=123)
    sim = env.unwrapped.sim  # type: ignore[attr-defined]
    lit = LiteralExploration(preset)
    lit.reset(sim.wind_grid, sim.belief.confidence, sim.aircraft[0].pose)
    worst = 0.0
    rng = np.random.default_rng(5)
    for _ in range(steps):
        a = float(rng.uniform(-0.6, 0.6))
        obs, r, term, trunc, _ = env.step(np.array([a], np.float32))
        lobs, lr, lterm, ltrunc = lit.step(a)
        worst = max(worst, abs(float(r) - lr), float(np.abs(obs["image"] - lobs).max()))
        if term != lterm or trunc != ltrunc:
            return math.inf
        if term or trunc:
            break
    return worst


def time_fast(preset: Preset, steps: int, **kwargs: Any) -> float:
    env = gym.make("uavmesh/Exploration-v0", preset=preset, **kwargs)
    action = np.array([ACTION], dtype=np.float32)
    best = math.inf
    for _ in range(REPEATS):
        env.reset(seed=0)
        t0 = time.process_time()
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                env.reset()
        best = min(best, time.process_time() - t0)
    return steps / best


def time_literal(preset: Preset, steps: int) -> float:
    env = gym.make("uavmesh/Exploration-v0", preset=preset)
    env.reset(seed=0)
    sim = env.unwrapped.sim  # type: ignore[attr-defined]
    lit = LiteralExploration(preset)
    best = math.inf
    for _ in range(REPEATS):
        lit.reset(sim.wind_grid, sim.belief.confidence, sim.aircraft[0].pose)
        t0 = time.process_time()
        for _ in range(steps):
            _, _, term, trunc = lit.step(ACTION)
            if term or trunc:
                lit.reset(sim.wind_grid, sim.belief.confidence, sim.aircraft[0].pose)
        best = min(best, time.process_time() - t0)
    return steps / best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="short run (a few seconds)")
    args = parser.parse_args(argv)
    fast_steps, literal_steps = (4_000, 150) if args.quick else (50_000, 2_000)
    results: list[dict[str, Any]] = []
    for name in ("uavmesh", "thesis-2022"):
        preset = get_preset(name)
        diff = check_agreement(preset, 150 if args.quick else 500)
        if not diff <= 1e-9:
            print(f"{name}: fast and literal environments disagree by {diff}", file=sys.stderr)
            return 1
        literal = time_literal(preset, literal_steps)
        variants: list[tuple[str, dict[str, Any]]] = [("", {})]
        if preset.decays:  # where the per-step info entropy costs a whole-map pass
            variants.append((",info_entropy=False", {"info_entropy": False}))
        for suffix, kwargs in variants:
            fast = time_fast(preset, fast_steps, **kwargs)
            results.append(
                {
                    "name": f"exploration_env_step[{name},window,1uav{suffix}]",
                    "value": round(fast, 1),
                    "unit": "steps/s",
                    "baseline": "literal thesis equations (scipy pdf + entropy, whole map)",
                    "baseline_value": round(literal, 1),
                    "ratio": round(fast / literal, 2),
                }
            )
    for row in results:
        print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
