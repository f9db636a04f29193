"""``uavmesh dashboard`` (browse a finished store), and the live-view options of ``uavmesh
ground`` and ``uavmesh mission``: ``--dashboard [HOST:]PORT``, ``--dashboard-token-file``,
``--foxglove [HOST:]PORT``.

The token is read here, at the command line's edge: from ``--dashboard-token-file`` or the
``UAVMESH_DASHBOARD_TOKEN`` environment variable.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from uavmesh.dashboard.state import Fanout

EXIT_USAGE = 2
TOKEN_ENV = "UAVMESH_DASHBOARD_TOKEN"
DEFAULT_LISTEN = "127.0.0.1:8080"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "dashboard", help="browse a store in the web dashboard",
        description="Serve the live dashboard's page over a finished (or growing) store: "
        "fleet table, tracks, link statistics and plots of every stored field.",
    )
    parser.add_argument("--db", metavar="URL",
                        help="store URL: sqlite:///PATH (default ./uavmesh.sqlite) or "
                        "postgresql://...")
    parser.add_argument("--listen", default=DEFAULT_LISTEN, metavar="[HOST:]PORT",
                        help=f"where to serve (default {DEFAULT_LISTEN}; any address other "
                        "than loopback needs a token)")
    _token_option(parser)
    parser.set_defaults(handler=run_dashboard)


def _token_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dashboard-token-file", type=Path, metavar="FILE",
                        help=f"the dashboard's access token (else ${TOKEN_ENV}); required to "
                        "listen beyond loopback")


def add_live_options(parser: argparse.ArgumentParser) -> None:
    """``--dashboard``, ``--dashboard-token-file`` and ``--foxglove`` on ``parser``."""
    parser.add_argument("--dashboard", metavar="[HOST:]PORT",
                        help="serve the live web dashboard here (loopback unless HOST is "
                        "given; beyond loopback it needs a token)")
    _token_option(parser)
    parser.add_argument("--foxglove", metavar="[HOST:]PORT",
                        help="serve the live data to the Foxglove app (loopback only)")


def read_token(args: argparse.Namespace) -> str | None:
    """The token from ``--dashboard-token-file`` or the environment, or None."""
    from uavmesh.dashboard.errors import ListenAddressError

    path: Path | None = args.dashboard_token_file
    if path is not None:
        try:
            token = path.read_text(encoding="utf-8").strip()
        except OSError as exc:
            raise ListenAddressError(f"--dashboard-token-file {path}: {exc.strerror}") from exc
        if not token:
            raise ListenAddressError(f"--dashboard-token-file {path}: the file is empty")
        return token
    return os.environ.get(TOKEN_ENV) or None


def check_live_options(args: argparse.Namespace) -> None:
    """Validate the live-view options before anything starts (raises
    :class:`~uavmesh.dashboard.errors.ListenAddressError`)."""
    from uavmesh.dashboard.address import check_token, parse_listen

    if args.dashboard is not None:
        check_token(parse_listen(args.dashboard), read_token(args))
    if args.foxglove is not None:
        address = parse_listen(args.foxglove, option="--foxglove")
        if not address.loopback:
            from uavmesh.dashboard.errors import ListenAddressError

            raise ListenAddressError(f"--foxglove {address}: loopback only (the Foxglove "
                                     "protocol has no authentication; tunnel it)")


@contextmanager
def live_views(args: argparse.Namespace, *, db_url: str | None, store: Any = None,
               now: Callable[[], float] | None = None) -> Iterator[Fanout | None]:
    """Start what ``args`` asks for; yield the sink to push into (None: nothing asked)."""
    from uavmesh.dashboard.address import parse_listen
    from uavmesh.dashboard.state import Fanout, LiveSink, LiveState

    if args.dashboard is None and args.foxglove is None:
        yield None
        return
    with ExitStack() as stack:
        sinks: list[LiveSink] = []
        if args.dashboard is not None:
            from uavmesh.dashboard.server import Dashboard

            state = LiveState(now=now) if now is not None else LiveState()
            dashboard = Dashboard(parse_listen(args.dashboard), db_url=db_url, store=store,
                                  token=read_token(args), state=state)
            stack.enter_context(dashboard)
            print(f"dashboard: {dashboard.url}", file=sys.stderr, flush=True)
            sinks.append(dashboard.state)
        if args.foxglove is not None:
            from uavmesh.dashboard.foxglove import FoxgloveBridge

            bridge = stack.enter_context(
                FoxgloveBridge(parse_listen(args.foxglove, option="--foxglove")))
            print(f"foxglove: ws://{bridge.address.host}:{bridge.port}", file=sys.stderr,
                  flush=True)
            sinks.append(bridge)
        yield Fanout(sinks)


@contextmanager
def follow_store(args: argparse.Namespace, store: Any) -> Iterator[Fanout | None]:
    """:func:`live_views` fed by ``store``'s live feed (what ``uavmesh ground`` runs)."""
    with live_views(args, db_url=None, store=store) as sink:
        if sink is None:
            yield None
            return
        with store.feed.subscribe(sink.on_row):
            yield sink


def run_dashboard(args: argparse.Namespace) -> int:
    from uavmesh.dashboard.address import check_token, parse_listen
    from uavmesh.dashboard.errors import ListenAddressError
    from uavmesh.dashboard.server import Dashboard
    from uavmesh.dashboard.state import LiveState
    from uavmesh.ground.errors import StoreUrlError
    from uavmesh.ground.store import open_store

    try:
        address = parse_listen(args.listen, option="--listen")
        token = read_token(args)
        check_token(address, token, option="--listen")
        store = open_store(args.db, create=False)
    except (ListenAddressError, StoreUrlError) as exc:
        print(f"uavmesh dashboard: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    with store:
        rows = list(store.iter_query())
        end = max((r.t_rx for r in rows), default=0.0)
        state = LiveState(now=lambda: end)
        for row in rows:
            state.on_row(row)
        with Dashboard(address, store=store, token=token, state=state) as dashboard:
            print(f"dashboard of {store.url} ({len(rows)} rows): {dashboard.url}", flush=True)
            _serve_until_stopped()
    return 0


def _serve_until_stopped() -> None:
    import signal
    import threading

    stop = threading.Event()
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        while not stop.wait(1.0):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
