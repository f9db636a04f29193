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
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, closing, contextmanager, nullcontext
from pathlib import Path
from typing import Any, Protocol

from uavmesh.ground.config import GroundConfig, load_config, load_signing_key
from uavmesh.ground.errors import GroundConfigError, StoreError
from uavmesh.ground.store import Store, open_store, store_options
from uavmesh.timescale import unix_to_gps

log = logging.getLogger(__name__)

STATUS_INTERVAL_S = 1.0
PLAIN_PROGRESS_S = 5.0
"""Without a terminal, one replay progress line at most this often."""
MAX_RADIO_PAYLOAD = 65535
PLAIN_STATUS_EVERY = 10
"""Without a terminal, one status line every this many intervals."""


class StationTask(Protocol):
    """Work that runs on the live station (``uavmesh ground --plan``: the planner loop)."""

    def start(self, station: Any, live: Any = None) -> None:
        """Begin on the running ``station``; ``live``: the live views' sink, or None."""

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
    try:
        takes = store_options(url)
        return open_store(
            url, synchronous=config.store.synchronous if "synchronous" in takes else None,
            password=config.db_password() if "password" in takes else None,
        )
    except StoreError as exc:  # a store the operator named that cannot be opened
        raise GroundConfigError("--db" if db else "store.db", str(exc)) from exc


def _signer(config: GroundConfig) -> Any:
    from uavmesh.link.signing import Signer

    key = load_signing_key(config.signing.key_file)
    return Signer(key) if key is not None else None


def _typestore(args: argparse.Namespace, config: GroundConfig) -> Any:
    from uavmesh.msgs import load_typestore

    return load_typestore([*config.messages.paths, *args.msg_path])


def check_max_payload(max_payload: int, signed: bool) -> None:
    """Refuse a radio payload limit below the smallest frame that carries one data byte."""
    from uavmesh.codec import HEADER_SIZE, SIGNATURE_SIZE

    smallest = HEADER_SIZE + 1 + (SIGNATURE_SIZE if signed else 0)
    if not smallest <= max_payload <= MAX_RADIO_PAYLOAD:
        raise GroundConfigError(
            "--max-payload", f"{max_payload} is outside {smallest}..{MAX_RADIO_PAYLOAD} (the"
            f" smallest {'signed ' if signed else ''}data frame with one byte of payload is"
            f" {smallest} bytes)")


def run_replay(args: argparse.Namespace) -> int:
    """``uavmesh ground --replay CAPTURE``: ingest at full speed, print one summary line.

    Progress goes to stderr as it commits (unless ``--quiet``), each line saying through
    which capture line the samples are committed; Ctrl-C or SIGTERM stops at once, commits
    what was read and says so.
    """
    from uavmesh.ground.replay import ReplayResult, replay_capture

    if args.capture is not None:
        raise GroundConfigError("--capture", "records live reception; it cannot be used with"
                                " --replay")
    config = _config(args)
    if not args.replay.is_file():
        raise GroundConfigError("--replay", f"{args.replay}: no such capture file")
    signer, typestore = _signer(config), _typestore(args, config)
    check_max_payload(args.max_payload, signer is not None)
    result = ReplayResult()
    progress = ReplayProgress(args.replay, result, sys.stderr, quiet=args.quiet)
    with _open(config, args.db) as store, _interrupt_on_sigterm():
        try:
            replay_capture(args.replay, store, typestore, signer=signer,
                           max_payload=args.max_payload, result=result,
                           limits=config.session_limits(),
                           on_commit=lambda _commit: progress.update())
        except KeyboardInterrupt:
            progress.done()
            print(f"interrupted at {args.replay} line {result.line}: {progress.committed()}",
                  file=sys.stderr)
            return 130
        progress.done()
        print(f"replayed {result.frames} frames ({result.samples} samples,"
              f" {result.bad_lines} bad lines) into {store.url} in {result.seconds:.2f} s:"
              f" {result.frames_per_second:.0f} frames/s, {result.commits} commits")
    return 0


