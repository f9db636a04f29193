"""Every uavmesh package exports exactly its public names, each one resolvable, in ``__all__``.

After httpx's ``tests/test_exported_members.py``: a name defined (or lazily offered) at
package level but missing from ``__all__``, or listed but not importable, fails here.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path
from types import ModuleType

import pytest

import uavmesh

PLUMBING = frozenset({"TYPE_CHECKING", "annotations", "lazy_exports"})
"""Names an ``__init__`` uses to build its exports, not exports themselves."""

OPTIONAL = {"uavmesh.plan.sac": "torch"}
"""Packages that need an optional extra; skipped when it is not installed."""

ROOT = Path(uavmesh.__file__).parent
PACKAGES = sorted(
    ".".join(("uavmesh", *init.parent.relative_to(ROOT).parts))
    for init in ROOT.rglob("__init__.py")
    if init.parent != ROOT
)
"""Found on disk, not by importing: collecting the tests loads no optional dependency."""


def load(name: str) -> ModuleType:
    if name in OPTIONAL:
        pytest.importorskip(OPTIONAL[name])
    return importlib.import_module(name)


def isort_key(name: str) -> tuple[int, str]:
    """RUF022's order: SCREAMING_CASE constants, then CamelCase classes, then the rest."""
    if re.fullmatch(r"[A-Z][A-Z0-9_]*", name) and len(name) > 1:
        return 0, name
    return (1 if name[0].isupper() else 2), name


def public_names(package: ModuleType) -> set[str]:
    """What the package offers at its top level: defined, imported or lazily loadable names,
    less submodules and import plumbing."""
    return {
        name
        for name in dir(package)
        if not name.startswith("_")
        and name not in PLUMBING
        and not isinstance(getattr(package, name), ModuleType)
    }


def test_every_subpackage_is_found() -> None:
    assert {"uavmesh.link", "uavmesh.uav", "uavmesh.ground.store", "uavmesh.plan"} <= set(PACKAGES)


@pytest.mark.parametrize("name", ["uavmesh", *PACKAGES])
def test_all_names_resolve(name: str) -> None:
    package = load(name)
    missing = [member for member in package.__all__ if not hasattr(package, member)]
    assert missing == []


@pytest.mark.parametrize("name", ["uavmesh", *PACKAGES])
def test_all_is_sorted_without_duplicates(name: str) -> None:
    exported = list(load(name).__all__)
    assert len(exported) == len(set(exported))
    assert exported == sorted(exported, key=isort_key)


@pytest.mark.parametrize("name", ["uavmesh", *PACKAGES])
def test_public_names_are_all(name: str) -> None:
    package = load(name)
    assert public_names(package) == set(package.__all__) - {"__version__"}


def test_the_check_sees_an_unlisted_name(monkeypatch: pytest.MonkeyPatch) -> None:
    import uavmesh.codec as codec

    monkeypatch.setattr(codec, "helper", lambda: None, raising=False)
    assert public_names(codec) - set(codec.__all__) == {"helper"}
