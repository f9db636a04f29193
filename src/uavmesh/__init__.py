"""uavmesh: real-time contaminant mapping for fleets of fixed-wing sensing UAVs."""

from uavmesh.errors import UavmeshError

__all__ = ["UavmeshError", "__version__"]

__version__ = "0.1.0"
