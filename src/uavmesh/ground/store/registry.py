"""Store backends by URL scheme: :func:`open_store` looks the scheme up and calls its factory.

Adding a backend is one module (a factory ``(StoreUrl, OpenOptions) -> Store``) and one
:func:`register_backend` call or entry in :data:`_BUILTIN`. A factory may be given as
``"module:function"`` so that its driver is imported only when such a store is opened.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path

from uavmesh.ground.errors import StoreUrlError
from uavmesh.ground.store.protocol import Store
from uavmesh.ground.store.url import (
    DEFAULT_URL,
    StoreUrl,
    bare_path_url,
    parse_file_url,
    parse_server_url,
    scheme_of,
)


@dataclass(frozen=True)
class OpenOptions:
    """How to open a store, beyond its URL; a backend gets only the options it declares."""

    create: bool = True
    synchronous: str | None = None  # SQLite: NORMAL or FULL
    password: str | None = None  # a server's password, instead of the driver's environment


StoreFactory = Callable[[StoreUrl, OpenOptions], Store]
_OPTIONAL = tuple(f.name for f in fields(OpenOptions) if f.name != "create")


@dataclass(frozen=True)
class Backend:
    """One kind of store: how its URLs look and what opens it."""

    name: str  # the canonical scheme, also StoreUrl.backend
    factory: StoreFactory | str  # or "package.module:function", imported on first open
    file_based: bool  # True: SCHEME:///PATH?options; False: a server URL, passed whole
    options: frozenset[str] = frozenset()  # the OpenOptions fields besides create it takes
    suffixes: tuple[str, ...] = ()  # a bare path with one of these means this backend

    def parse(self, url: str) -> StoreUrl:
        return parse_file_url(url, self.name) if self.file_based else parse_server_url(
            url, self.name)

    def open(self, url: StoreUrl, options: OpenOptions) -> Store:
        return self._factory()(url, options)

    def _factory(self) -> StoreFactory:
        if not isinstance(self.factory, str):
            return self.factory
        module, _, name = self.factory.partition(":")
        factory: StoreFactory = getattr(importlib.import_module(module), name)
        return factory


SQLITE = Backend(
    "sqlite", "uavmesh.ground.store.sqlite:open_sqlite", file_based=True,
    options=frozenset({"synchronous"}), suffixes=(".sqlite", ".sqlite3", ".db"),
)
POSTGRESQL = Backend(
    "postgresql", "uavmesh.ground.store.postgres:open_postgres", file_based=False,
    options=frozenset({"password"}),
)
_BUILTIN = {"sqlite": SQLITE, "postgresql": POSTGRESQL, "postgres": POSTGRESQL}
_backends: dict[str, Backend] = dict(_BUILTIN)


def register_backend(scheme: str, backend: Backend) -> None:
    """Let ``open_store("SCHEME://...")`` open ``backend``; a known scheme is refused."""
    if scheme in _backends:
        raise StoreUrlError(f"store scheme {scheme!r} is already registered")
    _backends[scheme] = backend


def unregister_backend(scheme: str) -> None:
    """Forget a registered scheme (the built-in ones stay)."""
    if scheme in _BUILTIN:
        raise StoreUrlError(f"store scheme {scheme!r} is built in")
    _backends.pop(scheme, None)


def known_schemes() -> list[str]:
    """The URL schemes :func:`open_store` understands, sorted."""
    return sorted(_backends)


def _known() -> str:
    return ", ".join(f"{s}://" for s in known_schemes())


def backend_for(url: str | None) -> Backend:
    """The backend of ``url`` (None: :data:`DEFAULT_URL`)."""
    url = url or DEFAULT_URL
    scheme = scheme_of(url)
    if scheme is None:
        for backend in _backends.values():
            if backend.suffixes and url.endswith(backend.suffixes):
                return backend
        suffixes = ", ".join(sorted({x for b in _backends.values() for x in b.suffixes}))
        raise StoreUrlError(f"{url!r}: not a store URL (known schemes: {_known()}; a bare"
                            f" path must end in one of {suffixes})")
    found = _backends.get(scheme)
    if found is None:
        raise StoreUrlError(f"{url!r}: unknown store scheme {scheme!r} (known: {_known()})")
    return found


def parse_url(url: str | None) -> StoreUrl:
    """Parse a store URL; a bare path with a backend's suffix (``.sqlite`` ...) is a file URL."""
    url = url or DEFAULT_URL
    backend = backend_for(url)
    if scheme_of(url) is None:
        return bare_path_url(url, backend.name)
    return backend.parse(url)


def store_file(url: str | None) -> Path | None:
    """The local file a store URL names, or None for a server store."""
    parsed = parse_url(url)
    return Path(parsed.target) if parsed.is_file else None


def store_options(url: str | None) -> frozenset[str]:
    """The :func:`open_store` options (``synchronous``, ``password``) the URL's backend takes."""
    return backend_for(url).options


def open_store(
    url: str | None = None, *, create: bool = True, synchronous: str | None = None,
    password: str | None = None,
) -> Store:
    """Open (and with ``create``, initialise) the store at ``url`` (None: :data:`DEFAULT_URL`).

    ``synchronous`` (SQLite): ``NORMAL`` (default; a committed batch survives any process
    crash) or ``FULL`` (it also survives power loss); the URL may say ``?synchronous=FULL``.
    ``password`` (PostgreSQL) overrides libpq's ``PGPASSWORD`` / ``PGPASSFILE``. An option the
    backend does not take raises ``StoreUrlError``; with ``create=False`` a missing store
    raises ``StoreMissingError``.
    """
    backend = backend_for(url)
    options = OpenOptions(create=create, synchronous=synchronous, password=password)
    for name in _OPTIONAL:
        if getattr(options, name) is not None and name not in backend.options:
            raise StoreUrlError(f"{name} is not an option of {backend.name} stores")
    return backend.open(parse_url(url), options)
