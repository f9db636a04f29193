"""Store URLs in their two shapes, independent of any backend.

- A *file* URL names a local file: ``SCHEME:///relative/path`` or ``SCHEME:////absolute/path``,
  optionally followed by ``?key=value`` options (``sqlite:///flight.sqlite?synchronous=FULL``).
- A *server* URL is handed whole to the backend's driver (``postgresql://user@host/db``).

Which scheme has which shape is the registry's business (:mod:`.registry`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from urllib.parse import parse_qs, parse_qsl, urlsplit, urlunsplit

from uavmesh.ground.errors import StoreUrlError

DEFAULT_URL = "sqlite:///uavmesh.sqlite"
SCHEME_SEPARATOR = "://"


@dataclass(frozen=True)
class StoreUrl:
    """A parsed store URL: ``backend`` names its backend (``sqlite``, ``postgresql`` ...)."""

    backend: str
    target: str  # a file URL's path, or the whole server URL
    options: dict[str, str] = field(default_factory=dict)
    is_file: bool = True

    @property
    def redacted(self) -> str:
        """The URL without a password, for logs and messages."""
        if self.is_file:
            return f"{self.backend}:///{self.target}"
        parts = urlsplit(self.target)
        if parts.password is None:
            return self.target
        netloc = parts.netloc.replace(f":{parts.password}@", ":***@", 1)
        return urlunsplit(parts._replace(netloc=netloc))

    @property
    def has_password(self) -> bool:
        """Whether the URL itself carries a password (in the authority or the query)."""
        if self.is_file:
            return False
        parts = urlsplit(self.target)
        return parts.password is not None or "password" in parse_qs(parts.query)


def scheme_of(url: str) -> str | None:
    """The part before ``://``, or None for a bare path."""
    scheme, separator, _rest = url.partition(SCHEME_SEPARATOR)
    return scheme if separator else None


def parse_file_url(url: str, backend: str) -> StoreUrl:
    """``SCHEME:///PATH?options`` -> the path (relative unless it starts with ``/``)."""
    rest = url.partition(SCHEME_SEPARATOR)[2]
    path, _, query = rest.partition("?")
    if not path.startswith("/") or len(path) < 2:
        scheme = scheme_of(url)
        raise StoreUrlError(
            f"{url!r}: write {scheme}:///relative/path or {scheme}:////absolute/path"
        )
    return StoreUrl(backend, path[1:], dict(parse_qsl(query, keep_blank_values=True)))


def parse_server_url(url: str, backend: str) -> StoreUrl:
    """A server URL stays whole: its driver reads host, database and options from it."""
    return StoreUrl(backend, url, {}, is_file=False)


def bare_path_url(path: str, backend: str) -> StoreUrl:
    """A bare path (no scheme) as a file URL of ``backend``."""
    return StoreUrl(backend, path, {})