class ReplayProgress:
    """The replay's progress on stderr: one rewritten line on a terminal, else a line every
    :data:`PLAIN_PROGRESS_S` seconds; each says what is committed."""

    def __init__(self, path: Path, result: Any, stream: Any, *, quiet: bool = False) -> None:
        self.path = path
        self.result = result
        self.stream = stream
        self.quiet = quiet
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.interval = STATUS_INTERVAL_S if self.tty else PLAIN_PROGRESS_S
        self.total_lines = _count_lines(path)
        self._last = time.monotonic()
        self._shown = False

    def committed(self) -> str:
        r = self.result
        return (f"{r.committed_samples} samples committed, every sample through line"
                f" {r.committed_line} ({r.commits} commits)")

    def line(self) -> str:
        r = self.result
        percent = 100.0 * r.line / self.total_lines if self.total_lines else 100.0
        return (f"replay {self.path}: line {r.line} of {self.total_lines} ({percent:.0f} %),"
                f" {r.frames} frames; {self.committed()}")

    def update(self) -> None:
        """Called on each commit (from the committer thread): show progress if due."""
        now = time.monotonic()
        if self.quiet or now - self._last < self.interval:
            return
        self._last = now
        self._show()

    def _show(self) -> None:
        if self.tty:
            self.stream.write("\r\x1b[2K" + self.line())
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()
        self._shown = True

    def done(self) -> None:
        if self._shown and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _count_lines(path: Path) -> int:
    with open(path, "rb") as handle:
        return sum(chunk.count(b"\n") for chunk in iter(lambda: handle.read(1 << 20), b""))


@contextmanager
def _interrupt_on_sigterm() -> Iterator[None]:
    """SIGTERM interrupts like Ctrl-C does (only the main thread can install handlers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(_signum: int, _frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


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

    config = _config(args)
    if config.radio is None:
        raise GroundConfigError("radio", "required key is missing (radio.port) for live mode")
    signer, typestore = _signer(config), _typestore(args, config)
    capture: Path | None = args.capture or config.capture.path
    if capture is not None:
        _check_writable(capture, "--capture" if args.capture else "capture.path")
    task = task_factory(config, typestore) if task_factory is not None else None
    try:
        code = _run_station(args, config, signer, typestore, capture, task, views)
    finally:
        if task is not None:
            task.stop()  # again, if the station never started: the planner's worker ends too
    if task is not None:
        print(json.dumps(task.summary()), flush=True)
    return code


def _run_station(args: argparse.Namespace, config: GroundConfig, signer: Any, typestore: Any,
                 capture: Path | None, task: StationTask | None,
                 views: Callable[[Store], AbstractContextManager[Any]] | None) -> int:
    from uavmesh.ground.station import GroundStation

    assert config.radio is not None  # checked by run_live
    with _open(config, args.db) as store, \
            closing(_open_radio(config.radio.url)) as transport, \
            GroundStation(
                transport, store, typestore, signer=signer, capture=capture, to_gps=unix_to_gps,
                limits=config.session_limits(),
            ) as station, \
            _stop_on_signals() as stop, \
            (views(store) if views is not None else nullcontext()) as sink:
        log.info("ground station up: radio %s, store %s, capture %s", config.radio.port,
                 store.url, capture or "off")
        if task is None:
            _status_loop(station, stop, quiet=args.quiet)
            return 0
        task.start(station, sink)
        try:
            _status_loop(station, stop, quiet=args.quiet, extra=task.status_line)
        finally:
            task.stop()
    return 0


def _check_writable(path: Path, key: str) -> None:
    """Refuse, before anything starts, a capture file that cannot be appended to."""
    above = next((p for p in path.parents if p.exists()), None)
    if above is not None and not above.is_dir():
        raise GroundConfigError(key, f"cannot create {path}: {above} is a file, not a directory")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "a", encoding="utf-8"):
            pass
    except OSError as exc:
        raise GroundConfigError(key, f"{path}: cannot write: {exc.strerror or exc}") from exc


def _open_radio(url: str) -> Any:
    from uavmesh.radio import RadioError, open_transport

    try:
        return open_transport(url)
    except RadioError as exc:
        raise GroundConfigError("radio.port", str(exc)) from exc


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
