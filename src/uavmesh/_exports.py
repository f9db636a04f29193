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
        return
    hook = next((f for f in sys.meta_path if isinstance(f, _AfterImport) and f.name == name),
                None)
    if hook is None:
        hook = _AfterImport(name)
        sys.meta_path.insert(0, hook)
    if callback not in hook.callbacks:
        hook.callbacks.append(callback)


class _AfterImport:
    """Finds nothing itself: it has the finders after it find ``name`` and wraps the loader
    so that the callbacks run once the module has. It stays in ``sys.meta_path`` until then:
    ``importlib.util.find_spec(name)`` (is it installed?) asks it too, without importing."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.callbacks: list[Callable[[], object]] = []

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> ModuleSpec | None:
        if fullname != self.name:
            return None
        for finder in [f for f in sys.meta_path if f is not self]:
            find = getattr(finder, "find_spec", None)
            spec = find(fullname, path, target) if find is not None else None
            if spec is not None:
                if spec.loader is not None:
                    spec.loader = cast("Loader", _ThenCall(spec.loader, self._loaded))
                return spec
        return None

    def _loaded(self) -> None:
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        callbacks, self.callbacks = self.callbacks, []
        for callback in callbacks:
            callback()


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
