"""``uavmesh evaluate``: evaluate planning policies on the exploration POMDP.

::

    uavmesh evaluate --policy greedy,lawnmower,random --uavs 1,2,3 --episodes 100 \\
        --seed 0 --preset thesis-2022 --json --plot plots/ --workers 2

Only argparse and the standard library are imported at the top; the policy names come from
the registry (:mod:`uavmesh.plan.registry`) when the parser is built, the planner loads in the
handler.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

__all__ = ["register"]

EXIT_FAILURE = 1
EXIT_USAGE = 2


def _int_list(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}"
        ) from None
    if not values or any(v < 1 for v in values):
        raise argparse.ArgumentTypeError(f"UAV counts must be positive integers, got {text!r}")
    return values


def _names(text: str) -> list[str]:
    names = [v.strip() for v in text.split(",") if v.strip()]
    if not names:
        raise argparse.ArgumentTypeError("give at least one policy")
    return names


def register(subparsers: argparse._SubParsersAction) -> None:
    from uavmesh.plan.registry import policy_names

    p = subparsers.add_parser(
        "evaluate",
        help="evaluate planning policies (baselines, trained) on the exploration POMDP",
        description=(
            "Fly N episodes per policy and UAV count on fixed seeds (every policy sees the "
            "same maps and starts) and report total reward, crash rate, entropy removed "
            "and the wind-estimate RMSE."
        ),
    )
    p.add_argument(
        "--policy",
        type=_names,
        default=["greedy", "lawnmower", "random"],
        metavar="NAME|DIR[,...]",
        help=f"{', '.join(policy_names())} (sac: the shipped policy of --preset) or a trained "
        "policy directory; comma-separated (default: greedy,lawnmower,random)",
    )
    p.add_argument(
        "--uavs",
        type=_int_list,
        default=[1, 2, 3],
        metavar="N[,N...]",
        help="UAV counts (default: 1,2,3)",
    )
    p.add_argument("--episodes", type=int, default=100, help="episodes per pair (default: 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the episodes (default: 0)")
    p.add_argument("--preset", default="uavmesh", help="uavmesh (default) or thesis-2022")
    p.add_argument(
        "--turn-taking",
        action="store_true",
        help="plan in turns (needs a trained policy with a critic)",
    )
    p.add_argument(
        "--eval-decay",
        action="store_true",
        help="decay the whole map, wind included, by (1 - 0.003 dt) every step, as the thesis "
        "author's evaluation did (evaluation only; compare with the thesis table)",
    )
    p.add_argument(
        "--full-map", action="store_true", help="give policies the whole map instead of the window"
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object per (policy, uavs) instead of a table",
    )
    p.add_argument("--plot", metavar="DIR", help="write trajectory and reward plots into DIR")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default: 1)")
    p.add_argument(
        "--ray",
        nargs="?",
        const="local",
        metavar="ADDRESS",
        help="run the episodes as Ray tasks instead of --workers: a local Ray, or the cluster "
        "at ADDRESS (e.g. ray://head:10001 or auto); needs the cluster extra "
        "(pip install -e '.[cluster]')",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=run)


def _file_above(directory: str) -> str | None:
    """The nearest existing path at or above ``directory`` when it is not a directory."""
    from pathlib import Path

    path = Path(directory)
    above = next((p for p in (path, *path.parents) if p.exists()), None)
    return str(above) if above is not None and not above.is_dir() else None


def _table(rows: list[dict[str, Any]]) -> str:
    head = (
        f"{'policy':<12} {'uavs':>4} {'reward':>18} {'per uav':>8} {'crash':>6} "
        f"{'H removed':>9} {'wind rmse':>9}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['policy']:<12} {r['uavs']:>4} "
            f"{r['reward_mean']:>9.1f} ± {r['reward_std']:<6.1f} {r['reward_per_uav']:>8.1f} "
            f"{r['crash_rate']:>6.1%} {r['entropy_removed']:>9.1%} {r['wind_rmse']:>9.4f}"
        )
    return "\n".join(lines)


def _evaluate(args: argparse.Namespace, preset: Any, progress: Any) -> list[Any]:
    from uavmesh.plan.evaluation import evaluate

    return evaluate(
        args.policy,
        args.uavs,
        episodes=args.episodes,
        seed=args.seed,
        preset=preset,
        turn_taking=args.turn_taking,
        workers=args.workers,
        window=not args.full_map,
        keep_trajectories=args.plot is not None,
        progress=progress,
        eval_decay=args.eval_decay,
        ray_address=args.ray,
    )


def run(args: argparse.Namespace) -> int:
    from uavmesh.plan.errors import ClusterError, PlanError
    from uavmesh.plan.evaluation import make_planner, plot_results
    from uavmesh.plan.presets import get_preset
    from uavmesh.plan.registry import PolicySpec, build_policy

    if args.episodes < 1 or args.workers < 1:
        print("uavmesh evaluate: error: --episodes and --workers must be >= 1", file=sys.stderr)
        return EXIT_USAGE
    if args.seed < 0:
        print("uavmesh evaluate: error: --seed must be >= 0", file=sys.stderr)
        return EXIT_USAGE
    if args.plot and _file_above(args.plot):  # before the episodes, not after
        print(f"uavmesh evaluate: error: --plot {args.plot}: {_file_above(args.plot)} is a file,"
              " not a directory", file=sys.stderr)
        return EXIT_USAGE
    if args.ray is not None and args.workers != 1:
        print("uavmesh evaluate: give --ray or --workers, not both", file=sys.stderr)
        return EXIT_USAGE
    try:
        if args.ray is not None:
            from uavmesh.plan.cluster import require_ray

            require_ray()
        preset = get_preset(args.preset)
        for name in args.policy:  # fail before any work (and before the progress bar)
            spec = PolicySpec(preset, window=not args.full_map)
            make_planner([build_policy(name, spec)], args.turn_taking)
    except PlanError as exc:
        print(f"uavmesh evaluate: error: {exc}", file=sys.stderr)
        return EXIT_USAGE

    from tqdm import tqdm

    total = len(args.policy) * len(args.uavs) * args.episodes
    with tqdm(
        total=total,
        unit="ep",
        desc=f"evaluate {preset.name}",
        file=sys.stderr,
        disable=args.no_progress,
    ) as bar:
        try:
            results = _evaluate(args, preset, bar.update)
        except ClusterError as exc:
            print(f"uavmesh evaluate: {exc}", file=sys.stderr)
            return EXIT_FAILURE
    rows = [r.to_json() for r in results]
    if args.json:
        for row in rows:
            print(json.dumps(row))
    else:
        decay = ", evaluation decay" if args.eval_decay else ""
        print(f"preset {preset.name}, {args.episodes} episodes, seed {args.seed}{decay}")
        print(_table(rows))
    if args.plot:
        for path in plot_results(results, args.plot):
            print(f"wrote {path}", file=sys.stderr)
    return 0
