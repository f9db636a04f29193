"""Fixtures for the radio tests: emulators and digi-xbee devices that are always cleaned up."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from uavmesh.radio.emulator import EmulatorConfig, MeshEmulator


def wait_until(predicate: Callable[[], bool], timeout: float = 5.0, interval: float = 0.01) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` passes."""
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(interval)


def wait_quiet(value: Callable[[], int], quiet: float = 0.3, timeout: float = 20.0) -> int:
    """Wait until ``value()`` stops changing for ``quiet`` seconds; return it."""
    deadline = time.monotonic() + timeout
    last = value()
    since = time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.02)
        current = value()
        if current != last:
            last, since = current, time.monotonic()
        elif time.monotonic() - since >= quiet:
            break
    return last


class Harness:
    """Creates emulators and opens devices; closes devices before stopping emulators."""

    def __init__(self, tmp_path: Path) -> None:
        self.tmp_path = tmp_path
        self._meshes: list[MeshEmulator] = []
        self._closers: list[Callable[[], Any]] = []
        self._count = 0

    def mesh(self, link_dir: bool = True, **config: Any) -> MeshEmulator:
        config.setdefault("seed", 1)
        directory = None
        if link_dir:
            self._count += 1
            directory = self.tmp_path / f"mesh{self._count}"
            directory.mkdir()
        emulator = MeshEmulator(EmulatorConfig(**config), link_dir=directory)
        self._meshes.append(emulator)
        return emulator.start()

    def device(self, port: str, baud: int = 115200) -> Any:
        from digi.xbee.devices import DigiMeshDevice

        device = DigiMeshDevice(port, baud)
        device.open()
        self._closers.append(device.close)
        return device

    def closing(self, obj: Any) -> Any:
        self._closers.append(obj.close)
        return obj

    def close(self) -> None:
        for close in reversed(self._closers):
            with contextlib.suppress(Exception):  # best-effort cleanup
                close()
        for emulator in self._meshes:
            emulator.stop()


@pytest.fixture
def harness(tmp_path: Path) -> Iterator[Harness]:
    h = Harness(tmp_path)
    try:
        yield h
    finally:
        h.close()
