"""Sensor kinds: ``package.module:Class`` references, or names a simulator adds (``sim.gps``).

Named kinds come from the caller (a :class:`~uavmesh.uav.simulation.Simulator`'s
``sensor_kinds``): the on-board runtime knows no simulated sensor itself.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass

from pydantic import ValidationError

from uavmesh.uav.config import NodeConfig, SensorConfig, config_error
from uavmesh.uav.errors import SensorLoadError, UavConfigError

NO_NAMED_KINDS: Mapping[str, str] = {}
SIM_PREFIX = "sim."
"""Kinds of simulated sensors, resolved only through a simulator's ``sensor_kinds``."""


@dataclass(frozen=True)
class SensorSpec:
    """A resolved ``[[sensor]]`` section: its unique name, class and validated config."""

    name: str
    cls: type
    config: SensorConfig

    @property
    def is_sim(self) -> bool:
        return self.config.kind.startswith(SIM_PREFIX)


def resolve_kind(kind: str, kinds: Mapping[str, str] = NO_NAMED_KINDS) -> type:
    """The ``Sensor`` subclass named by ``kind`` (a key of ``kinds`` or a
    ``package.module:Class``); raises :class:`SensorLoadError`."""
    from uavmesh.uav.sensor import Sensor

    target = kinds.get(kind, kind)
    module_name, sep, attr = target.partition(":")
    if not sep or not module_name or not attr:
        if kind.startswith(SIM_PREFIX) and not kinds:
            raise SensorLoadError(
                f"sensor kind {kind!r} is simulated: the node needs a simulator (uavmesh.sim)"
            )
        known = "".join(f"{name}, " for name in sorted(kinds))
        raise SensorLoadError(
            f"unknown sensor kind {kind!r}: use {known}or 'package.module:Class'"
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


def _default_name(kind: str, cls: type, kinds: Mapping[str, str]) -> str:
    if kind in kinds:
        return kind.split(".", 1)[1]
    return cls.__name__.lower()


def resolve_sensors(
    config: NodeConfig, kinds: Mapping[str, str] = NO_NAMED_KINDS
) -> list[SensorSpec]:
    """Import every sensor's class (``kinds``: named kinds, as in :func:`resolve_kind`) and
    validate its section; names are made unique."""
    specs: list[SensorSpec] = []
    seen: set[str] = set()
    for index, section in enumerate(config.sensor):
        key = f"sensor[{index}]"
        try:
            cls = resolve_kind(section.kind, kinds)
        except SensorLoadError as exc:
            raise UavConfigError(f"{key}.kind", str(exc)) from None
        model: type[SensorConfig] = getattr(cls, "Config", SensorConfig)
        try:
            validated = model.model_validate(section.model_dump(exclude_unset=True))
        except ValidationError as exc:
            raise config_error(exc, key) from None
        name = validated.name or _default_name(section.kind, cls, kinds)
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
