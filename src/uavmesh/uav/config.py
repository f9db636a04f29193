"""The node configuration (``uavmesh uav --config plane.toml``), validated at load with pydantic.

An unknown key or a bad value raises :class:`~uavmesh.uav.errors.UavConfigError` naming the
key (``sensor[1].rate_hz``); the command exits 2 on it. Each ``[[sensor]]`` section is
validated against its sensor class's ``Config`` model (:class:`SensorConfig` or a subclass).
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from uavmesh.link.packing import DEFAULT_PACK_BUDGET_S
from uavmesh.radio.config import RadioConfig
from uavmesh.uav.errors import UavConfigError
from uavmesh.uav.names import NAME_RE

HOSTNAME_PATTERN = NAME_RE.pattern
ADDRESS_PATTERN = r"^[0-9A-Fa-f]{16}$"

DEFAULT_ORIGIN = (46.5191, 6.5668, 400.0)
"""Latitude (deg), longitude (deg) and altitude (m) of the simulated map's cell (0, 0)."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class NodeRadioConfig(RadioConfig):
    """``[radio]``: the XBee module the node transmits through (``port``, ``baud``: see
    :class:`~uavmesh.radio.RadioConfig`) and the node's link settings."""

    ground: str = Field(pattern=ADDRESS_PATTERN)
    signing_key_file: str = ""
    signing_key_env: str = ""
    """Name of an environment variable holding the hex key (takes precedence over the file)."""
    max_payload: int | None = Field(default=None, ge=11, le=65535)
    """Override the payload limit reported by the module (its ``NP``)."""


class LogConfig(_Strict):
    """``[log]``: the local flight log."""

    dir: Path = Path("flights")
    enabled: bool = True
    rotate_mb: float = Field(default=256.0, gt=0)
    queue: int = Field(default=10000, ge=1)


class GpsConfig(_Strict):
    """``[gps]``: conversion of system time to GPS time."""

    window: int = Field(default=16, ge=2)
    require_fix: bool = False
    """Before the first PPS pulse: hold samples in their (bounded) queues (True) or convert the
    system clock nominally, UTC -> GPS (False)."""


class TransmitConfig(_Strict):
    """``[transmit]``: defaults of every transmitted topic."""

    queue: int = Field(default=64, ge=1)
    rate_hz: float | None = Field(default=None, gt=0)
    spec_retry_s: float = Field(default=1.0, gt=0)
    spec_retry_max_s: float = Field(default=30.0, gt=0)
    pack_budget_s: float = Field(default=DEFAULT_PACK_BUDGET_S, ge=0, le=10)
    """How long a sample may wait to share a radio payload with later ones (packed frames,
    DESIGN §2); 0 sends one frame per payload, for a ground station older than packing."""


class TopicConfig(_Strict):
    """``[topic.<name>]``: per-topic transmission settings."""

    rate_hz: float | None = Field(default=None, gt=0)
    queue: int | None = Field(default=None, ge=1)
    transmit: bool = True


class BusConfig(_Strict):
    """``[bus]``: in-process (default) or Cyclone DDS with ROS 2 naming."""

    kind: Literal["inprocess", "dds"] = "inprocess"
    domain_id: int = Field(default=0, ge=0, le=232)
    interface: str = Field(default="127.0.0.1", min_length=1)
    """The one network interface DDS uses (an address or a name such as ``eth0``). The
    default keeps DDS, which is unauthenticated, on this machine."""


class SimConfig(_Strict):
    """``[sim]``: the simulated flight and world driving ``sim.*`` sensors."""

    seed: int = 1
    start: tuple[float, float, float] = (20.0, 20.0, 0.0)
    """x, y (map cells of 10 m) and heading (rad)."""
    origin: tuple[float, float, float] = DEFAULT_ORIGIN
    altitude: float = 100.0
    """Flight altitude above the origin, metres."""
    clock_rate: float = Field(default=1.0, gt=0)
    """Simulated time runs this many times faster than real time."""
    loiter_roll_deg: float = Field(default=20.0, ge=-40.0, le=40.0)
    """Roll held when no plan is active (a fixed loiter)."""
    map_size: tuple[int, int] = (100, 50)
    guard_preset: str | None = None
    """A planner preset's name: without a plan fly that preset's geofenced loiter (instead of
    the fixed roll), and vet every uplinked plan on board against the map (as a mission's
    fleet does); None: neither."""
    stale_plan_s: float | None = Field(default=None, gt=0)
    """With ``guard_preset``: drop a plan whose start passed more than this long ago."""

    @field_validator("map_size")
    @classmethod
    def _positive_map(cls, value: tuple[int, int]) -> tuple[int, int]:
        if min(value) <= 0:
            raise ValueError("map_size must be positive")
        return value


