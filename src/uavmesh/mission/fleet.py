"""The emulated fleet: a DigiMesh mesh of virtual XBee modules and one UAV node per aircraft.

The mesh has the ground station's module, an optional relay half-way between it and the map,
and one module per aircraft, each on a pseudo-terminal driven by the real digi-xbee driver
(:class:`~uavmesh.radio.XBeeTransport`). Each aircraft runs the ``uavmesh uav`` runtime
(:class:`~uavmesh.uav.UavNode`) in this process on the mission's shared
:class:`~uavmesh.clock.ScaledClock`, with simulated GPS, wind, PTH and gas sensors reading the
mission's atmosphere (stamped at their position's time);
its flight flies the plans that arrive over the mesh and, without one, the geofenced loiter
of :mod:`uavmesh.sim.failsafe`. :meth:`EmulatedFleet.follow` moves
each module to its aircraft (cells x 10 m, at flight altitude).

The configuration of every node is also written as TOML (``<out>/config/<uav>.toml``): with
``radio.port`` pointed at a real module, ``uavmesh uav --config`` runs the same node.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uavmesh.mission.config import MissionConfig
from uavmesh.mission.errors import MissionError
from uavmesh.mission.tomlout import dumps
from uavmesh.mission.world import MissionWorld
from uavmesh.msgs import ROLL_PLAN_TYPE
from uavmesh.sim import SIMULATOR, FlightState, Plan
from uavmesh.sim.failsafe import SafeLoiter
from uavmesh.sim.guard import GuardCounts, PlanGuard
from uavmesh.uav.bus import BusMessage
from uavmesh.world.sensors import CELL_M

__all__ = [
    "BAUD",
    "EmulatedFleet",
    "FlightRecord",
    "OnboardPlans",
    "ReceivedPlan",
    "node_document",
    "write_node_configs",
]

log = logging.getLogger(__name__)

BAUD = 115200
GROUND = "ground"
RELAY = "relay"
GROUND_HEIGHT_M = 2.0
RELAY_HEIGHT_M = 30.0
SPEC_RETRY_S = 1.0
SPEC_RETRY_MAX_S = 30.0
"""The transmitter's spec re-send back-off runs on wall time: scaled by the mission speed so
a lost spec costs the same simulated time at any speed."""


@dataclass(frozen=True)
class ReceivedPlan:
    """A plan as it arrived on board: system (simulated) time of arrival and the plan."""

    arrived: float
    plan: Plan


@dataclass(frozen=True)
class FlightRecord:
    """What one aircraft flew (for the report): its states (system time), the plans it
    received, its GPS time of a system time, its plan guard's counts, when it left the map."""

    trajectory: list[FlightState]
    received: list[ReceivedPlan]
    gps_of: Callable[[float], float]
    guard: GuardCounts
    left_map_at: float | None

    def late(self) -> int:
        """Plans that arrived after their start time."""
        return sum(1 for p in self.received if self.gps_of(p.arrived) > p.plan.start)


class OnboardPlans:
    """Records the plans one aircraft received (instrumentation of the emulated fleet)."""

    def __init__(self, gps_of: Callable[[float], float]) -> None:
        self._gps_of = gps_of
        self._lock = threading.Lock()
        self._seen: set[Plan] = set()
        self.plans: list[ReceivedPlan] = []

    def on_message(self, message: BusMessage) -> None:
        plan = Plan.from_msg(message.msg)
        with self._lock:
            if plan not in self._seen:  # plans are sent more than once
                self._seen.add(plan)
                self.plans.append(ReceivedPlan(message.stamp, plan))

    def received(self) -> list[ReceivedPlan]:
        """Each plan as it first arrived."""
        with self._lock:
            return list(self.plans)

    def late(self) -> int:
        """Plans that arrived after their start time."""
        return sum(1 for p in self.received() if self._gps_of(p.arrived) > p.plan.start)

    def last_round(self) -> int | None:
        got = self.received()
        return got[-1].plan.round_id if got else None


def ground_position(config: MissionConfig, world: MissionWorld) -> tuple[float, float, float]:
    """Metres: south of the centre of the map's southern edge."""
    return (world.shape[0] - 1) * CELL_M / 2.0, -config.ground_distance_m, GROUND_HEIGHT_M


