"""GPS time, the one time scale on the wire (docs/wire-format.md): seconds since 1980-01-06,
no leap seconds.

Every layer that turns a system clock reading into wire time uses these, so the UAV's sample
times and the ground station's receive times are on the same scale and delays are true.
"""

GPS_EPOCH_UNIX = 315_964_800.0
"""Unix time of the GPS epoch, 1980-01-06T00:00:00 UTC."""

GPS_LEAP_SECONDS = 18
"""GPS - UTC in seconds (since 2017-01-01)."""


def unix_to_gps(unix_time: float, leap_seconds: int = GPS_LEAP_SECONDS) -> float:
    """The GPS time of a UTC instant given as Unix time."""
    return unix_time - GPS_EPOCH_UNIX + leap_seconds


def gps_to_unix(gps_time: float, leap_seconds: int = GPS_LEAP_SECONDS) -> float:
    """The Unix (UTC) time of a GPS time."""
    return gps_time + GPS_EPOCH_UNIX - leap_seconds
