"""The ground station's configuration file (``ground.toml``), validated with pydantic.

::

    [radio]
    port = "/dev/ttyUSB0"
    baud = 9600                         # the module's serial rate (XBee factory default)

    [store]
    db = "sqlite:///uavmesh.sqlite"     # or postgresql://user@host/dbname
    synchronous = "NORMAL"              # SQLite: NORMAL or FULL
    password_file = "/etc/uavmesh/db-password"   # optional; else PGPASSWORD / PGPASSFILE

    [capture]
    path = "captures/ground.jsonl"      # optional: record every received frame

    [signing]
    key_file = "/etc/uavmesh/mesh.key"  # optional (hex); $UAVMESH_SIGNING_KEY overrides it

    [messages]
    paths = ["./msgs"]                  # extra <pkg>/msg/<Type>.msg directories

    [plan]                              # optional: plan for the fleet (``--plan`` overrides)
    policy = "lawnmower"                # a mission policy or a trained policy directory
    uavs = ["uav1", "uav2"]             # the aircraft planned for, by hostname
    preset = "uavmesh"                  # the planner's POMDP numbers (its map shape: [map])

    [map]                               # required with a plan: the planned area, geolocated
    origin_latitude = 46.5191           # cell (0, 0), degrees WGS-84
    origin_longitude = 6.5668
    cell_m = 10.0                       # metres per cell
    width = 100                         # cells east
    height = 50                         # cells north


    [link]                              # bounds against a hostile radio neighbour (defaults)
    max_sources = 1024                  # sources with state; the idlest is evicted
    unregistered_ttl_s = 60.0           # a source without sensors is forgotten when idle this long
    max_codes = 64                      # sensor codes per source; the idlest is evicted
    duplicate_memory = 1024             # frames remembered per code for duplicate detection
    max_refused_names = 256             # refused type names / hostnames remembered
    refusal_rate = 1.0                  # refused specs handled per source and second ...
    refusal_burst = 20                  # ... after a burst; the rest dropped and counted
    max_age_s = 600.0                   # signed data older than this is refused
    max_ahead_s = 5.0                   # signed data further ahead of the ground's clock, too

    [fleet]                             # optional allow-list: nothing else gets any state
    hostnames = ["uav1", "uav2"]
    addresses = ["0013A20040A1B2C3"]    # 64-bit radio addresses, 16 hex digits

Credentials never live in this file: a password inside ``store.db`` is refused. The plan's
keys are checked here as numbers and names; what they name (policy, preset) is checked by
the planner when the station starts (a bad one exits 2 the same way).
"""

from __future__ import annotations

import os
import re
import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from uavmesh.ground.errors import GroundConfigError, StoreUrlError
from uavmesh.ground.store import DEFAULT_URL, parse_url
from uavmesh.link.frames import valid_text
from uavmesh.link.limits import SessionLimits
from uavmesh.radio.config import RadioConfig

SIGNING_KEY_ENV = "UAVMESH_SIGNING_KEY"


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class StoreConfig(_Section):
    db: str = DEFAULT_URL
    synchronous: Literal["NORMAL", "FULL"] = "NORMAL"
    password_file: Path | None = None

    @field_validator("db")
    @classmethod
    def _no_secret(cls, value: str) -> str:
        try:
            parsed = parse_url(value)
        except StoreUrlError as exc:
            raise ValueError(str(exc)) from None
        if parsed.has_password:
            raise ValueError("must not contain a password: use store.password_file or PGPASSWORD")
        return value


class CaptureConfig(_Section):
    path: Path | None = None


class SigningConfig(_Section):
    key_file: Path | None = None


class MessagesConfig(_Section):
    paths: list[Path] = Field(default_factory=list)


HOSTNAME_PATTERN = r"^[A-Za-z0-9_-]{1,32}$"
MAX_PLANNED_UAVS = 16


class PlanConfig(_Section):
    """``[plan]``: the planner loop the station runs (with ``policy`` or ``--plan``)."""

    policy: str | None = Field(default=None, min_length=1)
    uavs: list[str] = Field(default_factory=list, max_length=MAX_PLANNED_UAVS)
    preset: str = "uavmesh"
    seed: int = 0
    loiter_roll_deg: float = Field(default=30.0, ge=5.0, le=40.0)
    """The on-board loiter's roll (what the aircraft fly between plans)."""
    uplink_lead_s: float = Field(default=0.6, ge=0.0, le=30.0)
    plan_copies: int = Field(default=2, ge=1, le=5)
    """Each plan is sent at most this many times: again while the radio reports it
    undelivered (see ``MissionConfig.plan_copies``)."""
    wind_noise: float = Field(default=0.02, ge=0.0)
    wind_points: int = Field(default=150, ge=10)
    process: bool = True
    """Plan in a worker process, so the search never holds the radio drivers' interpreter
    (false: on the planner thread, as in tests)."""

    @field_validator("uavs")
    @classmethod
    def _hostnames(cls, value: list[str]) -> list[str]:
        for name in value:
            if not re.fullmatch(HOSTNAME_PATTERN, name):
                raise ValueError(f"not a hostname: {name!r}")
        if len(set(value)) != len(value):
            raise ValueError("a hostname is listed twice")
        return value


class MapConfig(_Section):
    """``[map]``: the planned area; cell ``(0, 0)`` at the origin, x east, y north."""

    origin_latitude: float = Field(ge=-90.0, le=90.0)
    origin_longitude: float = Field(ge=-180.0, le=180.0)
    origin_altitude_m: float = 0.0
    cell_m: float = Field(gt=0.0, le=10_000.0)
    width: int = Field(ge=2, le=10_000)
    height: int = Field(ge=2, le=10_000)


