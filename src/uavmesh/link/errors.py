"""Errors of the link layer.

Bytes from the air never raise: they decode to a :class:`~uavmesh.link.frames.BadFrame`.
These errors are for programming and configuration mistakes only.
"""

from uavmesh.errors import UavmeshError


class LinkError(UavmeshError):
    """Base class of link-layer errors."""


class FrameError(LinkError):
    """A frame built in code has an invalid field (code out of range, bad text, ...)."""


class SigningError(LinkError):
    """A signing key is missing, unreadable or malformed (the message never shows the key)."""


class SessionError(LinkError):
    """A session is used wrongly: a non-transmittable layout, a code taken twice, ..."""
