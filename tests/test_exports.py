"""``when_imported``: work deferred until a module loads, done once, the module untouched."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from uavmesh._exports import when_imported


@pytest.fixture
def module_dir(tmp_path: Path) -> Iterator[Path]:
    """A directory on ``sys.path`` for throw-away modules; they and any hook left are removed."""
    sys.path.insert(0, str(tmp_path))
    meta_path = list(sys.meta_path)
    yield tmp_path
    sys.path.remove(str(tmp_path))
    sys.meta_path[:] = meta_path
    for name in [n for n in sys.modules if n.startswith("probe_")]:
        del sys.modules[name]
    importlib.invalidate_caches()


def test_a_loaded_module_calls_back_at_once() -> None:
    calls: list[str] = []
    meta_path = list(sys.meta_path)
    when_imported("json", lambda: calls.append("now"))
    assert calls == ["now"] and sys.meta_path == meta_path


def test_the_call_waits_until_the_module_has_run(module_dir: Path) -> None:
    (module_dir / "probe_late.py").write_text("VALUE = 42\n")
    seen: list[object] = []
    when_imported("probe_late", lambda: seen.append(sys.modules["probe_late"].VALUE))
    assert seen == []
    module = importlib.import_module("probe_late")
    assert seen == [42]  # after the module's body ran
    assert type(module.__loader__).__name__ == "SourceFileLoader"  # its own loader, unwrapped
    assert module.__spec__ is not None and module.__spec__.loader is module.__loader__
    importlib.reload(module)
    assert seen == [42]  # the hook left sys.meta_path after its one import


def test_asking_whether_the_module_exists_does_not_use_the_call_up(module_dir: Path) -> None:
    (module_dir / "probe_asked.py").write_text("")
    calls: list[str] = []
    when_imported("probe_asked", lambda: calls.append("called"))
    assert importlib.util.find_spec("probe_asked") is not None  # is it installed? no import
    assert calls == [] and "probe_asked" not in sys.modules
    importlib.import_module("probe_asked")
    assert calls == ["called"]


def test_the_same_call_asked_twice_runs_once_and_two_calls_both_run(module_dir: Path) -> None:
    (module_dir / "probe_twice.py").write_text("")
    calls: list[str] = []

    def first() -> None:
        calls.append("first")

    when_imported("probe_twice", first)
    when_imported("probe_twice", first)
    when_imported("probe_twice", lambda: calls.append("second"))
    importlib.import_module("probe_twice")
    assert sorted(calls) == ["first", "second"]


def test_a_missing_module_still_fails_to_import_and_calls_nothing(module_dir: Path) -> None:
    calls: list[str] = []
    when_imported("probe_missing", lambda: calls.append("called"))
    with pytest.raises(ModuleNotFoundError, match="probe_missing"):
        importlib.import_module("probe_missing")
    assert calls == []


def test_other_imports_pass_the_hook_by(module_dir: Path) -> None:
    (module_dir / "probe_other.py").write_text("")
    calls: list[str] = []
    when_imported("probe_waited", lambda: calls.append("called"))
    importlib.import_module("probe_other")
    assert calls == []
