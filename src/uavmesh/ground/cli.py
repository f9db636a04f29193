"""Commands of the ground station: ``ground``, ``query``, ``link-stats``, ``export``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from uavmesh.ground.config import GroundConfig
    from uavmesh.ground.runner import StationTask, TaskFactory
    from uavmesh.ground.store import Store

EXIT_USAGE = 2


def register(subparsers: argparse._SubParsersAction) -> None:
    _register_ground(subparsers)
    _register_query(subparsers)
    _register_link_stats(subparsers)
    _register_export(subparsers)


def _finite(text: str) -> float:
    """A finite number option (no nan, no inf)."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


def _count(text: str) -> int:
    """A non-negative integer option."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _db_option(parser: argparse.ArgumentParser, required: bool = False) -> None:
    parser.add_argument(
        "--db", required=required, metavar="URL",
        help="store URL: sqlite:///PATH (default ./uavmesh.sqlite) or postgresql://...",
    )


def _msg_path_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--msg-path", type=Path, action="append", default=[], metavar="DIR",
        help="extra directory of <pkg>/msg/<Type>.msg files (repeatable)",
    )


def _register_ground(subparsers: argparse._SubParsersAction) -> None:
    from uavmesh.dashboard.cli import add_live_options

    parser = subparsers.add_parser(
        "ground", help="run the ground station (live from the radio, or replay a capture)",
        description="Receive frames from the mesh, decode them and store one row per sample. "
        "With --replay, ingest a JSON Lines capture at full speed, exactly as if live.",
    )
    parser.add_argument("--config", type=Path, metavar="FILE", help="ground.toml")
    parser.add_argument("--replay", type=Path, metavar="CAPTURE", help="ingest this capture")
    _db_option(parser)
    parser.add_argument("--capture", type=Path, metavar="FILE",
                        help="record every received frame here (overrides capture.path)")
    parser.add_argument("--max-payload", type=int, default=256, metavar="N",
                        help="radio payload limit of the capture's radios (replay; default 256)")
    _msg_path_option(parser)
    parser.add_argument("--plan", metavar="POLICY",
                        help="plan for the fleet with this policy (lawnmower, sac, ...; "
                        "overrides plan.policy; needs [plan] uavs and [map] in the config)")
    parser.add_argument("--quiet", action="store_true",
                        help="no live status line (live) or progress lines (replay)")
    add_live_options(parser)
    parser.set_defaults(handler=run_ground)


def _register_query(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "query", help="print stored samples", description="Print stored rows by UAV, topic "
        "and time range (GPS seconds, inclusive), ordered by sample time.",
    )
    _db_option(parser)
    parser.add_argument("--uav", metavar="U", help="only this UAV's rows (default: every UAV)")
    parser.add_argument("--topic", metavar="T",
                        help="only this topic's rows (default: every topic)")
    parser.add_argument("--since", type=_finite, metavar="S",
                        help="from this GPS time, seconds (default: the first row)")
    parser.add_argument("--until", type=_finite, metavar="S",
                        help="up to this GPS time, seconds (default: the last row)")
    parser.add_argument("--latest", action="store_true", help="only the newest row per stream")
    parser.add_argument("--limit", type=_count, metavar="N",
                        help="at most N rows (default: all)")
    fmt = parser.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="a JSON array of objects")
    fmt.add_argument("--csv", action="store_true", help="CSV with a header line")
    parser.set_defaults(handler=run_query)


def _register_link_stats(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "link-stats", help="drops, duplicates, bad frames and delays per UAV and topic",
        description="Link statistics from the store: per (uav, topic) and per UAV (topic '*').",
    )
    _db_option(parser)
    parser.add_argument("--json", action="store_true", help="a JSON array of objects")
    parser.add_argument("--plot", type=Path, metavar="FILE.png",
                        help="save the delay map (NavSatFix positions coloured by delay)")
    parser.set_defaults(handler=run_link_stats)


def _register_export(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "export", help="export stored rows to MCAP (Foxglove) or CSV",
        description="Export every stream: --mcap writes ROS 2 CDR messages with their "
        "definitions; --csv writes one file per stream into DIR.",
    )
    _db_option(parser)
    out = parser.add_mutually_exclusive_group(required=True)
    out.add_argument("--mcap", type=Path, metavar="FILE",
                     help="write one MCAP file (ROS 2 CDR, opens in Foxglove)")
    out.add_argument("--csv", type=Path, metavar="DIR",
                     help="write one CSV file per stream into DIR (created if missing)")
    parser.add_argument("--force", action="store_true",
                        help="overwrite existing output files (default: refuse)")
    _msg_path_option(parser)
    parser.set_defaults(handler=run_export)


def _open_for_reading(url: str | None) -> Store:
    """The store named by ``--db``; one that cannot be opened is the operator's to fix."""
    from uavmesh.ground.errors import GroundConfigError, StoreError
    from uavmesh.ground.store import open_store

    try:
        return open_store(url, create=False)
    except StoreError as exc:
        raise GroundConfigError("--db", str(exc)) from exc


