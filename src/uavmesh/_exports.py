"""Lazy package exports: names a package's ``__init__`` loads from its modules on first use.

A package whose names pull in heavy dependencies (a database driver, digi-xbee, matplotlib)
lists them here instead of importing them, so ``import uavmesh.<pkg>`` (and ``uavmesh --help``)
stays cheap::

    if TYPE_CHECKING:
        from uavmesh.ground.export import export_csv
    __getattr__, __dir__ = lazy_exports(globals(), {"export_csv": "export"})
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    namespace: dict[str, Any], modules: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """A package's module-level ``__getattr__`` and ``__dir__`` (PEP 562).

    ``namespace`` is the package's ``globals()``; ``modules`` maps each lazily exported name to
    the submodule that defines it, relative to the package (``"export"`` for
    ``<package>.export``). A loaded name is cached in ``namespace``, so each loads once.
    """
    package = namespace["__name__"]

    def __getattr__(name: str) -> Any:
        module = modules.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(modules))

    return __getattr__, __dir__
