"""The time-series store: one :class:`Store` protocol, backends chosen by URL scheme.

``open_store("sqlite:///flight.sqlite")`` (the default, ``./uavmesh.sqlite``) or
``open_store("postgresql://user@host/db")``. Modules: :mod:`.url` (URL shapes),
:mod:`.registry` (scheme -> backend, :func:`open_store`), :mod:`.protocol` (:class:`Store`),
:mod:`.sql` and :mod:`.tables` (what the SQL backends share), :mod:`.sqlite`, :mod:`.postgres`.
A backend's driver is imported only when a store of that kind is opened.
"""

from uavmesh.ground.store.protocol import Store
from uavmesh.ground.store.registry import (
    Backend,
    OpenOptions,
    StoreFactory,
    backend_for,
    known_schemes,
    open_store,
    parse_url,
    register_backend,
    store_file,
    store_options,
    unregister_backend,
)
from uavmesh.ground.store.sql import SqlStore
from uavmesh.ground.store.tables import TableSpec
from uavmesh.ground.store.url import DEFAULT_URL, StoreUrl

__all__ = [
    "DEFAULT_URL",
    "Backend",
    "OpenOptions",
    "SqlStore",
    "Store",
    "StoreFactory",
    "StoreUrl",
    "TableSpec",
    "backend_for",
    "known_schemes",
    "open_store",
    "parse_url",
    "register_backend",
    "store_file",
    "store_options",
    "unregister_backend",
]
