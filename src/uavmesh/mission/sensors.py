"""The mission's simulated sensors: ``sim.gps``, ``sim.wind`` and ``sim.gas`` stamped at the
time of the position they describe.

The built-in simulated sensors read the flight's latest fixed step (every 0.2 s) and stamp
the sample with the time they publish it, up to a step later; a real GPS stamps a fix with
its epoch. These subclasses stamp every sample with the time of the flight state it read,
so the ground station locates each measurement exactly where it was taken, and the fixes'
stamps show the aircraft's step grid (which the ground planner uses, see
:mod:`uavmesh.mission.predict`). Kinds: ``uavmesh.mission.sensors:EpochGps`` etc.
"""

from __future__ import annotations

from typing import Any

from uavmesh.uav.messages import time_msg
from uavmesh.uav.simflight import CELL_M
from uavmesh.uav.simsensors import SimGas, SimGps, SimWind
from uavmesh.world.sensors import ppm_from_g_m3

__all__ = ["EpochGas", "EpochGps", "EpochWind"]

KINDS = {
    "gps": "uavmesh.mission.sensors:EpochGps",
    "wind": "uavmesh.mission.sensors:EpochWind",
    "gas": "uavmesh.mission.sensors:EpochGas",
}


def _stamp(sensor: Any, msg: Any, time: float) -> Any:
    msg.header.stamp = time_msg(sensor.store, time)
    return msg


class EpochGps(SimGps):
    """``sim.gps`` whose fixes carry the time of the position."""

    def publish_fix(self) -> None:
        state = self.sim.state()
        sigma = self.config.noise_m
        east, north = state.position_m
        if sigma:
            east += float(self.rng.normal(0.0, sigma))
            north += float(self.rng.normal(0.0, sigma))
        lat, lon, alt = self.sim.origin.to_geodetic(east, north, self.sim.altitude)
        status = self.store.types["sensor_msgs/msg/NavSatStatus"](status=0, service=1)
        variance = max(sigma, 0.01) ** 2
        msg = self.fix_pub.new(
            status=status, latitude=lat, longitude=lon, altitude=alt,
            position_covariance=[variance, 0, 0, 0, variance, 0, 0, 0, 4 * variance],
            position_covariance_type=2,
        )
        self.fix_pub.publish(_stamp(self, msg, state.time))


class EpochWind(SimWind):
    """``sim.wind`` whose samples carry the time of the position."""

    def tick(self) -> None:
        state = self.sim.state()
        sample = self.sim.atmosphere.sample(state.x, state.y, self.sim.world_time(state.time),
                                            rng=self.rng, wind_noise=self.config.noise)
        w = float(self.rng.normal(0.0, self.config.noise * CELL_M)) if self.config.noise else 0.0
        msg = self.pub.new(u=sample.u, v=sample.v, w=w,
                           airspeed=self.sim.flight.aircraft.speed * CELL_M)
        self.pub.publish(_stamp(self, msg, state.time))


class EpochGas(SimGas):
    """``sim.gas`` whose samples carry the time of the position."""

    def tick(self) -> None:
        state = self.sim.state()
        plume = self.sim.atmosphere.plume
        concentration = float(plume.concentration(state.x, state.y)) if plume is not None else 0.0
        if self.config.noise:
            concentration *= 1.0 + float(self.rng.normal(0.0, self.config.noise))
        ppm = ppm_from_g_m3(max(0.0, concentration), self.config.molar_mass_g_mol)
        msg = self.pub.new(sensor_id=self.config.sensor_id, ppm=ppm)
        self.pub.publish(_stamp(self, msg, state.time))
