"""The ``uavmesh`` command.

Each subpackage that offers commands has a ``cli`` module with ``register(subparsers)``.
Those modules import only ``argparse`` at top level and import their heavy machinery inside
the handler, so ``uavmesh --help`` stays fast and one broken extra never breaks every command.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from uavmesh import __version__
from uavmesh.errors import ConfigError, UavmeshError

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
EXIT_CLOSED_PIPE = 141
"""What a shell reports for a writer killed by SIGPIPE (``uavmesh query | head``)."""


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
    """Run one command: exit 2 on an operator error (bad option, config or path), 1 when the
    command failed, with one ``uavmesh <command>: error: ...`` line and no traceback."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=getattr(logging, args.log_level),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        code: int = args.handler(args)
    except BrokenPipeError:
        return _closed_pipe()
    except ConfigError as exc:
        return _error(args.command, exc, EXIT_USAGE)
    except UavmeshError as exc:
        return _error(args.command, exc, EXIT_ERROR)
    except OSError as exc:
        if exc.filename is None:  # not a path the operator gave: a bug or the system's
            raise
        return _error(args.command, f"{exc.filename}: {exc.strerror or exc}", EXIT_USAGE)
    except KeyboardInterrupt:
        return 130
    return code


def _error(command: str, message: object, code: int) -> int:
    print(f"uavmesh {command}: error: {message}", file=sys.stderr)
    return code


def _closed_pipe() -> int:
    """The reader went away (``| head``): stop quietly. Python would complain again while
    flushing stdout at exit, so stdout is pointed at /dev/null first."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout without a file descriptor
        pass
    return EXIT_CLOSED_PIPE


if __name__ == "__main__":
    sys.exit(main())
