"""The dependency rule of the package layout (docs/index.md), checked on the source of every module.

A package may import the packages it sits on, everything those may import, and the bottom
(errors, messages, time). ``cli.py`` modules are the wiring and may reach up.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import uavmesh

PACKAGE_ROOT = Path(uavmesh.__file__).parent

BOTTOM = frozenset(
    {"uavmesh", "_exports", "errors", "msgs", "timescale", "clock", "clockshare"}
)
"""Importable from everywhere (``uavmesh`` is the package root: ``__version__``)."""

SITS_ON: dict[str, frozenset[str]] = {
    "codec": frozenset(),
    "link": frozenset({"codec"}),
    "radio": frozenset({"link"}),
    "uav": frozenset({"radio"}),  # the on-board runtime: nothing of world, plan or sim
    "ground": frozenset({"radio"}),
    "world": frozenset(),
    "plan": frozenset({"world"}),
    "sim": frozenset({"plan", "uav"}),
    "dashboard": frozenset({"ground"}),  # live views: the store and the feed, no mission
    "mission": frozenset({"sim", "ground", "dashboard"}),
    "web": frozenset({"ground", "mission"}),
}
"""Each package and the packages directly below it."""

MODULE_NAME = re.compile(r"uavmesh(\.\w+)+(:\w+)?")
"""A string that is a module's name (``"uavmesh.sim.sensors:SimGps"``): an import by name."""


def may_import(package: str) -> frozenset[str]:
    """The packages ``package`` may import: those below it, transitively, and the bottom."""
    if package in BOTTOM:
        return BOTTOM
    below = set(SITS_ON[package])
    for lower in SITS_ON[package]:
        below |= may_import(lower)
    return frozenset(below | BOTTOM)


def package_of(module: str) -> str:
    """``uavmesh.uav.node`` -> ``uav``; ``uavmesh`` -> ``uavmesh``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def _is_subpackage(root: Path, name: str) -> bool:
    return (root / name).is_dir() or (root / f"{name}.py").is_file()


def imported_modules(path: Path, root: Path = PACKAGE_ROOT) -> list[tuple[int, str]]:
    """``(line, module)`` of every uavmesh import in ``path`` (a module under ``root``, the
    ``uavmesh`` directory), at any depth, absolute, relative or by name."""
    own = ["uavmesh", *path.relative_to(root).with_suffix("").parts]
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = ".".join(own[: -node.level]) if node.level else ""
            module = ".".join(part for part in (base, node.module or "") if part)
            found.append((node.lineno, module))
            if module == "uavmesh":  # from uavmesh import plan (not: import __version__)
                found += [
                    (node.lineno, f"uavmesh.{alias.name}")
                    for alias in node.names
                    if _is_subpackage(root, alias.name)
                ]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            module = node.value.partition(":")[0]
            if MODULE_NAME.fullmatch(node.value) and _is_subpackage(root, package_of(module)):
                found.append((node.lineno, module))
    return [(line, m) for line, m in found if m == "uavmesh" or m.startswith("uavmesh.")]


def violations(path: Path, root: Path = PACKAGE_ROOT) -> list[str]:
    """The imports of ``path`` that reach above its package."""
    rel = path.relative_to(root)
    if path.name in ("cli.py", "__main__.py"):
        return []  # the wiring: it composes the layers
    package = rel.parts[0].removesuffix(".py") if rel.parts[0] != "__init__.py" else "uavmesh"
    if package not in BOTTOM and package not in SITS_ON:
        return [f"{rel}: package {package!r} is missing from the layer table"]
    allowed = may_import(package) | {package}
    return [
        f"{rel}:{line}: {package} imports {module}"
        for line, module in imported_modules(path, root)
        if package_of(module) not in allowed
    ]


MODULES = sorted(PACKAGE_ROOT.rglob("*.py"))


def test_the_table_keeps_the_on_board_runtime_off_the_simulation() -> None:
    assert not may_import("uav") & {"world", "plan", "sim", "ground", "mission", "web"}
    assert {"uav", "plan", "world", "radio"} <= may_import("sim")
    assert "sim" not in may_import("plan") and "mission" not in may_import("sim")
    assert "uav" not in may_import("ground") and "web" not in may_import("mission")
    assert "mission" not in may_import("dashboard") and "dashboard" not in may_import("ground")


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE_ROOT)))
def test_no_module_imports_a_higher_layer(path: Path) -> None:
    assert violations(path) == []


def test_every_spelling_of_a_reach_up_is_caught(tmp_path: Path) -> None:
    root = tmp_path / "uavmesh"
    (root / "uav").mkdir(parents=True)
    for package in ("plan", "world", "sim", "mission", "radio"):
        (root / package).mkdir()
    probe = root / "uav" / "probe.py"
    probe.write_text(
        "import uavmesh.plan.aircraft\n"
        "from uavmesh import __version__, plan\n"
        "def late() -> None:\n    from uavmesh.sim import SIMULATOR\n"
        "from ..mission import fleet\n"
        'KIND = "uavmesh.world.sensors:GeoOrigin"\n'
        "from uavmesh.radio import Address\n"
        "from . import node\n"
        "from uavmesh.errors import UavmeshError\n"
        'LOG_KEY = "uavmesh.end"\n'
    )
    assert sorted(violations(probe, root)) == [
        "uav/probe.py:1: uav imports uavmesh.plan.aircraft",
        "uav/probe.py:2: uav imports uavmesh.plan",
        "uav/probe.py:4: uav imports uavmesh.sim",
        "uav/probe.py:5: uav imports uavmesh.mission",
        "uav/probe.py:6: uav imports uavmesh.world.sensors",
    ]
    (root / "uav" / "cli.py").write_text(probe.read_text())
    assert violations(root / "uav" / "cli.py", root) == []  # the wiring may reach up
    (root / "newpkg").mkdir()
    (root / "newpkg" / "mod.py").write_text("")
    assert violations(root / "newpkg" / "mod.py", root) == [
        "newpkg/mod.py: package 'newpkg' is missing from the layer table"
    ]
