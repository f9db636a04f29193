"""Simulated sensors: ``sim.gps``, ``sim.pth``, ``sim.wind``, ``sim.gas``.

They read a :class:`Simulation` (the node's simulated flight plus the world's atmosphere) at
the aircraft's position and the node's clock, add seeded noise and publish the usual messages.
``[sim]`` in the node configuration sets the start, origin and seed; a mission passes one
shared :class:`~uavmesh.world.Atmosphere` to every node so the fleet flies in the same wind.

=============  ==============================================  =============================
kind           publishes (default topic)                       options (besides ``rate_hz``)
=============  ==============================================  =============================
``sim.gps``    ``sensor_msgs/msg/NavSatFix`` (``gps/fix``),     ``noise_m``, ``pps``,
               ``sensor_msgs/msg/TimeReference`` at each PPS    ``pps_jitter_s``,
               edge, local (``gps/time_ref``)                   ``time_ref_topic``
``sim.pth``    ``environ_msgs/msg/Pth`` (``pth``)               ``serial``, ``humidity``,
                                                                ``noise``
``sim.wind``   ``environ_msgs/msg/Wind`` (``wind``)             ``noise``
``sim.gas``    ``environ_msgs/msg/Gas`` (``gas``)               ``sensor_id``, ``noise``,
                                                                ``molar_mass_g_mol``
=============  ==============================================  =============================
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import Field

from uavmesh.sim.errors import SimError
from uavmesh.sim.flight import FlightState, SimFlight
from uavmesh.uav.config import SimConfig, StrictSensorConfig
from uavmesh.uav.gpstime import unix_to_gps
from uavmesh.uav.messages import time_msg
from uavmesh.uav.sensor import Sensor
from uavmesh.world import Atmosphere, GaussianPlume, WindField
from uavmesh.world.sensors import (
    CELL_M,
    GeoOrigin,
    isa_pressure_hpa,
    isa_temperature_c,
    ppm_from_g_m3,
)

__all__ = [
    "SimGas",
    "SimGps",
    "SimPth",
    "SimWind",
    "Simulation",
    "build_simulation",
    "default_atmosphere",
]


def default_atmosphere(config: SimConfig) -> Atmosphere:
    """The world a stand-alone simulated node flies in: seeded wind and a plume."""
    rng = np.random.default_rng(config.seed)
    wind = WindField.random(rng, config.map_size)
    source = (config.map_size[0] * 0.2, config.map_size[1] * 0.5)
    return Atmosphere(wind, GaussianPlume.from_wind(wind, source=source))


@dataclass
class Simulation:
    """What simulated sensors read: the flight, the atmosphere, the geodetic origin."""

    flight: SimFlight
    atmosphere: Atmosphere
    origin: GeoOrigin
    altitude: float = 100.0
    seed: int = 1
    t0: float = 0.0
    _streams: dict[str, np.random.Generator] = field(default_factory=dict)

    def rng(self, name: str) -> np.random.Generator:
        """A seeded noise stream per sensor name (reproducible, independent of start order)."""
        if name not in self._streams:
            salt = int.from_bytes(name.encode("utf-8")[:8].ljust(8, b"\0"), "little")
            self._streams[name] = np.random.default_rng([self.seed, salt])
        return self._streams[name]

    def world_time(self, system_time: float) -> float:
        """Seconds since the simulation started (the atmosphere's time axis)."""
        return system_time - self.t0

    def state(self) -> FlightState:
        return self.flight.state

    def stats(self) -> dict[str, Any]:
        """Where the aircraft is now, JSON-friendly (for the node's stats)."""
        state = self.flight.state
        return {"x": state.x, "y": state.y, "psi": state.psi, "cell": list(state.cell)}

    def record(self) -> dict[str, Any]:
        """The flight as flown, JSON-friendly: its trajectory (system time, x, y, psi, roll),
        when it left the map and what the on-board plan guard did."""
        flight = self.flight
        guard = flight.guard
        return {
            "trajectory": [[s.time, s.x, s.y, s.psi, s.roll] for s in list(flight.trajectory)],
            "left_map_at": flight.left_map_at,
            "guard": None if guard is None else dict(vars(guard.counts)),
        }


def _simulation(sensor: Sensor) -> Simulation:
    sim = sensor.context.sim
    if not isinstance(sim, Simulation):
        raise SimError(f"sensor {sensor.name} ({sensor.config.kind}) needs a simulation: add [sim]")
    return sim


class _EpochSensor(Sensor):
    """A sensor that measures the flight state: one reading per state, as a real sensor
    gives one per epoch. A timer catching up after a stall fires back to back within one
    flight step; those ticks would repeat the stamp with fresh noise, and two readings that
    disagree at one time and place are not a measurement."""

    sim: Simulation
    _last_epoch: float | None = None

    def _new_state(self) -> FlightState | None:
        state = self.sim.state()
        if state.time == self._last_epoch:
            return None
        self._last_epoch = state.time
        return state


class SimGpsConfig(StrictSensorConfig):
    noise_m: float = Field(default=0.5, ge=0)
    pps: bool = True
    pps_jitter_s: float = Field(default=0.0, ge=0)
    time_ref_topic: str = Field(default="gps/time_ref", pattern=r"^[A-Za-z0-9_./-]{1,64}$")


class SimGps(_EpochSensor):
    """A GPS receiver: NavSatFix of the simulated position and a PPS time reference."""

    Config = SimGpsConfig

    def start(self) -> None:
        self.sim = _simulation(self)
        self.rng = self.sim.rng(self.name)
        self.fix_pub = self.create_publisher(
            "sensor_msgs/msg/NavSatFix", self.config.topic or "gps/fix"
        )
        self.create_timer(1.0 / self.config.rate_hz, self.publish_fix)
        if self.config.pps:
            self.ref_pub = self.create_local_publisher(
                "sensor_msgs/msg/TimeReference", self.config.time_ref_topic
            )
            self._pulse_timer = self.create_timer(
                1.0, self.publish_pulse, first=math.floor(self.now()) + 1.0
            )

    def publish_fix(self) -> None:
        state = self._new_state()
        if state is None:
            return
        sigma = self.config.noise_m
        east, north = state.position_m
        if sigma:
            east += float(self.rng.normal(0.0, sigma))
            north += float(self.rng.normal(0.0, sigma))
        lat, lon, alt = self.sim.origin.to_geodetic(east, north, self.sim.altitude)
        status = self.typestore.types["sensor_msgs/msg/NavSatStatus"](status=0, service=1)
        variance = max(sigma, 0.01) ** 2
        msg = self.fix_pub.new(
            status=status,
            latitude=lat,
            longitude=lon,
            altitude=alt,
            position_covariance=[variance, 0, 0, 0, variance, 0, 0, 0, 4 * variance],
            position_covariance_type=2,
        )
        self.fix_pub.publish(_at_state_time(self, msg, state))

    def publish_pulse(self) -> None:
        edge = float(round(self._pulse_timer.due))  # the pulse is on the whole UTC second
        jitter = self.config.pps_jitter_s
        system = edge + (float(self.rng.normal(0.0, jitter)) if jitter else 0.0)
        ref = self.ref_pub.new(
            time_ref=time_msg(self.typestore, unix_to_gps(edge)), source="sim.gps"
        )
        ref.header.stamp = time_msg(self.typestore, system)
        self.ref_pub.publish(ref)


class SimPthConfig(StrictSensorConfig):
    serial: int = Field(default=1, ge=0, le=65535)
    humidity: float = Field(default=55.0, ge=0, le=100)
    noise: float = Field(default=0.05, ge=0)
    """Relative standard deviation of every reading."""


class SimPth(Sensor):
    """Pressure, temperature and humidity from the standard atmosphere at flight altitude."""

    Config = SimPthConfig

    def start(self) -> None:
        self.sim = _simulation(self)
        self.rng = self.sim.rng(self.name)
        self.pub = self.create_publisher("environ_msgs/msg/Pth", self.config.topic or "pth")
        self.create_timer(1.0 / self.config.rate_hz, self.tick)

    def _noisy(self, value: float, scale: float) -> float:
        return (
            value + float(self.rng.normal(0.0, self.config.noise * scale))
            if self.config.noise
            else value
        )

    def tick(self) -> None:
        altitude = self.sim.origin.altitude + self.sim.altitude
        humidity = float(np.clip(self._noisy(self.config.humidity, 10.0), 0.0, 100.0))
        self.pub.publish(
            self.pub.new(
                serial=self.config.serial,
                pressure=self._noisy(isa_pressure_hpa(altitude), 1.0),
                temperature=self._noisy(isa_temperature_c(altitude), 1.0),
                humidity=humidity,
            )
        )


def _at_state_time(sensor: Sensor, msg: Any, state: FlightState) -> Any:
    """Stamp ``msg`` with the time of the flight state it describes, as a real sensor stamps
    its epoch: the flight steps every 0.2 s, so "now" can be up to a step after the position,
    and the ground station locates each measurement by its stamp."""
    msg.header.stamp = time_msg(sensor.typestore, state.time)
    return msg


class SimWindConfig(StrictSensorConfig):
    noise: float = Field(default=0.02, ge=0)
    """Standard deviation of each wind component, cells/s."""


class SimWind(_EpochSensor):
    """The world's wind at the aircraft plus noise (``environ_msgs/Wind``, cells/s)."""

    Config = SimWindConfig

    def start(self) -> None:
        self.sim = _simulation(self)
        self.rng = self.sim.rng(self.name)
        self.pub = self.create_publisher("environ_msgs/msg/Wind", self.config.topic or "wind")
        self.create_timer(1.0 / self.config.rate_hz, self.tick)

    def tick(self) -> None:
        state = self._new_state()
        if state is None:
            return
        t = self.sim.world_time(state.time)
        sample = self.sim.atmosphere.sample(
            state.x, state.y, t, rng=self.rng, wind_noise=self.config.noise
        )
        w = float(self.rng.normal(0.0, self.config.noise * CELL_M)) if self.config.noise else 0.0
        msg = self.pub.new(
            u=sample.u, v=sample.v, w=w, airspeed=self.sim.flight.aircraft.speed * CELL_M
        )
        self.pub.publish(_at_state_time(self, msg, state))


class SimGasConfig(StrictSensorConfig):
    sensor_id: int = Field(default=1, ge=0, le=255)
    noise: float = Field(default=0.05, ge=0)
    """Relative (multiplicative) standard deviation."""
    molar_mass_g_mol: float = Field(default=16.04, gt=0)
    """Of the gas, for ppm: methane by default."""


class SimGas(_EpochSensor):
    """The plume's concentration at the aircraft (``environ_msgs/Gas``, ppm)."""

    Config = SimGasConfig

    def start(self) -> None:
        self.sim = _simulation(self)
        self.rng = self.sim.rng(self.name)
        self.pub = self.create_publisher("environ_msgs/msg/Gas", self.config.topic or "gas")
        self.create_timer(1.0 / self.config.rate_hz, self.tick)

    def tick(self) -> None:
        state = self._new_state()
        if state is None:
            return
        plume = self.sim.atmosphere.plume
        # The plume alone (Atmosphere.sample would also evaluate the wind spline, unused here).
        concentration = float(plume.concentration(state.x, state.y)) if plume is not None else 0.0
        if self.config.noise:
            concentration *= 1.0 + float(self.rng.normal(0.0, self.config.noise))
        ppm = ppm_from_g_m3(max(0.0, concentration), self.config.molar_mass_g_mol)
        msg = self.pub.new(sensor_id=self.config.sensor_id, ppm=ppm)
        self.pub.publish(_at_state_time(self, msg, state))


def build_simulation(
    config: SimConfig,
    flight: SimFlight,
    *,
    atmosphere: Atmosphere | None = None,
    t0: float,
) -> Simulation:
    """The :class:`Simulation` of a node from its ``[sim]`` section."""
    return Simulation(
        flight=flight,
        atmosphere=atmosphere if atmosphere is not None else default_atmosphere(config),
        origin=GeoOrigin(*config.origin),
        altitude=config.altitude,
        seed=config.seed,
        t0=t0,
    )
