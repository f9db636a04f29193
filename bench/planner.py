"""Planner benchmark: time to plan one turn-taking round (H = 10 steps) for 3 UAVs with a
trained ONNX policy, against the same policy acting for 10 steps without turn-taking,
measured in the same run; and the lookahead planner's planning time per step (1 and 3 UAVs,
amortised over its replanning) against the SAC turn-taking round's per step. One JSON
object per line; ``--quick`` well under 20 s.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from uavmesh.plan.lookahead import LookaheadPlanner, LookaheadPolicy
from uavmesh.plan.onnx_policy import OnnxPolicy
from uavmesh.plan.policies import IndependentPlanner, PolicyContext
from uavmesh.plan.presets import get_preset
from uavmesh.plan.shipped import shipped_policy_dir
from uavmesh.plan.sim import ExplorationSim
from uavmesh.plan.turntaking import TurnTakingPlanner


def fresh_world(preset: str, uavs: int, seed: int) -> ExplorationSim:
    sim = ExplorationSim(get_preset(preset), n_uavs=uavs)
    sim.reset(np.random.default_rng(seed))
    return sim


def time_rounds(
    make_planner: object,
    preset: str,
    uavs: int,
    rounds: int,
    policy: OnnxPolicy,
    clock: Callable[[], float] = time.perf_counter,
) -> float:
    """Median seconds to produce one round of actions (10 steps) for every UAV."""
    samples = []
    for seed in range(rounds):
        sim = fresh_world(preset, uavs, seed)
        ctxs = [PolicyContext(sim, i) for i in range(uavs)]
        planner = make_planner([policy] * uavs)  # type: ignore[operator]
        planner.reset(sim, ctxs)
        start = clock()
        if isinstance(planner, TurnTakingPlanner):
            planner.plan_round(sim, ctxs)
        else:
            world = sim.copy()
            wctx = [PolicyContext(world, i) for i in range(uavs)]
            for _ in range(10):
                world.step(planner.actions(world, wctx))
        samples.append(clock() - start)
    return float(np.median(samples))


def time_lookahead_steps(
    preset: str,
    uavs: int,
    episodes: int,
    steps: int,
    clock: Callable[[], float] = time.perf_counter,
) -> float:
    """Median over episodes of the lookahead planner's seconds per step (all UAVs), flying
    ``steps`` steps from a fresh start (the simulator's steps not timed)."""
    samples = []
    for seed in range(episodes):
        sim = fresh_world(preset, uavs, seed)
        ctxs = [PolicyContext(sim, i, np.random.default_rng(i)) for i in range(uavs)]
        planner = LookaheadPlanner([LookaheadPolicy() for _ in range(uavs)])
        planner.reset(sim, ctxs)
        spent = 0.0
        for _ in range(steps):
            start = clock()
            actions = planner.actions(sim, ctxs)
            spent += clock() - start
            sim.step(actions)
        samples.append(spent / steps)
    return float(np.median(samples))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--preset", default="uavmesh")
    parser.add_argument("--policy", type=Path, default=None, help="exported policy directory")
    args = parser.parse_args()
    policy = OnnxPolicy(args.policy or shipped_policy_dir(args.preset))
    rounds = 20 if args.quick else 200
    for uavs in (1, 2, 3):
        tt = time_rounds(TurnTakingPlanner, args.preset, uavs, rounds, policy)
        base = time_rounds(IndependentPlanner, args.preset, uavs, rounds, policy)
        print(
            json.dumps(
                {
                    "name": f"turn_taking_round.uavs{uavs}",
                    "value": round(tt * 1e3, 3),
                    "unit": "ms",
                    "baseline": "same policy, 10 steps without turn-taking (incl. simulation)",
                    "baseline_value": round(base * 1e3, 3),
                    "ratio": round(tt / base, 3),
                }
            ),
            flush=True,
        )
    # CPU time too: on a shared machine it is what one core would take, wall time is not.
    clocks = {"": time.perf_counter, "_cpu": time.process_time}
    for (suffix, clock), uavs in itertools.product(clocks.items(), (1, 3)):
        episodes, steps = (2, 15) if args.quick else (20, 50)
        la = time_lookahead_steps(args.preset, uavs, episodes, steps, clock)
        sac = time_rounds(TurnTakingPlanner, args.preset, uavs, rounds, policy, clock) / 10
        print(
            json.dumps(
                {
                    "name": f"lookahead_step{suffix}.uavs{uavs}",
                    "value": round(la * 1e3, 3),
                    "unit": "ms",
                    "baseline": "SAC turn-taking round / 10 steps (same UAVs)",
                    "baseline_value": round(sac * 1e3, 3),
                    "ratio": round(la / sac, 3),
                }
            ),
            flush=True,
        )


if __name__ == "__main__":
    main()