def relay_position(config: MissionConfig, world: MissionWorld) -> tuple[float, float, float]:
    """Metres: half-way between the ground station and the map centre."""
    gx, gy, _ = ground_position(config, world)
    cy = (world.shape[1] - 1) * CELL_M / 2.0
    return gx, (gy + cy) / 2.0, RELAY_HEIGHT_M


def sensor_sections(config: MissionConfig) -> list[dict[str, Any]]:
    """The simulated sensors (GPS, wind and gas stamped at their position's time)."""
    return [
        {"kind": "sim.gps", "name": "gps", "rate_hz": config.gps_hz},
        {"kind": "sim.wind", "name": "wind", "rate_hz": config.wind_hz,
         "noise": config.wind_noise},
        {"kind": "sim.gas", "name": "gas", "rate_hz": config.gas_hz},
        {"kind": "sim.pth", "rate_hz": config.pth_hz},
    ]


def node_document(config: MissionConfig, world: MissionWorld, index: int, port: str,
                  ground_address: int) -> dict[str, Any]:
    """The node configuration (as parsed TOML) of aircraft ``index``."""
    x, y, psi = world.starts[index]
    return {
        "hostname": config.hostnames[index],
        "radio": {"port": port, "baud": BAUD, "ground": f"{ground_address:016X}"},
        "log": {"dir": str(config.flights_dir)},
        "gps": {"require_fix": True},
        "transmit": {"spec_retry_s": SPEC_RETRY_S / config.speed,
                     "spec_retry_max_s": SPEC_RETRY_MAX_S / config.speed},
        "sim": {
            "seed": config.seed * 1000 + index + 1,
            "start": [x, y, psi],
            "origin": list(config.origin),
            "altitude": config.altitude_m,
            "clock_rate": config.speed,
            "loiter_roll_deg": config.loiter_roll_deg,
            "map_size": list(world.shape),
            "guard_preset": config.preset,
            "stale_plan_s": config.round_s,
        },
        "sensor": sensor_sections(config),
    }


CONFIG_HEADER = ("uavmesh uav --config {name}: aircraft {hostname} of this mission (ports: the"
                 " mission's emulated XBees).\nOn hardware set radio.port, radio.baud,"
                 " radio.ground (the ground XBee's SH+SL) and\nsim.clock_rate = 1.0; see"
                 " docs/mission.md.")


