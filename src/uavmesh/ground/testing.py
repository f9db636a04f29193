"""Test helpers: a throw-away PostgreSQL server on a unix socket, for tests and benchmarks.

``with TempPostgres() as pg: store = open_store(pg.url())``. It runs ``initdb`` into a fresh
temporary directory and starts the server with ``pg_ctl`` listening on a unix socket only
(no TCP), with the default durability settings (``fsync``, ``synchronous_commit`` on).
``initdb`` refuses to run as root, so as root the server runs as the ``postgres`` system
user (``runuser``), created with ``useradd`` when missing and ``create_user`` is set.
"""

from __future__ import annotations

import contextlib
import glob
import logging
import os
import pwd
import shutil
import subprocess
import tempfile
from pathlib import Path

from uavmesh.ground.errors import PostgresUnavailableError

__all__ = ["TempPostgres", "find_bindir"]

log = logging.getLogger(__name__)

SYSTEM_USER = "postgres"
SUPERUSER = "postgres"
START_TIMEOUT_S = 60


def find_bindir() -> Path | None:
    """The directory holding ``initdb``, ``pg_ctl`` and ``postgres``, or None."""
    candidates = [os.environ.get("UAVMESH_PG_BINDIR", "")]
    pg_config = shutil.which("pg_config")
    if pg_config:
        with contextlib.suppress(OSError, subprocess.SubprocessError):
            candidates.append(subprocess.run(
                [pg_config, "--bindir"], capture_output=True, text=True, check=True, timeout=10,
            ).stdout.strip())
    candidates += sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True)
    initdb = shutil.which("initdb")
    if initdb:
        candidates.append(str(Path(initdb).resolve().parent))
    for candidate in candidates:
        if candidate and all((Path(candidate) / tool).is_file() for tool in ("initdb", "pg_ctl")):
            return Path(candidate)
    return None


def _ensure_user(create: bool) -> pwd.struct_passwd:
    try:
        return pwd.getpwnam(SYSTEM_USER)
    except KeyError:
        if not create:
            raise PostgresUnavailableError(
                f"running as root and there is no {SYSTEM_USER!r} system user to run PostgreSQL"
            ) from None
    log.info("creating the %s system user for a temporary PostgreSQL", SYSTEM_USER)
    subprocess.run(
        ["useradd", "--system", "--no-create-home", "--shell", "/usr/sbin/nologin", SYSTEM_USER],
        check=True, capture_output=True, timeout=30,
    )
    return pwd.getpwnam(SYSTEM_USER)


class TempPostgres:
    """A temporary PostgreSQL cluster; use as a context manager or call start()/stop()."""

    def __init__(self, *, create_user: bool = True, bindir: Path | None = None) -> None:
        found = bindir or find_bindir()
        if found is None:
            raise PostgresUnavailableError(
                "no PostgreSQL server binaries (initdb, pg_ctl) found; install postgresql or set"
                " UAVMESH_PG_BINDIR"
            )
        self.bindir = found
        self._create_user = create_user
        self.root: Path | None = None
        self._as: list[str] = []
        self._counter = 0

    @property
    def socket_dir(self) -> Path:
        if self.root is None:
            raise PostgresUnavailableError("the temporary PostgreSQL is not started")
        return self.root

    def url(self, dbname: str = "postgres") -> str:
        """A libpq URL for ``dbname`` on this server's socket."""
        return f"postgresql://{SUPERUSER}@/{dbname}?host={self.socket_dir}"

    def _run(self, *args: str, timeout: float = START_TIMEOUT_S) -> None:
        result = subprocess.run(
            [*self._as, *args], capture_output=True, text=True, timeout=timeout, check=False
        )
        if result.returncode != 0:
            raise PostgresUnavailableError(
                f"{Path(args[0]).name} failed ({result.returncode}): "
                f"{(result.stderr or result.stdout).strip()[-2000:]}"
            )

    def start(self) -> TempPostgres:
        self.root = Path(tempfile.mkdtemp(prefix="uavmesh-pg-"))
        if os.geteuid() == 0:
            user = _ensure_user(self._create_user)
            os.chown(self.root, user.pw_uid, user.pw_gid)
            self._as = ["runuser", "-u", SYSTEM_USER, "--"]
        data = self.root / "data"
        try:
            self._run(str(self.bindir / "initdb"), "-D", str(data), "-A", "trust", "-U",
                      SUPERUSER, "-E", "UTF8", "--no-sync", "--no-instructions")
            options = f"-k {self.root} -c listen_addresses='' -c max_connections=50"
            self._run(str(self.bindir / "pg_ctl"), "-D", str(data), "-o", options, "-l",
                      str(self.root / "server.log"), "-w", "-t", str(START_TIMEOUT_S), "start")
        except BaseException:
            self._remove()
            raise
        log.info("temporary PostgreSQL at %s", self.root)
        return self

    def create_database(self, name: str | None = None) -> str:
        """Create a fresh database (a generated name unless given); return its URL."""
        import psycopg

        if name is None:
            self._counter += 1
            name = f"uavmesh_{os.getpid()}_{self._counter}"
        with psycopg.connect(self.url(), autocommit=True) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
        return self.url(name)

    def stop(self) -> None:
        if self.root is None:
            return
        with contextlib.suppress(PostgresUnavailableError, subprocess.SubprocessError):
            self._run(str(self.bindir / "pg_ctl"), "-D", str(self.root / "data"), "-m",
                      "immediate", "-w", "stop")
        self._remove()

    def _remove(self) -> None:
        if self.root is not None:
            shutil.rmtree(self.root, ignore_errors=True)
            self.root = None

    def __enter__(self) -> TempPostgres:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()
