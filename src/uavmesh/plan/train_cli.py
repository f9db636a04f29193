"""``uavmesh train``: train a SAC policy on the exploration POMDP (needs the ``train`` extra)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

EXIT_USAGE = 2


class _DeprecatedFalse(argparse.Action):
    """``store_false`` for an old option name, with a note to use the new one."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs: object) -> None:
        super().__init__(option_strings, dest, nargs=0, default=True, **kwargs)  # type: ignore[arg-type]

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        print(f"uavmesh train: note: {option_string} is deprecated, use --full-map",
              file=sys.stderr)
        setattr(namespace, self.dest, False)


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "train",
        help="train a Soft Actor-Critic planner and export it to ONNX",
        description="Stable-Baselines3 SAC with the thesis hyperparameters (docs/planning.md); "
        "writes checkpoints, eval.jsonl, training.png and actor.onnx/critic.onnx/policy.json to "
        "--out.",
    )
    parser.add_argument("--preset", default="uavmesh", choices=["uavmesh", "thesis-2022"],
                        help="POMDP preset (default: uavmesh)")
    view = parser.add_mutually_exclusive_group()
    view.add_argument(
        "--window",
        dest="window",
        action="store_true",
        default=True,
        help="windowed observation (46 x 46 around the UAV; default)",
    )
    view.add_argument("--full-map", dest="window", action="store_false",
                      help="full-map observation (as evaluate --full-map)")
    view.add_argument("--full", dest="window", action=_DeprecatedFalse,
                      help="deprecated spelling of --full-map")
    parser.add_argument("--steps", type=int, default=200_000,
                        help="environment steps in total (default: 200000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of training (default: 0)")
    parser.add_argument(
        "--out", type=Path, required=True, help="run directory (must be new unless --resume)"
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue from the latest checkpoint in --out"
    )
    parser.add_argument("--eval-every", type=int, default=10_000, metavar="K",
                        help="evaluate every K steps (default: 10000)")
    parser.add_argument("--eval-episodes", type=int, default=10,
                        help="episodes per evaluation (default: 10)")
    parser.add_argument("--learning-starts", type=int, default=10_000,
                        help="random steps before learning (default: 10000)")
    parser.add_argument("--buffer-size", type=int, default=100_000,
                        help="replay buffer size in transitions (default: 100000)")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch CPU threads (default: 1)")
    parser.add_argument(
        "--learning-rate",
        type=float,
        default=None,
        help="Adam learning rate (default: the thesis's 5e-5); with --resume it "
        "changes the rate from the checkpoint on",
    )
    parser.add_argument("--teacher-episodes", type=int, default=0, metavar="N",
                        help="put N episodes of the lookahead planner into the replay buffer "
                        "before SAC learns (default: 0)")
    parser.add_argument("--bc-epochs", type=int, default=0,
                        help="behaviour-cloning epochs of the actor on the teacher's episodes "
                        "(default: 0)")
    parser.add_argument("--dagger-rounds", type=int, default=0, metavar="R",
                        help="after cloning: R rounds of DAgger, the actor flies and the "
                        "teacher labels the states it visits (default: 0)")
    parser.add_argument("--dagger-episodes", type=int, default=4,
                        help="episodes per DAgger round (default: 4)")
    parser.add_argument("--critic-warmup-steps", type=int, default=0, metavar="K",
                        help="critic-only updates on the teacher's episodes after cloning "
                        "(default: 0)")
    parser.add_argument(
        "--select",
        type=int,
        default=0,
        metavar="EPISODES",
        help="instead of training: re-evaluate the newest checkpoints in --out on EPISODES "
        "validation episodes and export the best (fewest crashes, then most reward; default 0:"
        " train)",
    )
    parser.add_argument(
        "--select-last",
        type=int,
        default=10,
        metavar="K",
        help="with --select: how many of the newest checkpoints compete (default 10)",
    )
    parser.add_argument(
        "--select-against",
        default=None,
        metavar="sac|DIR",
        help="with --select: also fly an exported policy (sac: the shipped one of the run's "
        "preset and view) on the same validation episodes and print both",
    )
    parser.set_defaults(handler=run_train)


def _policy_dir(name: str, preset: str, window: bool) -> Path:
    """``sac`` is the shipped policy of ``preset``; anything else a directory."""
    if name == "sac":
        from uavmesh.plan.shipped import shipped_policy_dir

        return shipped_policy_dir(preset, window)
    return Path(name)


def run_train(args: argparse.Namespace) -> int:
    try:
        from uavmesh.plan.sac import TrainConfig, train
        from uavmesh.plan.sac.config import TrainConfigError
        from uavmesh.plan.sac.train import select_checkpoint, validate_policy_dir
    except ImportError as exc:
        print(
            f"uavmesh train: needs the train extra (pip install -e '.[train]'): {exc}",
            file=sys.stderr,
        )
        return EXIT_USAGE
    try:
        if (args.resume or args.select) and (args.out / "config.json").is_file():
            config = TrainConfig.from_json(json.loads((args.out / "config.json").read_text()))
            overrides = {"steps": args.steps}
            if args.learning_rate is not None:
                overrides["learning_rate"] = args.learning_rate
            config = TrainConfig.from_json({**config.to_json(), **overrides})
        else:
            config = TrainConfig(
                out=args.out,
                preset=args.preset,
                window=args.window,
                steps=args.steps,
                seed=args.seed,
                eval_every=args.eval_every,
                eval_episodes=args.eval_episodes,
                learning_starts=args.learning_starts,
                buffer_size=args.buffer_size,
                threads=args.threads,
                teacher_episodes=args.teacher_episodes,
                bc_epochs=args.bc_epochs,
                critic_warmup_steps=args.critic_warmup_steps,
                dagger_rounds=args.dagger_rounds,
                dagger_episodes=args.dagger_episodes,
                **({"learning_rate": args.learning_rate} if args.learning_rate else {}),
            )
        if args.select:
            point = select_checkpoint(config, args.select, last=args.select_last)
            report: dict[str, object] = {"out": str(config.out), "selected": point.__dict__}
            if args.select_against is not None:
                against = _policy_dir(args.select_against, config.preset, config.window)
                other = validate_policy_dir(config, against, args.select)
                report["against"] = {"dir": str(against), **other.__dict__}
            print(json.dumps(report))
            return 0
        result = train(config, resume=args.resume)
    except TrainConfigError as exc:
        print(f"uavmesh train: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    best = result.best
    summary = {
        "out": str(result.out),
        "steps": result.steps,
        "wall_s": round(result.wall_s, 1),
        "best": best.__dict__ if best else None,
    }
    print(json.dumps(summary))
    return 0
