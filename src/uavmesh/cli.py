"""The ``uavmesh`` command.

Each subpackage that offers commands has a ``cli`` module with ``register(subparsers)``.
Those modules import only ``argparse`` at top level and import their heavy machinery inside
the handler, so ``uavmesh --help`` stays fast and one broken extra never breaks every command.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from uavmesh import __version__
from uavmesh.errors import UavmeshError

# Order is the order of ``uavmesh --help``.
COMMAND_MODULES: tuple[str, ...] = (
    "uavmesh.codec.cli",
    "uavmesh.link.cli",
    "uavmesh.radio.cli",
    "uavmesh.uav.cli",
    "uavmesh.ground.cli",
    "uavmesh.plan.cli",
    "uavmesh.plan.train_cli",
    "uavmesh.mission.cli",
    "uavmesh.dashboard.cli",
)

EXIT_USAGE = 2
EXIT_ERROR = 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uavmesh",
        description="Real-time contaminant mapping with fixed-wing UAVs over a DigiMesh mesh.",
    )
    parser.add_argument("--version", action="version", version=f"uavmesh {__version__}")
    parser.add_argument(
        "--log-level",
        default="WARNING",
        choices=["DEBUG", "INFO", "WARNING", "ERROR"],
        help="logging threshold (default: WARNING)",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=getattr(logging, args.log_level),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        code: int = args.handler(args)
    except UavmeshError as exc:
        print(f"uavmesh {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        return 130
    return code


if __name__ == "__main__":
    sys.exit(main())
