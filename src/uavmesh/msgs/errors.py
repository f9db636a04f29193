"""Errors of the message-type layer."""

from uavmesh.errors import ConfigError, UavmeshError


class MsgError(UavmeshError):
    """Base class of message-type errors."""


class MsgDefinitionError(MsgError, ConfigError):
    """A ``.msg`` file (or a message directory the operator named) is malformed or missing;
    the message names the file and the line."""

    def __init__(self, path: str, line: int | None, reason: str) -> None:
        where = f"{path}:{line}" if line is not None else path
        super().__init__(f"{where}: {reason}")
        self.path = path
        self.line = line
        self.reason = reason


class DuplicateTypeError(MsgError):
    """Two definitions claim the same type name."""


class UnknownTypeError(MsgError):
    """A type name is not in the typestore; ``suggestions`` holds close names."""

    def __init__(self, type_name: str, suggestions: list[str]) -> None:
        hint = f" (did you mean: {', '.join(suggestions)}?)" if suggestions else ""
        super().__init__(f"unknown message type {type_name!r}{hint}")
        self.type_name = type_name
        self.suggestions = suggestions
