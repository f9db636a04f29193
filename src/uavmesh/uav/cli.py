"""``uavmesh uav`` (run an aircraft's node) and ``uavmesh new-sensor`` (scaffold a sensor)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

EXIT_USAGE = 2
EXIT_ERROR = 1

_UAV_EPILOG = """\
The node runs its sensors, logs every message to <log.dir>/<hostname>/<UTC start>.mcap and
transmits through the XBee module on [radio] port (a serial device or a `uavmesh mesh` port)
until SIGINT / SIGTERM or --duration. On exit it prints one JSON object of counters.

example: uavmesh uav --config plane.toml --duration 60
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    uav = subparsers.add_parser(
        "uav",
        help="run the on-board node of one aircraft (sensors, flight log, transmitter)",
        description="Run the on-board node of one aircraft.",
        epilog=_UAV_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    uav.add_argument("--config", required=True, type=Path, metavar="FILE", help="node TOML file")
    uav.add_argument(
        "--duration", type=float, default=None, metavar="S", help="stop after S seconds"
    )
    uav.add_argument("--check", action="store_true", help="validate the config and exit")
    uav.add_argument(
        "--clock",
        type=Path,
        metavar="FILE",
        help="run on the simulated clock shared through FILE (written by `uavmesh mission "
        "--processes`); the node starts once FILE exists",
    )
    uav.add_argument(
        "--status",
        type=Path,
        metavar="FILE",
        help="keep a JSON status of the node in FILE (position, transmit backlog; at exit the "
        "flight flown and the plans received)",
    )
    uav.set_defaults(handler=run_uav)

    new = subparsers.add_parser(
        "new-sensor",
        help="write a runnable sensor module and its test",
        description="Write <dir>/<name>.py (a Sensor subclass) and <dir>/test_<name>.py.",
    )
    new.add_argument("name", metavar="NAME", help="sensor name, e.g. pth_probe or PthProbe")
    new.add_argument(
        "--type",
        required=True,
        dest="type_name",
        metavar="TYPE",
        help="message type, e.g. environ_msgs/msg/Pth",
    )
    new.add_argument("--topic", required=True, metavar="TOPIC", help="topic, e.g. pth")
    new.add_argument(
        "--dir",
        type=Path,
        default=Path("."),
        metavar="DIR",
        help="where to write the files (default: .)",
    )
    new.add_argument(
        "--msg-path",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="extra directory of <pkg>/msg/<Type>.msg files (repeatable)",
    )
    new.set_defaults(handler=run_new_sensor)


def _log_dir_problem(flight_dir: Path) -> str | None:
    """Why the flight-log folder cannot be created and written (None: it can)."""
    import os

    try:
        flight_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"cannot create {flight_dir}: {exc.strerror or exc}"
    if not os.access(flight_dir, os.W_OK | os.X_OK):
        return f"{flight_dir} is not writable"
    return None


def _at(path: Path, exc: Exception) -> str:
    """``exc``'s message, led by ``path`` unless it already names it."""
    message = str(exc)
    return message if message.startswith(str(path)) else f"{path}: {message}"


def _error(command: str, message: object) -> None:
    print(f"uavmesh {command}: error: {message}", file=sys.stderr)


def run_uav(args: argparse.Namespace) -> int:
    import json
    import signal
    import threading

    from uavmesh.clockshare import ClockFollower
    from uavmesh.errors import UavmeshError
    from uavmesh.sim import SIMULATOR  # the wiring may reach up: ``[sim]`` runs the simulator
    from uavmesh.uav.config import load_config
    from uavmesh.uav.errors import UavConfigError
    from uavmesh.uav.node import UavNode, load_signer_for, open_radio
    from uavmesh.uav.status import StatusWriter, write_status

    try:
        config = load_config(args.config, SIMULATOR.sensor_kinds)
    except UavConfigError as exc:
        _error("uav", _at(args.config, exc))
        return EXIT_USAGE
    if args.check:
        print(json.dumps({"config": str(args.config), "hostname": config.hostname, "ok": True}))
        return 0
    if args.duration is not None and not args.duration > 0:
        _error("uav", "--duration must be > 0")
        return EXIT_USAGE
    problem = _log_dir_problem(config.log.dir / config.hostname)
    if config.log.enabled and problem:
        _error("uav", f"{args.config}: log.dir: {problem}")
        return EXIT_USAGE
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    node: UavNode | None = None
    status: StatusWriter | None = None
    follower: ClockFollower | None = None
    try:
        signer = load_signer_for(config)
        transport = open_radio(config)
    except UavmeshError as exc:  # no such key or port: the operator's to fix
        _error("uav", exc)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        return EXIT_USAGE
    try:
        if args.clock is not None:
            if args.status is not None:
                write_status(args.status, {"hostname": config.hostname, "phase": "ready"})
            if not _wait_for(args.clock, stop):
                return 0
            follower = ClockFollower(args.clock)
        clock = follower.start() if follower is not None else None
        node = UavNode(config, transport=transport, own_transport=True, simulator=SIMULATOR,
                       clock=clock, signer=signer)
        if args.status is not None:
            status = StatusWriter(node, args.status)
        node.start()
        if status is not None:
            status.start()
        stop.wait(args.duration)
        return 0
    except UavmeshError as exc:
        _error("uav", exc)
        return EXIT_ERROR
    finally:
        if node is not None:
            node.stop()
            if status is not None:
                status.finish()
            print(json.dumps(node.stats()), flush=True)
        if follower is not None:
            follower.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _wait_for(path: Path, stop: Any) -> bool:
    """Wait until ``path`` exists; False when stopped first."""
    while not path.exists():
        if stop.wait(0.02):
            return False
    return True


def run_new_sensor(args: argparse.Namespace) -> int:
    from uavmesh.msgs import MsgError, load_typestore
    from uavmesh.uav.errors import NewSensorError
    from uavmesh.uav.newsensor import generate_sensor

    try:
        typestore = load_typestore(args.msg_path)
        made = generate_sensor(typestore, args.name, args.type_name, args.topic, args.dir)
    except (NewSensorError, MsgError) as exc:
        _error("new-sensor", exc)
        return EXIT_USAGE
    print(f"wrote {made.module} ({made.class_name}) and {made.test}")
    print(f'use it with: [[sensor]] kind = "{made.module_name}:{made.class_name}"')
    return 0
