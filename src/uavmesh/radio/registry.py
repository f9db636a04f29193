"""Open a :class:`~uavmesh.radio.Transport` from a URL: ``SCHEME://TARGET?KEY=VALUE&...``.

::

    open_transport("xbee:///dev/ttyUSB0?baud=9600")      # XBeeTransport on a serial port
    open_transport("emulator:///tmp/mesh/plane1")        # a mesh emulator node's pty
    open_transport("loopback://lab?name=uav1")           # the in-process loopback network "lab"

``TARGET`` is everything between ``://`` and ``?`` (percent-decoded), so a relative path
(``xbee://mesh/plane1``) stays relative and an absolute one has three slashes. Keyword
arguments of :func:`open_transport` go to the transport unchanged (``clock=``,
``reconnect_max=``, ...).

Each scheme maps to a factory ``(TransportUrl, **options) -> Transport``. The built-in ones
are named as ``"module:function"`` and imported on first use (so digi-xbee is only loaded
when an XBee is opened); :func:`register_transport` adds another. Adding a transport is its
module with such a factory plus one entry in :data:`BUILTIN_TRANSPORTS`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol
from urllib.parse import parse_qsl, unquote

from uavmesh.radio.errors import TransportUrlError
from uavmesh.radio.transport import Transport

__all__ = [
    "BUILTIN_TRANSPORTS",
    "TransportFactory",
    "TransportUrl",
    "open_transport",
    "parse_transport_url",
    "register_transport",
    "transport_schemes",
    "unregister_transport",
]


class TransportFactory(Protocol):
    """Opens the transport a parsed URL names; ``options`` are open_transport's keywords."""

    def __call__(self, url: TransportUrl, **options: Any) -> Transport: ...


BUILTIN_TRANSPORTS: dict[str, str] = {
    "emulator": "uavmesh.radio.emulator.port:open_emulator_url",
    "loopback": "uavmesh.radio.loopback:open_loopback_url",
    "xbee": "uavmesh.radio.xbee:open_xbee_url",
}
"""Scheme -> ``"module:function"`` of its factory, imported when the scheme is first opened."""

_registered: dict[str, TransportFactory | str] = dict(BUILTIN_TRANSPORTS)


@dataclass(frozen=True)
class TransportUrl:
    """A parsed transport URL; factories read their parameters through it."""

    text: str
    scheme: str
    target: str
    params: dict[str, str] = field(default_factory=dict)

    def error(self, problem: str) -> TransportUrlError:
        """A :class:`TransportUrlError` that names this URL."""
        return TransportUrlError(f"bad transport URL {self.text!r}: {problem}")

    def int_param(self, key: str, default: int) -> int:
        """Query parameter ``key`` as an int (``default`` when absent)."""
        value = self.params.get(key)
        if value is None:
            return default
        try:
            return int(value)
        except ValueError:
            raise self.error(f"{key} must be an integer, got {value!r}") from None

    def check_params(self, known: Iterable[str]) -> None:
        """Refuse query parameters the transport does not know."""
        unknown = sorted(set(self.params) - set(known))
        if unknown:
            allowed = ", ".join(sorted(known)) or "none"
            raise self.error(f"unknown parameter(s) {', '.join(unknown)} (allowed: {allowed})")


def parse_transport_url(url: str) -> TransportUrl:
    """Split ``url`` into scheme, target and parameters; the scheme must be registered."""
    scheme, sep, rest = url.partition("://")
    if not sep or not scheme:
        raise TransportUrlError(
            f"bad transport URL {url!r}: expected SCHEME://TARGET (known schemes: {_known()})"
        )
    scheme = scheme.lower()
    if scheme not in _registered:
        raise TransportUrlError(
            f"bad transport URL {url!r}: unknown scheme {scheme!r} (known schemes: {_known()})"
        )
    target, _, query = rest.partition("?")
    try:
        pairs = parse_qsl(query, keep_blank_values=True, strict_parsing=bool(query))
    except ValueError as exc:
        raise TransportUrlError(f"bad transport URL {url!r}: bad query ({exc})") from exc
    params: dict[str, str] = {}
    for key, value in pairs:
        if key in params:
            raise TransportUrlError(f"bad transport URL {url!r}: {key} given twice")
        params[key] = value
    return TransportUrl(url, scheme, unquote(target), params)


def open_transport(url: str, **options: Any) -> Transport:
    """Open the transport ``url`` names; ``options`` are passed to its constructor.

    Raises :class:`TransportUrlError` for a malformed URL or an unknown scheme; errors of
    opening the transport itself (e.g. :class:`~uavmesh.radio.RadioUnavailableError`) pass
    through.
    """
    parsed = parse_transport_url(url)
    return _factory(parsed.scheme)(parsed, **options)


def register_transport(scheme: str, factory: TransportFactory | str) -> None:
    """Make ``scheme://`` URLs open with ``factory`` (a callable or ``"module:function"``)."""
    if not scheme.isascii() or not scheme.isalnum() or not scheme.islower():
        raise ValueError(f"a scheme is lower-case letters and digits, got {scheme!r}")
    if scheme in _registered:
        raise ValueError(f"transport scheme {scheme!r} is already registered")
    _registered[scheme] = factory


def unregister_transport(scheme: str) -> None:
    """Forget ``scheme`` (KeyError if it is not registered)."""
    del _registered[scheme]


def transport_schemes() -> list[str]:
    """The registered schemes, sorted."""
    return sorted(_registered)


def _known() -> str:
    return ", ".join(transport_schemes())


def _factory(scheme: str) -> TransportFactory:
    entry = _registered[scheme]
    if not isinstance(entry, str):
        return entry
    module_name, _, name = entry.partition(":")
    factory: Callable[..., Transport] = getattr(importlib.import_module(module_name), name)
    return factory