def write_node_configs(config: MissionConfig, world: MissionWorld, ports: dict[str, str],
                       ground_address: int, directory: Path) -> list[Path]:
    """Each node's configuration as TOML in ``directory`` (``ports``: hostname -> port)."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, hostname in enumerate(config.hostnames):
        doc = node_document(config, world, i, ports[hostname], ground_address)
        path = directory / f"{hostname}.toml"
        path.write_text(dumps(doc, CONFIG_HEADER.format(name=path.name, hostname=hostname)))
        paths.append(path)
    return paths


class EmulatedFleet:
    """Mesh emulator, radios and UAV nodes of a mission (see the module docstring)."""

    def __init__(self, config: MissionConfig, world: MissionWorld, typestore: Any,
                 link_dir: Path) -> None:
        from uavmesh.radio.emulator import EmulatorConfig, LinkModel, MeshEmulator

        self.config = config
        self.world = world
        self.typestore = typestore
        link = dataclasses.replace(LinkModel(), max_range_m=config.max_range_m)
        self.mesh = MeshEmulator(
            EmulatorConfig(link=link, seed=config.seed, time_scale=config.speed),
            link_dir=link_dir,
        )
        self.ground = self.mesh.add_node(GROUND, ground_position(config, world))
        if config.relay:
            self.mesh.add_node(RELAY, relay_position(config, world))
        self.radios = {h: self.mesh.add_node(h, self._metres(world.starts[i][:2]))
                       for i, h in enumerate(config.hostnames)}
        self.loiter = SafeLoiter.for_preset(world.preset, config.loiter_roll_deg)
        self.transports: dict[str, Any] = {}
        self.nodes: dict[str, Any] = {}
        self.onboard: dict[str, OnboardPlans] = {}
        self._stopped = False
        self.mesh.start()

    def _metres(self, cell: tuple[float, ...]) -> tuple[float, float, float]:
        return cell[0] * CELL_M, cell[1] * CELL_M, self.config.altitude_m

    @property
    def ground_port(self) -> str:
        return self.ground.port

    # -- set-up ----------------------------------------------------------------------------------

    def open_radios(self) -> None:
        """Open every aircraft's XBee module (digi-xbee), before the mission clock starts."""
        from uavmesh.radio import open_transport

        def open_one(hostname: str) -> Any:
            url = f"{self.radios[hostname].url}?baud={BAUD}"
            return open_transport(url, reconnect_max=0.5)

        try:
            with ThreadPoolExecutor(max_workers=len(self.radios)) as pool:
                for hostname, transport in zip(self.radios, pool.map(open_one, self.radios),
                                               strict=True):
                    self.transports[hostname] = transport
        except Exception as exc:
            raise MissionError(f"cannot open an emulated radio: {exc}") from exc

    def build_nodes(self, clock: Any) -> None:
        """Create the UAV nodes on ``clock`` (their flights start now)."""
        from uavmesh.uav import UavNode, parse_config

        ground = int(self.ground.address)
        for i, hostname in enumerate(self.config.hostnames):
            doc = node_document(self.config, self.world, i, self.radios[hostname].port, ground)
            node = UavNode(parse_config(doc), transport=self.transports[hostname],
                           typestore=self.typestore, clock=clock, atmosphere=self.world.atmosphere,
                           own_transport=True, simulator=SIMULATOR)
            node.sim.flight.fallback = self.loiter
            node.sim.flight.guard = PlanGuard(self.loiter, stale_after_s=self.config.round_s)
            recorder = OnboardPlans(node.gps.to_gps_or_nominal)
            node.bus.subscribe(None, recorder.on_message, ROLL_PLAN_TYPE)
            self.nodes[hostname] = node
            self.onboard[hostname] = recorder

    def write_configs(self, directory: Path) -> list[Path]:
        """Each node's configuration as TOML, ports as in this mission (emulated)."""
        ports = {h: self.radios[h].port for h in self.config.hostnames}
        return write_node_configs(self.config, self.world, ports, int(self.ground.address),
                                  directory)

    def begin(self, clock: Any) -> float:
        """Build the nodes on ``clock`` (just restarted) and run the mesh on it; the clock's
        time when the mission starts (before the nodes were built)."""
        start = float(clock.now())
        self.build_nodes(clock)
        self.mesh.follow_clock(clock)
        return start

    # -- running ---------------------------------------------------------------------------------

    def start(self) -> None:
        for node in self.nodes.values():
            node.start()

    def states(self) -> dict[str, FlightState]:
        return {h: node.sim.flight.state for h, node in self.nodes.items()}

    def follow(self) -> dict[str, FlightState]:
        """Move every aircraft's radio to where it is now; the states."""
        states = self.states()
        for hostname, state in states.items():
            self.mesh.move(hostname, self._metres((state.x, state.y)))
        return states

    def stop(self) -> None:
        """Stop every node (in parallel: each drains its queues for up to a second)."""
        if not self.nodes or self._stopped:
            return
        self._stopped = True
        with ThreadPoolExecutor(max_workers=len(self.nodes)) as pool:
            list(pool.map(lambda n: n.stop(), self.nodes.values()))

    def close(self) -> None:
        """Stop the nodes if they run, close the radios and the emulator."""
        self.stop()
        for hostname, transport in self.transports.items():
            if hostname not in self.nodes:
                transport.close()
        self.mesh.stop()

    def trajectories(self) -> dict[str, list[FlightState]]:
        return {h: list(node.sim.flight.trajectory) for h, node in self.nodes.items()}

    def failure(self) -> str | None:
        """Why the fleet cannot go on: never, in one process (its errors raise)."""
        return None

    def backlog_ages(self, now: float) -> list[float]:
        """Per aircraft, the oldest sample waiting on board for its radio (simulated s)."""
        return [node.transmitter.backlog_age(now) for node in self.nodes.values()
                if node.transmitter is not None]

    def plan_progress(self, hostname: str) -> tuple[int, int | None]:
        """Plans received on board so far, and the round of the last."""
        onboard = self.onboard.get(hostname)
        if onboard is None:
            return 0, None
        return len(onboard.received()), onboard.last_round()

    def record(self, hostname: str) -> FlightRecord:
        node = self.nodes[hostname]
        guard = node.sim.flight.guard
        return FlightRecord(list(node.sim.flight.trajectory), self.onboard[hostname].received(),
                            node.gps.to_gps_or_nominal,
                            guard.counts if guard is not None else GuardCounts(),
                            node.sim.flight.left_map_at)

