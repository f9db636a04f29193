"""On-board runtime: the Sensor API, message buses, transmitter, flight log and GPS time.

A lab engineer writes a sensor like a ROS 2 publisher (:class:`Sensor`); the node
(:class:`UavNode`) discovers its publishers, compiles layouts, assigns codes, runs the link
handshake, converts sample times to GPS time, sends through the radio and logs every message
to MCAP. :class:`~uavmesh.uav.dds.DdsBus` (Cyclone DDS) loads lazily. The simulation is not
part of the runtime: a simulated node is given a :class:`Simulator` (:mod:`uavmesh.sim`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uavmesh._exports import lazy_exports
from uavmesh.uav.errors import (
    BusError,
    CodeTableError,
    FlightLogError,
    NewSensorError,
    NoGpsFixError,
    PublishError,
    SensorLoadError,
    TopicNameError,
    TransmitterError,
    UavConfigError,
    UavError,
)

if TYPE_CHECKING:
    from uavmesh.uav.bus import Bus, BusMessage, InProcessBus, PublisherInfo, Subscription
    from uavmesh.uav.config import (
        NodeConfig,
        SensorConfig,
        SimConfig,
        StrictSensorConfig,
        load_config,
        parse_config,
    )
    from uavmesh.uav.executor import Timer
    from uavmesh.uav.flightlog import FlightLog
    from uavmesh.uav.gpstime import GpsTime, gps_to_unix, unix_to_gps
    from uavmesh.uav.messages import new_message, stamped
    from uavmesh.uav.node import UavNode, step_nodes
    from uavmesh.uav.registry import resolve_sensors
    from uavmesh.uav.sensor import Publisher, Sensor, SensorContext
    from uavmesh.uav.simulation import NodeSimulation, Simulator

_WHERE = {
    "Bus": "bus",
    "BusMessage": "bus",
    "InProcessBus": "bus",
    "PublisherInfo": "bus",
    "Subscription": "bus",
    "NodeConfig": "config",
    "SensorConfig": "config",
    "SimConfig": "config",
    "StrictSensorConfig": "config",
    "load_config": "config",
    "parse_config": "config",
    "Timer": "executor",
    "FlightLog": "flightlog",
    "GpsTime": "gpstime",
    "gps_to_unix": "gpstime",
    "unix_to_gps": "gpstime",
    "new_message": "messages",
    "stamped": "messages",
    "UavNode": "node",
    "step_nodes": "node",
    "resolve_sensors": "registry",
    "Publisher": "sensor",
    "Sensor": "sensor",
    "SensorContext": "sensor",
    "NodeSimulation": "simulation",
    "Simulator": "simulation",
}

__all__ = [
    "Bus",
    "BusError",
    "BusMessage",
    "CodeTableError",
    "FlightLog",
    "FlightLogError",
    "GpsTime",
    "InProcessBus",
    "NewSensorError",
    "NoGpsFixError",
    "NodeConfig",
    "NodeSimulation",
    "PublishError",
    "Publisher",
    "PublisherInfo",
    "Sensor",
    "SensorConfig",
    "SensorContext",
    "SensorLoadError",
    "SimConfig",
    "Simulator",
    "StrictSensorConfig",
    "Subscription",
    "Timer",
    "TopicNameError",
    "TransmitterError",
    "UavConfigError",
    "UavError",
    "UavNode",
    "gps_to_unix",
    "load_config",
    "new_message",
    "parse_config",
    "resolve_sensors",
    "stamped",
    "step_nodes",
    "unix_to_gps",
]

__getattr__, __dir__ = lazy_exports(globals(), _WHERE)
