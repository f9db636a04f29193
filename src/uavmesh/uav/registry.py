"""Sensor kinds: ``sim.gps``-style built-in names and ``package.module:Class`` references."""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from pydantic import ValidationError

from uavmesh.uav.config import NodeConfig, SensorConfig, config_error
from uavmesh.uav.errors import SensorLoadError, UavConfigError

BUILTIN_SENSORS: dict[str, str] = {
    "sim.gps": "uavmesh.uav.simsensors:SimGps",
    "sim.pth": "uavmesh.uav.simsensors:SimPth",
    "sim.wind": "uavmesh.uav.simsensors:SimWind",
    "sim.gas": "uavmesh.uav.simsensors:SimGas",
}
"""Names accepted as ``kind`` besides ``package.module:Class``."""


@dataclass(frozen=True)
class SensorSpec:
    """A resolved ``[[sensor]]`` section: its unique name, class and validated config."""

    name: str
    cls: type
    config: SensorConfig

    @property
    def is_sim(self) -> bool:
        return self.config.kind.startswith("sim.")


def resolve_kind(kind: str) -> type:
    """The ``Sensor`` subclass named by ``kind``; raises :class:`SensorLoadError`."""
    from uavmesh.uav.sensor import Sensor

    target = BUILTIN_SENSORS.get(kind, kind)
    module_name, sep, attr = target.partition(":")
    if not sep or not module_name or not attr:
        known = ", ".join(sorted(BUILTIN_SENSORS))
        raise SensorLoadError(
            f"unknown sensor kind {kind!r}: use {known} or 'package.module:Class'"
        )
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise SensorLoadError(
            f"cannot import {module_name!r} for sensor kind {kind!r}: {exc}"
        ) from exc
    cls = getattr(module, attr, None)
    if not isinstance(cls, type) or not issubclass(cls, Sensor):
        raise SensorLoadError(f"{target!r} is not a uavmesh.uav.Sensor subclass")
    return cls


def _default_name(kind: str, cls: type) -> str:
    if kind in BUILTIN_SENSORS:
        return kind.split(".", 1)[1]
    return cls.__name__.lower()


def resolve_sensors(config: NodeConfig) -> list[SensorSpec]:
    """Import every sensor's class and validate its section; names are made unique."""
    specs: list[SensorSpec] = []
    seen: set[str] = set()
    for index, section in enumerate(config.sensor):
        key = f"sensor[{index}]"
        try:
            cls = resolve_kind(section.kind)
        except SensorLoadError as exc:
            raise UavConfigError(f"{key}.kind", str(exc)) from None
        model: type[SensorConfig] = getattr(cls, "Config", SensorConfig)
        try:
            validated = model.model_validate(section.model_dump(exclude_unset=True))
        except ValidationError as exc:
            raise config_error(exc, key) from None
        name = validated.name or _default_name(section.kind, cls)
        if name in seen:
            if validated.name:
                raise UavConfigError(f"{key}.name", f"duplicate sensor name {name!r}")
            suffix = 2
            while f"{name}{suffix}" in seen:
                suffix += 1
            name = f"{name}{suffix}"
        seen.add(name)
        specs.append(SensorSpec(name, cls, validated))
    return specs
