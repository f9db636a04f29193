"""Root of every error uavmesh raises; each subpackage subclasses it in its own ``errors.py``."""


class UavmeshError(Exception):
    """Base class of all uavmesh errors."""


class ConfigError(UavmeshError):
    """A configuration file or command-line value is invalid."""
