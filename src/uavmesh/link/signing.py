"""Optional frame signing (docs/wire-format.md): an 8-byte HMAC-SHA256 trailer on every frame.

The tag is the first 8 bytes of ``HMAC-SHA256(key, source || frame)`` where ``source`` is the
sender's 64-bit radio address, big-endian. Binding the address means a frame recorded from
one radio cannot be replayed as coming from another. Keys come from a file or an environment
variable (never from code): hex text, at least 16 bytes (32 hex digits), whitespace ignored.
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import os
import secrets
import stat
from collections.abc import Mapping
from pathlib import Path

from uavmesh.codec import SIGNATURE_SIZE
from uavmesh.link.errors import SigningError

log = logging.getLogger(__name__)

MIN_KEY_BYTES = 16
_ADDRESS_LIMIT = 1 << 64


def _address_bytes(source: int) -> bytes:
    if not 0 <= source < _ADDRESS_LIMIT:
        raise ValueError(f"radio address {source!r} is not a 64-bit unsigned integer")
    return source.to_bytes(8, "big")


class Signer:
    """Signs and verifies frames with one shared key. Both ends must hold the same key."""

    __slots__ = ("_mac",)

    def __init__(self, key: bytes) -> None:
        if len(key) < MIN_KEY_BYTES:
            raise SigningError(f"a signing key needs at least {MIN_KEY_BYTES} bytes")
        self._mac = hmac.new(bytes(key), digestmod=hashlib.sha256)

    def tag(self, source: int, frame: bytes) -> bytes:
        """The 8-byte tag of ``frame`` sent by the radio at ``source``."""
        mac = self._mac.copy()
        mac.update(_address_bytes(source))
        mac.update(frame)
        return mac.digest()[:SIGNATURE_SIZE]

    def sign(self, source: int, frame: bytes) -> bytes:
        """``frame`` plus its tag: what goes on the air."""
        return frame + self.tag(source, frame)

    def verify(self, source: int, raw: bytes) -> bytes | None:
        """The frame inside ``raw`` if its tag verifies for ``source``, else ``None``."""
        if len(raw) <= SIGNATURE_SIZE:
            return None
        frame, tag = raw[:-SIGNATURE_SIZE], raw[-SIGNATURE_SIZE:]
        return frame if hmac.compare_digest(tag, self.tag(source, frame)) else None

    def __repr__(self) -> str:
        return "Signer(<key hidden>)"


def parse_key(text: str, where: str) -> bytes:
    """Key bytes from hex ``text``; ``where`` names the source in errors (never the key)."""
    compact = "".join(text.split())
    try:
        key = bytes.fromhex(compact)
    except ValueError:
        raise SigningError(f"signing key in {where} is not hex") from None
    if len(key) < MIN_KEY_BYTES:
        raise SigningError(
            f"signing key in {where} has {len(key)} bytes; at least {MIN_KEY_BYTES} are needed"
        )
    return key


def _read_key_file(path: Path) -> bytes:
    try:
        mode = path.stat().st_mode
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise SigningError(f"cannot read signing key file {path}: {exc}") from exc
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        log.warning("signing key file %s is readable by group or others; chmod 600 it", path)
    return parse_key(text, f"file {path}")


def load_key(
    file: str | Path | None = None,
    env: str | None = None,
    *,
    environ: Mapping[str, str] | None = None,
) -> bytes | None:
    """The signing key from the environment variable ``env`` or else ``file``; ``None`` if neither
    is configured (signing off).

    A variable that is named but unset falls back to ``file``; with no file that is an error
    (a configuration that asks for signing must not silently run unsigned).
    """
    environ = os.environ if environ is None else environ
    if env is not None:
        value = environ.get(env)
        if value is not None:
            return parse_key(value, f"environment variable {env}")
    if file is not None:
        return _read_key_file(Path(file))
    if env is not None:
        raise SigningError(f"signing key environment variable {env} is not set")
    return None


def load_signer(
    file: str | Path | None = None,
    env: str | None = None,
    *,
    environ: Mapping[str, str] | None = None,
) -> Signer | None:
    """:func:`load_key` wrapped in a :class:`Signer` (``None`` when signing is off)."""
    key = load_key(file, env, environ=environ)
    return None if key is None else Signer(key)


def generate_key() -> str:
    """A fresh random 32-byte key as hex text, ready for a key file."""
    return secrets.token_hex(32)
