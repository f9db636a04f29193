"""Errors of the on-board runtime."""

from uavmesh.errors import ConfigError, UavmeshError


class UavError(UavmeshError):
    """Base class of on-board runtime errors."""


class UavConfigError(UavError, ConfigError):
    """The node configuration is invalid; the message names the offending key."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"{key}: {reason}" if key else reason)
        self.key = key
        self.reason = reason


class TopicNameError(UavError):
    """A topic or hostname does not match ``[A-Za-z0-9_./-]{1,64}``."""


class PublishError(UavError):
    """A sensor published a message that is not an instance of its publisher's type."""


class BusError(UavError):
    """The message bus cannot create a publisher or subscription."""


class SensorLoadError(UavError):
    """A sensor kind cannot be resolved to a ``Sensor`` subclass."""


class NoGpsFixError(UavError):
    """A system time cannot be converted: no GPS time reference has been received yet."""


class FlightLogError(UavError):
    """The flight log cannot be opened or written."""


class CodeTableError(UavError):
    """The persisted sensor-code table is unreadable, or every sensor code is in use."""


class TransmitterError(UavError):
    """The transmitter cannot be set up (radio, key file)."""


class NewSensorError(UavError):
    """``uavmesh new-sensor`` cannot generate the requested files."""
