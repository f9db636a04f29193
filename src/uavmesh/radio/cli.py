"""``uavmesh mesh``: run a mesh of virtual XBee DigiMesh modules on pseudo-terminals."""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from typing import Any

EXIT_USAGE = 2

_EPILOG = """\
Each node becomes a pseudo-terminal that speaks the XBee API frame protocol, with a
symlink DIR/NAME to it; open that path with digi-xbee (DigiMeshDevice(port, baud)) or
uavmesh.radio.XBeeTransport as if it were a real module. One JSON line per node is printed:
{"name": ..., "address": "<16 hex>", "port": "DIR/NAME"}. Runs until SIGINT or SIGTERM,
then removes everything it created.

example:
  uavmesh mesh --node ground:0,0 --node relay:1500,0,100 --node uav1:3000,0,120 \
      --dir /tmp/mesh
"""


def _node_spec(text: str) -> tuple[str, tuple[float, float, float]]:
    name, sep, coords = text.partition(":")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME:X,Y[,Z], got {text!r}")
    if not re.fullmatch(r"[A-Za-z0-9_.-]{1,20}", name):
        raise argparse.ArgumentTypeError(
            f"node names are 1-20 characters of [A-Za-z0-9_.-]: {name!r}"
        )
    try:
        values = [float(v) for v in coords.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"bad coordinates in {text!r}") from None
    if len(values) not in (2, 3):
        raise argparse.ArgumentTypeError(f"expected 2 or 3 coordinates in {text!r}")
    if len(values) == 2:
        values.append(0.0)
    return name, (values[0], values[1], values[2])


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError("must be > 0")
    return value


