"""Errors of the ground station: store, capture, configuration and runtime."""

from uavmesh.errors import ConfigError, UavmeshError


class GroundError(UavmeshError):
    """Base class of ground-station errors."""


class StoreError(GroundError):
    """The time-series store cannot be opened, read or written."""


class StoreUrlError(StoreError):
    """A store URL has an unknown scheme or a bad option."""


class StoreMissingError(StoreError):
    """A store opened for reading does not exist."""


class ExportError(GroundError):
    """Rows cannot be exported (unknown type, definition mismatch, bad output path)."""


class GroundConfigError(GroundError, ConfigError):
    """The ground-station configuration file is invalid; ``key`` names the offending entry."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"{key}: {message}" if key else message)
        self.key = key


class StationError(GroundError):
    """The ground station cannot do what was asked (unknown UAV, closed station, ...)."""


class PostgresUnavailableError(GroundError):
    """No PostgreSQL server binaries were found for a temporary server."""
