"""Lazy package exports: names a package's ``__init__`` loads from its modules on first use,
and work deferred until another module is imported (:func:`when_imported`).

A package whose names pull in heavy dependencies (a database driver, digi-xbee, matplotlib)
lists them here instead of importing them, so ``import uavmesh.<pkg>`` (and ``uavmesh --help``)
stays cheap::

    if TYPE_CHECKING:
        from uavmesh.ground.export import export_csv
    __getattr__, __dir__ = lazy_exports(globals(), {"export_csv": "export"})
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping, Sequence
from types import ModuleType
from typing import TYPE_CHECKING, Any, cast

if TYPE_CHECKING:  # importlib.abc and .util cost more than the rest of this module
    from importlib.abc import Loader
    from importlib.machinery import ModuleSpec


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


def when_imported(name: str, callback: Callable[[], object]) -> None:
    """Call ``callback`` now if module ``name`` is loaded, else right after its import ends.

    For work that needs a heavy module only if someone else loads it (registering an env with
    Gymnasium): nothing can use the module before its import ends, so deferring the call to
    then is indistinguishable from making it now, and costs nothing when it never loads.
    """
    if name in sys.modules:
        callback()
    elif _AfterImport(name, callback) not in sys.meta_path:  # once, however often asked
        sys.meta_path.insert(0, _AfterImport(name, callback))


class _AfterImport:
    """Finds nothing itself: it has the other finders find ``name``, wraps its loader to call
    ``callback`` after the module ran, and leaves ``sys.meta_path`` (it is needed once)."""

    def __init__(self, name: str, callback: Callable[[], object]) -> None:
        self.name = name
        self._callback = callback

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _AfterImport) and (other.name, other._callback) == (
            self.name, self._callback)

    def __hash__(self) -> int:
        return hash((self.name, self._callback))

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> ModuleSpec | None:
        if fullname != self.name:
            return None
        import importlib.util

        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is not None and spec.loader is not None:
            spec.loader = cast("Loader", _ThenCall(spec.loader, self._callback))  # by duck typing
        return spec


class _ThenCall:
    """Runs a module with its own loader, then a callback."""

    def __init__(self, loader: Loader, callback: Callable[[], object]) -> None:
        self._loader = loader
        self._callback = callback

    def create_module(self, spec: ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        module.__loader__ = self._loader  # the module sees its own loader, not this wrapper
        if module.__spec__ is not None:
            module.__spec__.loader = self._loader
        self._loader.exec_module(module)
        self._callback()
