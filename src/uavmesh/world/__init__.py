"""Simulated atmosphere for the planner and the UAV simulator (docs/planning.md).

* :class:`WindField` -- static or time-varying wind ``(2, X, Y)`` from sparse random control
  points and a cubic spline; :meth:`WindField.sample` reads it at any point.
* :func:`random_confidence` -- a prior confidence map.
* :class:`GaussianPlume` -- a contaminant plume along the mean wind.
* :class:`Atmosphere` -- wind + plume, :meth:`Atmosphere.sample` at a point and time.
"""

from uavmesh.world.atmosphere import Atmosphere, AtmosphereSample
from uavmesh.world.errors import FieldShapeError, WorldError
from uavmesh.world.fields import (
    ConfidenceMode,
    WindField,
    control_shape,
    cubic_interpolate,
    interpolation_weights,
    random_confidence,
    random_wind,
)
from uavmesh.world.plume import BRIGGS_RURAL, GaussianPlume, StabilityClass

__all__ = [
    "BRIGGS_RURAL",
    "Atmosphere",
    "AtmosphereSample",
    "ConfidenceMode",
    "FieldShapeError",
    "GaussianPlume",
    "StabilityClass",
    "WindField",
    "WorldError",
    "control_shape",
    "cubic_interpolate",
    "interpolation_weights",
    "random_confidence",
    "random_wind",
]