def _usage_error(command: str, message: str) -> int:
    print(f"uavmesh {command}: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def run_ground(args: argparse.Namespace) -> int:
    from uavmesh.dashboard.cli import check_live_options, follow_store
    from uavmesh.dashboard.errors import ListenAddressError
    from uavmesh.ground.errors import GroundConfigError
    from uavmesh.ground.runner import run_live, run_replay

    try:
        if args.replay is not None:
            if args.plan is not None:
                return _usage_error("ground", "--plan runs on the live station, not --replay")
            return run_replay(args)
        if args.config is None:
            return _usage_error("ground", "give --config ground.toml (live) or --replay CAPTURE")
        check_live_options(args)
        return run_live(args, _planner_factory(args.plan),
                        views=lambda store: follow_store(args, store))
    except ListenAddressError as exc:
        return _usage_error("ground", str(exc))
    except GroundConfigError as exc:
        message = str(exc)
        if args.config is not None and not exc.key.startswith("-") and str(args.config) not in \
                message:
            message = f"{args.config}: {message}"
        return _usage_error("ground", message)


def _planner_factory(policy: str | None) -> TaskFactory:
    """The planner loop of ``--plan`` / ``[plan]`` (the wiring reaches up to the mission's
    planner, which ``ground`` itself may not import)."""

    def build(config: GroundConfig, typestore: Any) -> StationTask | None:
        if policy is None and config.plan.policy is None:
            return None  # no plan: the mission's machinery stays unloaded
        from uavmesh.mission.groundplan import StationPlanner, plan_setup

        setup = plan_setup(config, policy)
        return None if setup is None else StationPlanner(setup, typestore)

    return build


def run_query(args: argparse.Namespace) -> int:
    from uavmesh.ground.output import print_rows

    store = _open_for_reading(args.db)
    with store:
        if args.latest:
            rows = iter(store.latest(uav=args.uav, topic=args.topic))
        else:
            rows = store.iter_query(uav=args.uav, topic=args.topic, since=args.since,
                                    until=args.until, limit=args.limit)
        fmt = "json" if args.json else "csv" if args.csv else "text"
        print_rows(rows, fmt, sys.stdout)
    return 0


def run_link_stats(args: argparse.Namespace) -> int:
    import json

    from uavmesh.ground.errors import GroundConfigError
    from uavmesh.ground.output import json_safe
    from uavmesh.ground.stats import format_table, link_stats, plot_delay_map

    if args.plot is not None and not args.plot.parent.is_dir():
        raise GroundConfigError("--plot", f"{args.plot}: directory {args.plot.parent} does not"
                                " exist")
    store = _open_for_reading(args.db)
    with store:
        lines = link_stats(store)
        if args.json:
            print(json.dumps([json_safe(line.as_dict()) for line in lines], indent=1))
        else:
            print(format_table(lines))
        if args.plot is not None:
            points = plot_delay_map(store, str(args.plot))
            print(f"delay map of {points} fixes -> {args.plot}", file=sys.stderr)
    return 0


def run_export(args: argparse.Namespace) -> int:
    from collections import Counter

    from uavmesh.ground.errors import ExportError
    from uavmesh.ground.export import export_csv, export_mcap
    from uavmesh.msgs import load_typestore

    store = _open_for_reading(args.db)
    with store:
        try:
            if args.mcap is not None:
                skipped: Counter[str] = Counter()
                count = export_mcap(store, args.mcap, load_typestore(args.msg_path),
                                    overwrite=args.force, skipped=skipped)
                why = ", ".join(f"{n}: {reason}" for reason, n in sorted(skipped.items()))
                dropped = f" ({sum(skipped.values())} rows skipped, {why})" if skipped else ""
                print(f"{count} messages -> {args.mcap}{dropped}", file=sys.stderr)
            else:
                paths = export_csv(store, args.csv, overwrite=args.force)
                print(f"{len(paths)} CSV files -> {args.csv}", file=sys.stderr)
        except ExportError as exc:
            return _usage_error("export", str(exc))
    return 0
