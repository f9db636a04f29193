"""Errors of the layout compiler and codec."""

from uavmesh.errors import UavmeshError


class CodecError(UavmeshError):
    """Base class of codec errors."""


class PayloadSizeError(CodecError):
    """A payload does not have the layout's length."""

    def __init__(self, type_name: str, expected: int, got: int) -> None:
        super().__init__(f"{type_name}: payload of {got} bytes, expected {expected}")
        self.expected = expected
        self.got = got


class PackError(CodecError):
    """A message value does not fit its field's wire type."""