class LinkConfig(_Section):
    """Bounds of the ground's receiver session (:class:`~uavmesh.link.SessionLimits`)."""

    max_sources: int = Field(default=1024, ge=1)
    unregistered_ttl_s: float = Field(default=60.0, gt=0)
    max_codes: int = Field(default=64, ge=1)
    duplicate_memory: int = Field(default=1024, ge=1)
    max_refused_names: int = Field(default=256, ge=1)
    refusal_rate: float = Field(default=1.0, ge=0)
    refusal_burst: int = Field(default=20, ge=1)
    max_age_s: float = Field(default=600.0, gt=0)
    max_ahead_s: float = Field(default=5.0, ge=0)


class FleetConfig(_Section):
    """The optional allow-list: hostnames and/or radio addresses (16 hex digits)."""

    hostnames: list[str] | None = None
    addresses: list[str] | None = None

    @field_validator("hostnames")
    @classmethod
    def _hostnames(cls, value: list[str] | None) -> list[str] | None:
        for name in value or ():
            if not valid_text(name):
                raise ValueError(f"hostname {name!r} must match [A-Za-z0-9_./-]{{1,64}}")
        return value

    @field_validator("addresses")
    @classmethod
    def _addresses(cls, value: list[str] | None) -> list[str] | None:
        for text in value or ():
            if len(text) != 16 or any(c not in "0123456789abcdefABCDEF" for c in text):
                raise ValueError(f"address {text!r} is not 16 hex digits")
        return value


class GroundConfig(_Section):
    radio: RadioConfig | None = None  # required for live reception, not for --replay
    store: StoreConfig = StoreConfig()
    capture: CaptureConfig = CaptureConfig()
    signing: SigningConfig = SigningConfig()
    messages: MessagesConfig = MessagesConfig()
    plan: PlanConfig = PlanConfig()
    map: MapConfig | None = None  # required with a plan
    link: LinkConfig = LinkConfig()
    fleet: FleetConfig = FleetConfig()

    def session_limits(self) -> SessionLimits:
        """``[link]`` and ``[fleet]`` as the receiver session's limits."""
        link, fleet = self.link, self.fleet
        return SessionLimits(
            max_sources=link.max_sources, unregistered_ttl=link.unregistered_ttl_s,
            max_codes=link.max_codes, duplicate_memory=link.duplicate_memory,
            max_refused_names=link.max_refused_names, refusal_rate=link.refusal_rate,
            refusal_burst=link.refusal_burst, max_age=link.max_age_s,
            max_ahead=link.max_ahead_s,
            fleet_hostnames=frozenset(fleet.hostnames) if fleet.hostnames is not None else None,
            fleet_addresses=(frozenset(int(a, 16) for a in fleet.addresses)
                             if fleet.addresses is not None else None),
        )

    def db_password(self) -> str | None:
        """The database password from ``store.password_file`` (None: libpq's environment)."""
        path = self.store.password_file
        if path is None:
            return None
        try:
            return path.read_text(encoding="utf-8").strip()
        except OSError as exc:
            raise GroundConfigError("store.password_file", f"cannot read {path}: {exc}") from exc

    def signing_key(self) -> bytes | None:
        """The signing key from ``signing.key_file`` or ``$UAVMESH_SIGNING_KEY`` (None: off)."""
        return load_signing_key(self.signing.key_file)


def load_signing_key(path: Path | None) -> bytes | None:
    """The key from ``$UAVMESH_SIGNING_KEY`` if set, else from ``path`` (hex text; link rules).

    None when neither is configured: signing off.
    """
    from uavmesh.link.errors import SigningError
    from uavmesh.link.signing import load_key

    env = SIGNING_KEY_ENV if SIGNING_KEY_ENV in os.environ else None
    try:
        return load_key(path, env)
    except SigningError as exc:
        raise GroundConfigError(SIGNING_KEY_ENV if env else "signing.key_file", str(exc)) from exc


def _first_error(exc: ValidationError) -> GroundConfigError:
    error = exc.errors()[0]
    key = ".".join(str(part) for part in error["loc"])
    message = error["msg"]
    if error["type"] == "extra_forbidden":
        message = "unknown key"
    elif error["type"] == "missing":
        message = "required key is missing"
    elif "input" in error and error["type"] != "value_error":
        message = f"{message} (got {error['input']!r})"
    return GroundConfigError(key, message.removeprefix("Value error, "))


def not_utf8(exc: UnicodeDecodeError) -> str:
    """Where a file that is not UTF-8 text goes wrong, for an operator's error message."""
    data = bytes(exc.object)
    line = data.count(b"\n", 0, exc.start) + 1
    column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
    return (f"line {line}, column {column}: byte 0x{data[exc.start]:02x} is not UTF-8"
            " (save the file as UTF-8)")


def load_config(path: Path) -> GroundConfig:
    """Read and validate ``path``; ``GroundConfigError`` names the offending key."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise GroundConfigError("", f"cannot read {path}: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise GroundConfigError("", f"{path}: {not_utf8(exc)}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise GroundConfigError("", f"{path}: not valid TOML: {exc}") from exc
    try:
        return GroundConfig.model_validate(data)
    except ValidationError as exc:
        raise _first_error(exc) from exc
