"""``uavmesh mission``: fly a simulated fleet over the emulated mesh, plan from what arrives."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from uavmesh.mission.config import MissionConfig

EXIT_USAGE = 2
EXIT_ERROR = 1
DEFAULT_SPEED = 5.0

_EPILOG = """\
Starts the mesh emulator (ground station, the aircraft, optionally a relay), one `uavmesh uav`
node per aircraft with simulated GPS / wind / PTH / gas sensors, the ground station on the
store and the ground-side planner, all on one simulated clock running --speed times faster
than real time. The planner builds its map from the rows the ground station stored and
uplinks each aircraft's next roll plan over the same mesh. At the end DIR holds report.md
(with figures), summary.json, the database (mission.sqlite), the flight logs (flights/) and
the node configurations (config/).

examples:
  uavmesh mission                                  # 3 UAVs, 300 s, SAC, ~65 s of wall time
  uavmesh mission --uavs 2 --duration 60 --policy lawnmower --out /tmp/m1
  uavmesh mission --relay --cut-uplink-at 150      # lose the uplink half-way
"""


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def _speed(text: str) -> float:
    """``--speed``: a positive number, or ``max`` (as fast as the machine keeps up)."""
    from uavmesh.mission.config import MAX_SPEED

    return MAX_SPEED if text == "max" else _positive_float(text)


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def register(subparsers: argparse._SubParsersAction) -> None:
    from uavmesh.dashboard.cli import add_live_options
    from uavmesh.plan.registry import DEFAULT_MISSION_POLICY, policy_names

    p = subparsers.add_parser(
        "mission",
        help="fly a simulated fleet over the emulated mesh, mapping wind and a gas plume",
        description="Real-time contaminant mapping in one command: simulated fleet, emulated "
        "DigiMesh mesh, ground station, ground-side planner, report.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--uavs", type=int, default=3, metavar="N", help="aircraft (default 3)")
    p.add_argument("--duration", type=_positive_float, default=300.0, metavar="S",
                   help="simulated seconds (default 300)")
    p.add_argument("--speed", type=_speed, default=None, metavar="X|max",
                   help="the most simulated seconds per wall second; the mission slows down"
                   f" while the machine falls behind (default {DEFAULT_SPEED:g}; max: as fast"
                   " as it keeps up)")
    p.add_argument("--fixed-speed", action="store_true",
                   help="never slow down (delays then grow with the machine's load)")
    p.add_argument("--policy", default=DEFAULT_MISSION_POLICY, metavar="NAME|DIR",
                   help=f"planner: {', '.join(policy_names(mission=True))} (default "
                   f"{DEFAULT_MISSION_POLICY}; sac: the shipped policy, turn-taking) or a trained "
                   "policy directory")
    p.add_argument("--preset", default="uavmesh", help="POMDP preset (default uavmesh)")
    p.add_argument("--relay", action="store_true",
                   help="add a relay half-way between the ground station and the map")
    p.add_argument("--seed", type=int, default=1,
                   help="seed of the world and the radio (default 1)")
    p.add_argument("--db", metavar="URL", help="store (default sqlite:///DIR/mission.sqlite)")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="output directory, new or empty (default ./mission-<UTC time>)")
    p.add_argument("--realtime", action="store_true",
                   help="run at speed 1 (hardware in the loop)")
    p.add_argument("--cut-uplink-at", type=_non_negative_float, metavar="S",
                   help="send no plans after S simulated seconds (a lost uplink)")
    p.add_argument("--ground-distance", type=_non_negative_float, default=2000.0, metavar="M",
                   help="metres from the map's south edge to the ground station (default 2000)")
    p.add_argument("--quiet", action="store_true", help="no live view")
    fleet = p.add_mutually_exclusive_group()
    fleet.add_argument("--processes", dest="processes", action="store_true", default=False,
                       help="run the mesh emulator and each aircraft as its own process "
                       "(`uavmesh mesh`, `uavmesh uav`), as on hardware")
    fleet.add_argument("--in-process", dest="processes", action="store_false",
                       help="run the mesh and the aircraft as threads of this process "
                       "(the default)")
    add_live_options(p)
    p.set_defaults(handler=run_mission_command)


def _error(message: object) -> None:
    print(f"uavmesh mission: error: {message}", file=sys.stderr)


def build_config(args: argparse.Namespace, out: Path) -> MissionConfig:
    from uavmesh.mission.config import MissionConfig

    if args.realtime and args.speed not in (None, 1.0):
        from uavmesh.mission.errors import MissionConfigError

        raise MissionConfigError("--realtime runs at speed 1; leave out --speed")
    speed = 1.0 if args.realtime else (args.speed or DEFAULT_SPEED)
    return MissionConfig(
        uavs=args.uavs, duration_s=args.duration, speed=speed, policy=args.policy,
        preset=args.preset, relay=args.relay, seed=args.seed, out_dir=out, db_url=args.db,
        realtime=args.realtime, paced=not args.fixed_speed, cut_uplink_at_s=args.cut_uplink_at,
        ground_distance_m=args.ground_distance, view="off" if args.quiet else "auto",
        processes=args.processes,
    )


def run_mission_command(args: argparse.Namespace) -> int:
    from uavmesh.dashboard.cli import check_live_options, live_views
    from uavmesh.dashboard.errors import ListenAddressError
    from uavmesh.mission.errors import MissionConfigError
    from uavmesh.mission.outdir import check_db, check_out_dir, default_out_dir
    from uavmesh.mission.runner import run_mission

    out = args.out if args.out is not None else default_out_dir()
    problem = check_out_dir(out) or check_db(args.db)
    if problem:
        _error(problem)
        return EXIT_USAGE
    try:
        config = build_config(args, out)
        check_live_options(args)
    except (MissionConfigError, ListenAddressError) as exc:
        _error(exc)
        return EXIT_USAGE
    with live_views(args, db_url=config.db) as sink:
        result = run_mission(config, live=sink)
    rmse = "-" if result.wind_rmse is None else f"{result.wind_rmse:.3f} cells/s"
    print(f"information gain {100 * result.information_gain:.1f} %  wind RMSE {rmse}  "
          f"wall {result.wall_s:.1f} s  rounds {result.rounds}")
    print(f"report: {result.files.get('report', out / 'report.md')}")
    if result.planner_error:
        _error(f"the planner failed: {result.planner_error}")
        return EXIT_ERROR
    if result.fleet_error:
        _error(f"the fleet failed: {result.fleet_error}")
        return EXIT_ERROR
    return 130 if result.interrupted else 0
