"""The on-board node: sensors, bus, GPS time, flight log and transmitter of one aircraft.

::

    config = load_config("plane.toml")
    node = UavNode(config, transport=open_radio(config))   # uavmesh.radio.open_transport
    node.start()          # sensors on the executor thread, transmitter on its own
    ...
    node.stop()

A mission runs N nodes in one process on a shared clock: give each node the same
:class:`~uavmesh.clock.ScaledClock` (threads, N times faster than real time) — or the
same :class:`~uavmesh.clock.ManualClock` with ``start(threaded=False)`` and advance them
all with :func:`step_nodes` (deterministic lock-step) — and the same ``atmosphere``. A node
with ``[sim]`` or ``sim.*`` sensors needs ``simulator=uavmesh.sim.SIMULATOR`` (``uav`` imports
no simulation itself); then uplinked ``RollPlan`` messages reach ``node.sim.flight`` through
the bus, ``node.sim.flight.apply_plan`` feeds one directly, and ``node.sim.flight.state`` /
``.cell`` read where the aircraft is.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rosbags.typesys.store import Typestore

from uavmesh.clock import Clock, ManualClock, ScaledClock, SystemClock
from uavmesh.msgs import load_typestore
from uavmesh.radio import Address, Transport, open_transport
from uavmesh.uav.bus import Bus, BusMessage, InProcessBus
from uavmesh.uav.codes import TABLE_NAME, CodeTable
from uavmesh.uav.config import NodeConfig, SensorConfig
from uavmesh.uav.errors import TransmitterError, UavConfigError
from uavmesh.uav.executor import Executor
from uavmesh.uav.flightlog import FlightLog
from uavmesh.uav.gpstime import GpsTime
from uavmesh.uav.messages import TIME_REFERENCE_TYPE, time_seconds
from uavmesh.uav.registry import SIM_PREFIX, SensorSpec, resolve_sensors
from uavmesh.uav.sensor import Sensor, SensorContext, SensorRunner
from uavmesh.uav.simulation import Simulator
from uavmesh.uav.transmitter import Transmitter

log = logging.getLogger(__name__)


def default_clock(config: NodeConfig) -> Clock:
    """:class:`ScaledClock` when ``[sim] clock_rate`` is not 1, else the system clock."""
    if config.sim is not None and config.sim.clock_rate != 1.0:
        return ScaledClock(config.sim.clock_rate)
    return SystemClock()


def open_radio(config: NodeConfig) -> Transport | None:
    """The XBee module of ``[radio]`` (a serial device or an emulator pty); None without radio."""
    if config.radio is None:
        return None
    try:
        return open_transport(config.radio.url)
    except Exception as exc:
        raise TransmitterError(f"cannot open the radio on {config.radio.port}: {exc}") from exc


def load_signer_for(config: NodeConfig) -> Any:
    """The link :class:`~uavmesh.link.signing.Signer` of ``[radio] signing_key_*`` (or None)."""
    from uavmesh.link.signing import load_signer

    radio = config.radio
    if radio is None:
        return None
    return load_signer(radio.signing_key_file or None, radio.signing_key_env or None)


class UavNode:
    """One aircraft's runtime. Pass ``transport=None`` for a node that only logs, and a
    ``simulator`` for a simulated one (``[sim]`` or ``sim.*`` sensors)."""

    def __init__(
        self,
        config: NodeConfig,
        *,
        transport: Transport | None = None,
        clock: Clock | None = None,
        typestore: Typestore | None = None,
        bus: Bus | None = None,
        atmosphere: Any = None,
        sensors: Sequence[SensorSpec] | None = None,
        signer: Any = None,
        own_transport: bool = False,
        simulator: Simulator | None = None,
    ) -> None:
        self.config = config
        self.hostname = config.hostname
        self.typestore = typestore if typestore is not None else load_typestore(config.msg_paths)
        self.clock = clock if clock is not None else default_clock(config)
        self.bus: Bus = bus if bus is not None else self._make_bus()
        self.executor = Executor(self.clock, self.hostname)
        self.gps = GpsTime(window=config.gps.window)
        self.flight_dir = Path(config.log.dir) / self.hostname
        self.flight_log = self._make_flight_log() if config.log.enabled else None
        self.codes = CodeTable(self.flight_dir / TABLE_NAME)
        self.transport = transport
        self._own_transport = own_transport
        self.sim = self._make_sim(simulator, atmosphere, sensors)
        self.transmitter = self._make_transmitter(transport, signer)
        self.runners: list[SensorRunner] = []
        self._started = False
        self._threaded = False
        kinds = simulator.sensor_kinds if simulator is not None else {}
        specs = sensors if sensors is not None else resolve_sensors(config, kinds)
        for spec in specs:
            self._add_runner(spec)

    # -- construction ------------------------------------------------------------------------

    def _make_bus(self) -> Bus:
        if self.config.bus.kind == "dds":
            from uavmesh.uav.dds import DdsBus

            bus = self.config.bus
            return DdsBus(self.typestore, domain_id=bus.domain_id, clock=self.clock,
                          interface=bus.interface)
        return InProcessBus(self.typestore)

    def _make_flight_log(self) -> FlightLog:
        cfg = self.config.log
        return FlightLog(
            self.flight_dir,
            self.typestore,
            hostname=self.hostname,
            clock=self.clock,
            rotate_bytes=int(cfg.rotate_mb * 1024 * 1024),
            queue_size=cfg.queue,
        )

    def _make_sim(
        self, simulator: Simulator | None, atmosphere: Any, sensors: Sequence[SensorSpec] | None
    ) -> Any:
        wants_sim = (
            self.config.sim is not None
            or any(s.kind.startswith(SIM_PREFIX) for s in self.config.sensor)
            or any(spec.is_sim for spec in sensors or ())
        )
        if not wants_sim:
            return None
        if simulator is None:
            raise UavConfigError(
                "sim", "a simulated node needs a simulator: pass simulator=uavmesh.sim.SIMULATOR"
            )
        return simulator.build(self, atmosphere)

    def _make_transmitter(self, transport: Transport | None, signer: Any) -> Transmitter | None:
        if transport is None:
            return None
        radio = self.config.radio
        if radio is None:
            raise TransmitterError(f"{self.hostname}: a transport was given but no [radio] section")
        if signer is None:
            signer = load_signer_for(self.config)
        cfg = self.config
        return Transmitter(
            hostname=self.hostname,
            bus=self.bus,
            transport=transport,
            ground=int(Address(radio.ground)),
            gps=self.gps,
            codes=self.codes,
            config=cfg.transmit,
            topics=cfg.topic,
            require_fix=cfg.gps.require_fix,
            signer=signer,
            max_payload=radio.max_payload,
            clock=self.clock,
        )

    def _context(self, name: str, config: SensorConfig) -> SensorContext:
        return SensorContext(
            name=name,
            hostname=self.hostname,
            bus=self.bus,
            clock=self.clock,
            executor=self.executor,
            config=config,
            logger=logging.getLogger(f"uavmesh.sensor.{self.hostname}.{name}"),
            sim=self.sim,
        )

    def _add_runner(self, spec: SensorSpec) -> SensorRunner:
        runner = SensorRunner(spec.cls, self._context(spec.name, spec.config))
        self.runners.append(runner)
        if self._started:
            runner.start()
        return runner

    def add_sensor(self, cls: type[Sensor], name: str | None = None, **config: Any) -> SensorRunner:
        """Add a sensor in code (``config``: its ``[[sensor]]`` keys); started if the node runs."""
        kind = config.pop("kind", f"{cls.__module__}:{cls.__qualname__}")
        section = cls.Config.model_validate(
            {"kind": kind, **config, **({"name": name} if name else {})}
        )
        return self._add_runner(SensorSpec(name or cls.__name__.lower(), cls, section))

    # -- lifecycle ---------------------------------------------------------------------------

    def _on_time_reference(self, message: BusMessage) -> None:
        msg = message.msg
        self.gps.add_reference(time_seconds(msg.header.stamp), time_seconds(msg.time_ref))

    def start(self, threaded: bool = True) -> None:
        """Start the bus, flight log, transmitter and sensors; timers run on their own thread
        when ``threaded``, else only through :meth:`spin_until` / :func:`step_nodes`."""
        if self._started:
            return
        self._started = True
        self._threaded = threaded
        self.bus.start()
        self.bus.subscribe(None, self._on_time_reference, TIME_REFERENCE_TYPE)
        if self.flight_log is not None:
            self.flight_log.start()
            self.flight_log.attach(self.bus)
        if self.transmitter is not None:
            self.transmitter.start()
        for runner in self.runners:
            runner.start()
        if threaded:
            self.executor.start()
        log.info("%s: node started with %d sensors", self.hostname, len(self.runners))

    def spin_until(self, until: float) -> None:
        """Fire this node's timers up to ``until`` (a ManualClock moves to each due time)."""
        step_nodes(self.clock, [self], until)

    def stop(self) -> None:
        """Stop sensors, transmitter and log (the flight log file is finished)."""
        if not self._started:
            return
        self._started = False
        for runner in self.runners:
            runner.stop()
        self.executor.stop()
        if self.transmitter is not None:
            self.transmitter.stop()
        if self.flight_log is not None:
            self.flight_log.close()
        self.bus.close()
        if self._own_transport and self.transport is not None:
            self.transport.close()
        log.info("%s: node stopped", self.hostname)

    def __enter__(self) -> UavNode:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- inspection --------------------------------------------------------------------------

    def runner(self, name: str) -> SensorRunner:
        return next(r for r in self.runners if r.name == name)

    def stats(self) -> dict[str, Any]:
        """Counters of every part, JSON-friendly."""
        out: dict[str, Any] = {
            "hostname": self.hostname,
            "sensors": {
                r.name: {"running": r.running, "failures": r.failures, "restarts": r.restarts}
                for r in self.runners
            },
            "gps": {
                "accepted": self.gps.accepted,
                "rejected": self.gps.rejected,
                "has_fix": self.gps.has_fix,
            },
        }
        if self.flight_log is not None:
            out["flight_log"] = self.flight_log.stats()
        if self.transmitter is not None:
            tx = self.transmitter.stats()
            out["transmitter"] = {
                "frames_sent": tx.frames_sent,
                "data_sent": tx.data_sent,
                "dropped": tx.dropped,
                "send_failures": tx.send_failures,
                "radio_unavailable": tx.radio_unavailable,
                "hostname_sends": tx.hostname_sends,
                "spec_sends": tx.spec_sends,
                "downlink_samples": tx.downlink_samples,
                "channels": {
                    t: {
                        "code": c.code,
                        "acked": c.acked,
                        "sent": c.sent,
                        "dropped": c.queue.dropped,
                        "rate_limited": c.queue.rate_limited,
                        "queued": c.queue.depth,
                    }
                    for t, c in tx.channels.items()
                },
                "local_topics": tx.local_topics,
            }
        if self.sim is not None:
            out["sim"] = self.sim.stats()
        return out


def step_nodes(clock: Clock, nodes: Sequence[UavNode], until: float) -> int:
    """Run ``nodes`` (started with ``threaded=False``) in lock-step up to ``until``.

    With a :class:`ManualClock` the clock is moved to each timer's due time in turn, so every
    timer of every node fires at exactly its time, in time order; other clocks are only read.
    Returns the number of callbacks fired.
    """
    if not isinstance(clock, ManualClock):
        return sum(node.executor.run_due(min(until, clock.now())) for node in nodes)
    fired = 0
    while True:
        dues = [d for n in nodes if (d := n.executor.next_due()) is not None]
        due = min(dues, default=None)
        if due is None or due > until:
            break
        if due > clock.now():
            clock.set(due)
        for node in nodes:
            fired += node.executor.run_due(due)
    if until > clock.now():
        clock.set(until)
    return fired
