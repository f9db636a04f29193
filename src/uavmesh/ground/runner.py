"""What ``uavmesh ground`` runs: the live station on an XBee radio, or a capture replay.

The live station can carry a :class:`StationTask` (the planner of ``--plan``, built by the
command's wiring from a layer above): started once the station runs, stopped before it closes.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, closing, contextmanager, nullcontext
from pathlib import Path
from typing import Any, Protocol

from uavmesh.ground.config import GroundConfig, load_config, load_signing_key
from uavmesh.ground.errors import GroundConfigError
from uavmesh.ground.store import Store, open_store, store_options
from uavmesh.timescale import unix_to_gps

log = logging.getLogger(__name__)

STATUS_INTERVAL_S = 1.0
PLAIN_STATUS_EVERY = 10
"""Without a terminal, one status line every this many intervals."""


class StationTask(Protocol):
    """Work that runs on the live station (``uavmesh ground --plan``: the planner loop)."""

    def start(self, station: Any) -> None: ...

    def stop(self) -> None: ...

    def status_line(self) -> str: ...

    def summary(self) -> dict[str, Any]: ...


TaskFactory = Callable[[GroundConfig, Any], StationTask | None]
"""Builds the task from the loaded configuration and typestore (None: no task); raises
:class:`GroundConfigError` naming a bad key, before the radio opens."""


def _config(args: argparse.Namespace) -> GroundConfig:
    return load_config(args.config) if args.config is not None else GroundConfig()


def _open(config: GroundConfig, db: str | None) -> Store:
    """Open the store, passing each configured option only to a backend that takes it."""
    url = db or config.store.db
    takes = store_options(url)
    return open_store(
        url, synchronous=config.store.synchronous if "synchronous" in takes else None,
        password=config.db_password() if "password" in takes else None,
    )


def _signer(config: GroundConfig) -> Any:
    from uavmesh.link.signing import Signer

    key = load_signing_key(config.signing.key_file)
    return Signer(key) if key is not None else None


def _typestore(args: argparse.Namespace, config: GroundConfig) -> Any:
    from uavmesh.msgs import load_typestore

    return load_typestore([*config.messages.paths, *args.msg_path])


def run_replay(args: argparse.Namespace) -> int:
    """``uavmesh ground --replay CAPTURE``: ingest at full speed, print one summary line."""
    from uavmesh.ground.replay import replay_capture

    config = _config(args)
    if not args.replay.is_file():
        raise GroundConfigError("--replay", f"{args.replay}: no such capture file")
    signer, typestore = _signer(config), _typestore(args, config)
    with _open(config, args.db) as store:
        result = replay_capture(args.replay, store, typestore, signer=signer,
                                max_payload=args.max_payload, limits=config.session_limits())
        print(f"replayed {result.frames} frames ({result.samples} samples,"
              f" {result.bad_lines} bad lines) into {store.url} in {result.seconds:.2f} s:"
              f" {result.frames_per_second:.0f} frames/s, {result.commits} commits")
    return 0


@contextmanager
def _stop_on_signals() -> Iterator[threading.Event]:
    stop = threading.Event()

    def handler(_signum: int, _frame: Any) -> None:
        stop.set()

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGTERM, previous)


def run_live(args: argparse.Namespace, task_factory: TaskFactory | None = None,
             views: Callable[[Store], AbstractContextManager[Any]] | None = None) -> int:
    """``uavmesh ground --config ground.toml``: receive until Ctrl-C or SIGTERM.

    With a task (``task_factory``), print its summary as one JSON line on exit; ``views``
    (the live dashboard, Foxglove) follow the store while the station runs.
    """
    import json

    from uavmesh.ground.station import GroundStation
    from uavmesh.radio import open_transport

    config = _config(args)
    if config.radio is None:
        raise GroundConfigError("radio", "required key is missing (radio.port) for live mode")
    signer, typestore = _signer(config), _typestore(args, config)
    task = task_factory(config, typestore) if task_factory is not None else None
    capture: Path | None = args.capture or config.capture.path
    with _open(config, args.db) as store, \
            closing(open_transport(config.radio.url)) as transport, \
            GroundStation(
                transport, store, typestore, signer=signer, capture=capture, to_gps=unix_to_gps,
                limits=config.session_limits(),
            ) as station, \
            _stop_on_signals() as stop, \
            (views(store) if views is not None else nullcontext()):
        log.info("ground station up: radio %s, store %s, capture %s", config.radio.port,
                 store.url, capture or "off")
        if task is None:
            _status_loop(station, stop, quiet=args.quiet)
            return 0
        task.start(station)
        try:
            _status_loop(station, stop, quiet=args.quiet, extra=task.status_line)
        finally:
            task.stop()
    print(json.dumps(task.summary()), flush=True)
    return 0


def _status_loop(station: Any, stop: threading.Event, *, quiet: bool,
                 extra: Callable[[], str] | None = None) -> None:
    tty = sys.stdout.isatty()
    tick = 0
    try:
        while not stop.wait(STATUS_INTERVAL_S):
            tick += 1
            if quiet:
                continue
            line = station.status().line()
            if extra is not None:
                line += "  " + extra()
            if tty:
                sys.stdout.write("\r\x1b[2K" + line)
                sys.stdout.flush()
            elif tick % PLAIN_STATUS_EVERY == 0:
                print(line, flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        if tty and not quiet:
            sys.stdout.write("\n")