class SensorConfig(BaseModel):
    """One ``[[sensor]]`` section. Sensor classes subclass it as their ``Config``.

    The base accepts extra keys (for sensors that declare no model); a subclass that sets
    ``model_config = ConfigDict(extra="forbid")`` rejects keys it does not know.
    """

    model_config = ConfigDict(extra="allow", frozen=True)

    kind: str = Field(min_length=1)
    name: str | None = Field(default=None, pattern=HOSTNAME_PATTERN)
    rate_hz: float = Field(default=1.0, gt=0)
    topic: str | None = Field(default=None, pattern=HOSTNAME_PATTERN)


class StrictSensorConfig(SensorConfig):
    """A sensor ``Config`` base that rejects unknown keys."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class NodeConfig(_Strict):
    """The whole node configuration."""

    hostname: str = Field(pattern=HOSTNAME_PATTERN)
    radio: NodeRadioConfig | None = None
    """Without ``[radio]`` the node transmits nothing (a sensor process on the DDS bus)."""
    log: LogConfig = LogConfig()
    gps: GpsConfig = GpsConfig()
    transmit: TransmitConfig = TransmitConfig()
    topic: dict[str, TopicConfig] = Field(default_factory=dict)
    bus: BusConfig = BusConfig()
    sim: SimConfig | None = None
    msg_paths: list[Path] = Field(default_factory=list)
    sensor: list[SensorConfig] = Field(default_factory=list)

    @field_validator("hostname")
    @classmethod
    def _hostname_stays_in_log_dir(cls, value: str) -> str:
        # The hostname names the flight-log folder <log.dir>/<hostname>: it must not leave it.
        parts = value.split("/")
        if value.startswith("/") or any(part in ("", ".", "..") for part in parts):
            raise ValueError(
                f"{value!r} must be a relative name without empty, '.' or '..' parts: it names"
                " the flight-log folder <log.dir>/<hostname>"
            )
        return value

    def topic_config(self, topic: str) -> TopicConfig:
        return self.topic.get(topic, TopicConfig())

    @property
    def sim_or_default(self) -> SimConfig:
        return self.sim if self.sim is not None else SimConfig()


def _key(loc: tuple[int | str, ...]) -> str:
    parts: list[str] = []
    for item in loc:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        elif item in ("function-after", "function-before", "function-wrap"):
            continue
        else:
            parts.append(("." if parts else "") + str(item))
    return "".join(parts)


def config_error(exc: ValidationError, prefix: str = "") -> UavConfigError:
    """The first error of ``exc`` as a :class:`UavConfigError` naming its key."""
    first = exc.errors()[0]
    key = _key(tuple(first["loc"]))
    key = f"{prefix}.{key}" if prefix and key else prefix or key
    message = first["msg"]
    if first["type"] == "extra_forbidden":
        message = "unknown key"
    elif first["type"] == "value_error":  # our own validators name the value already
        message = message.removeprefix("Value error, ")
    elif "input" in first and first["type"] != "missing":
        message = f"{message} (got {first['input']!r})"
    return UavConfigError(key, message)


def parse_config(data: Mapping[str, Any]) -> NodeConfig:
    """Validate a parsed TOML document (sections of sensors are checked by their classes later)."""
    try:
        return NodeConfig.model_validate(dict(data))
    except ValidationError as exc:
        raise config_error(exc) from None


def read_toml(path: Path) -> dict[str, Any]:
    """The TOML document at ``path``; unreadable or malformed files raise UavConfigError."""
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except OSError as exc:
        raise UavConfigError(str(path), f"cannot read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise UavConfigError(str(path), f"not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        data = bytes(exc.object)
        line = data.count(b"\n", 0, exc.start) + 1
        raise UavConfigError(str(path), f"line {line}: byte 0x{data[exc.start]:02x} is not"
                             " UTF-8 (save the file as UTF-8)") from None


def load_config(path: Path | str, kinds: Mapping[str, str] | None = None) -> NodeConfig:
    """Read and validate ``path``, including every sensor section against its class
    (``kinds``: named sensor kinds, e.g. a simulator's ``sensor_kinds``)."""
    from uavmesh.uav.registry import resolve_sensors

    config = parse_config(read_toml(Path(path)))
    resolve_sensors(config, kinds or {})  # imports each sensor class and validates its section
    return config