def add_mesh_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--node",
        action="append",
        type=_node_spec,
        required=True,
        metavar="NAME:X,Y[,Z]",
        help="a virtual module and its position in metres (repeat for each node)",
    )
    parser.add_argument("--dir", required=True, help="directory for the port symlinks")
    parser.add_argument(
        "--np", type=int, default=256, help="maximum RF payload NP (default 256; 73 = XBee 3)"
    )
    parser.add_argument(
        "--range", type=_positive, default=4000.0, metavar="M",
        help="maximum range in metres (default 4000)"
    )
    parser.add_argument("--seed", type=int, default=None, help="seed of all randomness")
    parser.add_argument("--api-mode", type=int, choices=(1, 2), default=1,
                        help="AP of every node (default 1)")
    parser.add_argument(
        "--time-scale",
        type=_positive,
        default=1.0,
        help="divide modelled delays by this (simulated time N times faster; default 1)",
    )
    parser.add_argument(
        "--data-rate", type=_positive, default=200_000.0,
        help="RF data rate in bit/s (default 200000)"
    )
    parser.add_argument(
        "--clock",
        metavar="FILE",
        help="once FILE exists, model time on the simulated clock shared through it "
        "(`uavmesh mission --processes`) instead of --time-scale",
    )
    parser.add_argument(
        "--positions",
        metavar="FILE",
        help='move the nodes as FILE says ({"NAME": [x, y, z], ...}, metres; re-read when '
        "it changes)",
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "mesh",
        help="run a mesh of virtual XBee DigiMesh modules on pseudo-terminals",
        description="Run a mesh of virtual XBee DigiMesh modules on pseudo-terminals.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_mesh_arguments(parser)
    parser.set_defaults(handler=run_mesh)


def run_mesh(args: argparse.Namespace) -> int:
    import dataclasses
    import json
    import logging
    import os
    import signal
    import threading
    from pathlib import Path

    from uavmesh.radio.emulator import EmulatorConfig, LinkModel, MeshEmulator
    from uavmesh.radio.errors import EmulatorError

    log = logging.getLogger(__name__)
    nodes: list[tuple[str, tuple[float, float, float]]] = args.node
    names = [name for name, _ in nodes]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        print(
            f"uavmesh mesh: error: duplicate node names: {', '.join(duplicates)}", file=sys.stderr
        )
        return EXIT_USAGE
    try:
        config = EmulatorConfig(
            link=dataclasses.replace(
                LinkModel(), max_range_m=args.range, data_rate_bps=args.data_rate
            ),
            max_payload=args.np,
            api_mode=args.api_mode,
            seed=args.seed,
            time_scale=args.time_scale,
        )
    except ValueError as exc:
        print(f"uavmesh mesh: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    directory = Path(args.dir)
    if directory.exists() and not directory.is_dir():
        print(f"uavmesh mesh: error: {directory} is not a directory", file=sys.stderr)
        return EXIT_USAGE
    existing = [
        directory / n for n in names if (directory / n).exists() or (directory / n).is_symlink()
    ]
    if existing:
        print(
            "uavmesh mesh: error: refusing to overwrite existing files: "
            + ", ".join(str(p) for p in existing),
            file=sys.stderr,
        )
        return EXIT_USAGE
    created_dir = not directory.exists()
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"uavmesh mesh: error: cannot create {directory}: {exc}", file=sys.stderr)
        return EXIT_USAGE

    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    emulator = MeshEmulator(config, link_dir=directory)
    try:
        try:
            for name, position in nodes:
                emulator.add_node(name, position)
        except (EmulatorError, ValueError) as exc:
            print(f"uavmesh mesh: error: {exc}", file=sys.stderr)
            return EXIT_USAGE if isinstance(exc, ValueError) else 1
        emulator.start()
        log.info("mesh emulator running, seed %d", emulator.seed)
        for info in emulator.nodes():
            line = {"name": info.name, "address": str(info.address), "port": info.port}
            print(json.dumps(line), flush=True)
        _follow(emulator, args, stop)
        return 0
    finally:
        emulator.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if created_dir:
            try:
                os.rmdir(directory)
            except OSError:
                log.warning("left %s in place (not empty)", directory)


def _follow(emulator: Any, args: argparse.Namespace, stop: Any) -> None:
    """Until ``stop``: follow the shared clock and the positions file, if given."""
    from pathlib import Path

    from uavmesh.clockshare import ClockFollower

    clock_file = None if args.clock is None else Path(args.clock)
    positions = None if args.positions is None else Path(args.positions)
    follower: ClockFollower | None = None
    seen = -1
    poll = 0.5 if clock_file is None and positions is None else 0.05
    try:
        while not stop.wait(poll):
            if follower is None and clock_file is not None and clock_file.exists():
                follower = ClockFollower(clock_file)
                emulator.follow_clock(follower.start())
            if positions is not None:
                seen = _move(emulator, positions, seen)
    finally:
        if follower is not None:
            follower.stop()


def _move(emulator: Any, path: Any, seen: int) -> int:
    """Apply the positions in ``path`` if it changed since ``seen`` (its mtime); the mtime."""
    import json
    import logging

    try:
        mtime = path.stat().st_mtime_ns
        if mtime == seen:
            return seen
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return seen
    for name, position in doc.items():
        try:
            emulator.move(name, position)
        except (KeyError, ValueError) as exc:
            logging.getLogger(__name__).warning("cannot move %s: %s", name, exc)
    return int(mtime)


def main(argv: Sequence[str] | None = None) -> int:
    """Standalone entry point (``python -m uavmesh.radio.cli mesh ...``)."""
    import logging

    parser = argparse.ArgumentParser(prog="uavmesh")
    parser.add_argument("--log-level", default="WARNING")
    subparsers = parser.add_subparsers(dest="command", required=True)
    register(subparsers)
    args = parser.parse_args(argv)
    logging.basicConfig(level=getattr(logging, str(args.log_level).upper(), logging.WARNING))
    from uavmesh.radio.errors import RadioError

    try:
        code: int = args.handler(args)
    except RadioError as exc:
        print(f"uavmesh {args.command}: error: {exc}", file=sys.stderr)
        return 1
    return code


if __name__ == "__main__":
    sys.exit(main())
