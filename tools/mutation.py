"""Mutation testing of uavmesh's core modules with mutmut (v3), one group at a time.

Each group mutates a few core modules and runs only that group's own fast tests, so a
group finishes in minutes rather than running the whole suite once per mutant. Results
stay in ``mutants/<group>/`` and mutmut resumes where it stopped: rerun a group after
adding tests and only the mutants whose tests changed run again.

    python tools/mutation.py                  # every group, in order
    python tools/mutation.py codec link       # some groups
    python tools/mutation.py --results codec  # the survivors of a group
    python tools/mutation.py --summary        # verdict counts of every group run so far
    python tools/mutation.py --list           # the groups
    python tools/mutation.py --rerun belief NAME...  # rerun some mutants, keep the rest

mutmut forgets every verdict of the functions an edited test file covers (and all of them
when its config changes), so after adding tests ``--rerun`` runs only the named survivors and
puts back the other verdicts it kept (adding tests cannot turn a kill into a survivor).

Not part of CI (the full run takes over an hour on two cores). Survivors judged
equivalent are recorded, with the reason, in tools/mutation-equivalent.md.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclasses.dataclass(frozen=True)
class Group:
    """Modules mutated together (globs relative to the repo root) and the tests that judge them."""

    modules: tuple[str, ...]
    tests: tuple[str, ...]


OTHER_RADIO_TYPES = (
    "environ_msgs/msg/Wind",
    "environ_msgs/msg/Gas",
    "sensor_msgs/msg/NavSatFix",
    "uavmesh_msgs/msg/RollPlan",
)

# Smallest first: the cheap groups give a score early.
GROUPS: dict[str, Group] = {
    "gpstime": Group(
        ("src/uavmesh/uav/gpstime.py", "src/uavmesh/uav/queues.py"),
        ("tests/uav/test_gpstime.py", "tests/uav/test_codes_queues.py"),
    ),
    "geofence": Group(
        ("src/uavmesh/plan/aircraft.py", "src/uavmesh/sim/guard.py"),
        ("tests/plan/test_aircraft.py", "tests/sim/test_guard.py"),
    ),
    "codec": Group(
        ("src/uavmesh/codec/fieldtypes.py", "src/uavmesh/codec/layout.py"),
        (
            "tests/codec/test_fieldtypes.py",
            "tests/codec/test_layout.py",
            "tests/codec/test_cli.py",
            "tests/codec/test_roundtrip.py::test_typestore_has_many_transmittable_types",
            "tests/codec/test_roundtrip.py::test_roundtrip_truncated_imu[100]",
            # The round trip of all 134 types takes 85 s, paid by every survivor: these small
            # types hold every struct code (? B b h H i I q Q f d), with and without a header
            # (the 73-byte Imu truncation is also in test_layout.py, in a fraction of the time).
            *(
                f"tests/codec/test_roundtrip.py::test_roundtrip_every_type[{name}]"
                for name in (
                    "sensor_msgs/msg/NavSatFix",
                    "sensor_msgs/msg/Imu",
                    "environ_msgs/msg/Pth",
                    "nav_msgs/msg/MapMetaData",
                    "rcl_interfaces/msg/ParameterDescriptor",
                    "rcl_interfaces/msg/IntegerRange",
                    "lifecycle_msgs/msg/TransitionEvent",
                    "std_msgs/msg/Int16",
                    "std_msgs/msg/Empty",
                )
            ),
        ),
    ),
    "belief": Group(("src/uavmesh/plan/belief.py",), ("tests/plan/test_belief.py",)),
    "sim": Group(
        ("src/uavmesh/plan/sim.py",),
        (
            "tests/plan/test_sim.py",
            "tests/plan/test_env.py",
            "tests/plan/test_multi.py",
            # The wrappers' API checkers (gymnasium, pettingzoo: 5-8 s each) test env.py and
            # multi.py, not the dynamics; a surviving mutant would pay for them every time.
            "--deselect=tests/plan/test_env.py::test_checkers_and_spaces",
            "--deselect=tests/plan/test_multi.py::test_pettingzoo_api",
        ),
    ),
    "link": Group(
        (
            "src/uavmesh/link/frames.py",
            "src/uavmesh/link/signing.py",
            "src/uavmesh/link/tracker.py",
            "src/uavmesh/link/sender.py",
            "src/uavmesh/link/receiver.py",
            "src/uavmesh/link/endpoint.py",
            "src/uavmesh/link/packing.py",
            "src/uavmesh/link/limits.py",
            "src/uavmesh/link/marks.py",
            "src/uavmesh/link/refusals.py",
            "src/uavmesh/link/sources.py",
        ),
        (
            "tests/link/test_link_frames.py",
            "tests/link/test_link_signing.py",
            "tests/link/test_link_tracker.py",
            "tests/link/test_link_sender.py",
            "tests/link/test_link_receiver.py",
            "tests/link/test_link_endpoint.py",
            "tests/link/test_link_channel.py",
            "tests/link/test_link_packing.py",
            "tests/link/test_link_guard.py",
            "tests/link/test_link_limits.py",
            "tests/link/test_link_marks.py",
            "tests/link/test_link_refusals.py",
            "tests/link/test_link_sources.py",
            # The fuzz targets (40 s) only check that decoding never raises and the counters
            # add up, which these tests assert on chosen inputs; test_link_cli.py tests cli.py.
            # 100 k spoofed sources (10-30 s, reached by every receiver mutant) is the scale
            # test; test_link_receiver.py evicts and expires sources with small limits.
            "--deselect=tests/link/test_link_guard.py::test_100k_spoofed_sources_lock_nobody_out",
            # The packing round trips of the other radio types (1-2 s each, reached by every
            # receiver mutant) vary only the layout, the codec group's; Pth is packed here.
            *(
                f"--deselect=tests/link/test_link_packing.py::{test}[{name}]"
                for test, names in (
                    ("test_split_packed_inverts_concatenation", OTHER_RADIO_TYPES),
                    (
                        "test_pack_split_round_trip",
                        [f"{t}-{s}" for t in OTHER_RADIO_TYPES for s in ("signed", "unsigned")],
                    ),
                )
                for name in names
            ),
        ),
    ),
    "store": Group(
        (
            "src/uavmesh/ground/store/tables.py",
            "src/uavmesh/ground/store/sql.py",
            "src/uavmesh/ground/store/sqlite.py",
            "src/uavmesh/ground/store/url.py",
            "src/uavmesh/ground/store/registry.py",
            "src/uavmesh/ground/ingest.py",
        ),
        (
            "tests/ground/test_store.py",
            "tests/ground/store",
            # Ingest without threads first (mutmut runs the fastest covering tests first): the
            # live station's tests then judge only what these miss, as a live writer retries a
            # failing store until close gives up (30 s), which a mutant pays as a timeout.
            "tests/ground/test_ingest.py",
            "tests/ground/test_station.py",
            # The same suite on PostgreSQL starts a server (initdb, ~10 s) in every mutant's
            # session; ground/store/postgres.py is not mutated, the SQL it shares is (SQLite).
            "-k",
            "not postgres",
        ),
    ),
}


def configure_mutmut(name: str) -> None:
    """Narrow the [tool.mutmut] config of pyproject.toml to one group, in this process."""
    from mutmut import configuration

    group = GROUPS[name]
    base = configuration._load_config()
    mutants_dir = base.mutants_dir / name
    resolved = (Path.cwd() / mutants_dir).resolve()
    # mutmut has no per-run config switch; its config object is the one place to narrow it.
    configuration._config = dataclasses.replace(
        base,
        only_mutate=list(group.modules),
        pytest_add_cli_args_test_selection=list(group.tests),
        mutants_dir=mutants_dir,
        resolved_mutated_source_paths=[(resolved / p).resolve() for p in base.source_paths],
        log_file_path=str(mutants_dir / "mutmut-debug.log"),
    )


def meta_files(name: str) -> list[Path]:
    """The per-module verdict files mutmut keeps for a group."""
    return sorted((ROOT / "mutants" / name).rglob("*.py.meta"))


def saved_verdicts(name: str) -> dict[Path, dict[str, int | None]]:
    return {path: json.loads(path.read_text())["exit_code_by_key"] for path in meta_files(name)}


def restore_verdicts(saved: dict[Path, dict[str, int | None]], rerun: set[str]) -> None:
    """Put back the verdicts mutmut reset, except those of the mutants just rerun."""
    for path, old in saved.items():
        meta = json.loads(path.read_text())
        verdicts = meta["exit_code_by_key"]
        for key, code in old.items():
            if key not in rerun and verdicts.get(key) is None:
                verdicts[key] = code
        path.write_text(json.dumps(meta, indent=4))


def rerun_mutants(name: str, mutants: list[str], max_children: int) -> int:
    saved = saved_verdicts(name)
    code = run_group(name, ["run", "--max-children", str(max_children), *mutants])
    restore_verdicts(saved, set(mutants))
    return code


def summary(name: str) -> str:
    """Verdict counts of a group (mutmut's status names)."""
    from mutmut.stats import status_by_exit_code

    counts: collections.Counter[str] = collections.Counter()
    for verdicts in saved_verdicts(name).values():
        counts.update(status_by_exit_code[code] for code in verdicts.values())
    total = sum(counts.values())
    return f"{name}: {total} mutants, " + ", ".join(f"{n} {s}" for s, n in counts.most_common())


def run_in_process(name: str, mutmut_args: list[str]) -> int:
    from mutmut.__main__ import cli

    configure_mutmut(name)
    try:
        cli(mutmut_args, standalone_mode=False)
    except SystemExit as exit_:
        return int(exit_.code or 0)
    return 0


def run_group(name: str, mutmut_args: list[str]) -> int:
    """One fresh interpreter per group: mutmut keeps its config and state in module globals."""
    started = time.monotonic()
    code = subprocess.call(
        [sys.executable, __file__, "--in-process", name, "--", *mutmut_args], cwd=ROOT
    )
    minutes = (time.monotonic() - started) / 60
    print(f"== {name}: mutmut {' '.join(mutmut_args)} exited {code} after {minutes:.1f} min")
    return code


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("groups", nargs="*", help="groups to run (default: all)")
    parser.add_argument("--results", action="store_true", help="list survivors, run nothing")
    parser.add_argument("--list", action="store_true", help="list the groups")
    parser.add_argument("--summary", action="store_true", help="verdict counts, run nothing")
    parser.add_argument(
        "--rerun", metavar="GROUP", help="rerun the mutants named after it in GROUP only"
    )
    parser.add_argument("--max-children", type=int, default=1, help="parallel mutants")
    parser.add_argument("--in-process", metavar="GROUP", help=argparse.SUPPRESS)
    argv = sys.argv[1:]
    split = argv.index("--") if "--" in argv else len(argv)
    args = parser.parse_args(argv[:split])
    mutmut_args = argv[split + 1 :]
    if args.in_process:
        return run_in_process(args.in_process, mutmut_args)
    if args.list:
        for name, group in GROUPS.items():
            print(f"{name}: {' '.join(group.modules)}  <-  {' '.join(group.tests)}")
        return 0
    if args.rerun:
        if args.rerun not in GROUPS or not args.groups:
            parser.error("--rerun takes a group (see --list) and the mutants to rerun")
        return rerun_mutants(args.rerun, args.groups, args.max_children)
    if args.summary:
        for name in args.groups or GROUPS:
            print(summary(name))
        return 0
    unknown = set(args.groups) - GROUPS.keys()
    if unknown:
        parser.error(f"unknown group(s): {', '.join(sorted(unknown))}; see --list")
    command = ["results"] if args.results else ["run", "--max-children", str(args.max_children)]
    codes = [run_group(name, command) for name in args.groups or GROUPS]
    return max(codes, default=0)


if __name__ == "__main__":
    sys.exit(main())
