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

Credentials never live in this file: a password inside ``store.db`` is refused.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from uavmesh.ground.errors import GroundConfigError, StoreUrlError
from uavmesh.ground.store import DEFAULT_URL, parse_url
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


class GroundConfig(_Section):
    radio: RadioConfig | None = None  # required for live reception, not for --replay
    store: StoreConfig = StoreConfig()
    capture: CaptureConfig = CaptureConfig()
    signing: SigningConfig = SigningConfig()
    messages: MessagesConfig = MessagesConfig()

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
