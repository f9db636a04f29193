"""The Sensor API: what a lab engineer writes to put a new sensor on the aircraft.

A sensor is as short as a ROS 2 publisher::

    class PthProbe(Sensor):
        def start(self) -> None:
            self.pub = self.create_publisher("environ_msgs/msg/Pth", "pth")
            self.create_timer(1.0 / self.config.rate_hz, self.tick)

        def tick(self) -> None:
            self.pub.publish(self.pub.new(serial=7, pressure=1013.2, temperature=21.5))

The node discovers every publisher: the transmitter compiles its layout, assigns a code, runs
the handshake, converts the sample time to GPS time and sends it; the flight log records every
message. A sensor whose callback raises is logged and restarted with back-off (a fresh
instance); it never takes the node down.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

from rosbags.typesys.store import Typestore

from uavmesh.clock import Clock
from uavmesh.msgs import resolve_type
from uavmesh.uav.bus import Bus, BusMessage, PublisherInfo, Subscription
from uavmesh.uav.config import SensorConfig
from uavmesh.uav.errors import PublishError
from uavmesh.uav.executor import Executor, Timer
from uavmesh.uav.messages import stamped
from uavmesh.uav.names import check_topic

log = logging.getLogger(__name__)


@dataclass
class SensorContext:
    """What the node gives each sensor. ``sim`` is the simulation for ``sim.*`` sensors."""

    name: str
    hostname: str
    bus: Bus
    clock: Clock
    executor: Executor
    config: SensorConfig
    logger: logging.Logger
    sim: Any = None

    @property
    def typestore(self) -> Typestore:
        return self.bus.typestore


class Publisher:
    """Publishes one message type on one topic. Create it with ``Sensor.create_publisher``."""

    def __init__(
        self, bus: Bus, clock: Clock, type_name: str, topic: str, *, local: bool = False
    ) -> None:
        self.bus = bus
        self.clock = clock
        self.type_name = resolve_type(bus.typestore, type_name)
        self.topic = check_topic(topic)
        self.local = local
        self.published = 0
        self._cls = bus.typestore.types[self.type_name]
        self._lock = threading.Lock()
        bus.advertise(PublisherInfo(self.topic, self.type_name, local))

    def new(self, **fields: Any) -> Any:
        """A message of this publisher's type: ``fields`` set, the rest default, stamped now."""
        return stamped(self.bus.typestore, self.type_name, self.clock.now(), **fields)

    def publish(self, msg: Any) -> None:
        """Publish ``msg`` (an instance of this publisher's rosbags type)."""
        if not isinstance(msg, self._cls):
            got = getattr(msg, "__msgtype__", type(msg).__name__)
            raise PublishError(f"{self.topic}: expected a {self.type_name}, got {got}")
        try:
            cdr = bytes(self.bus.typestore.serialize_cdr(msg, self.type_name))
        except Exception as exc:  # rosbags raises several types for bad field values
            raise PublishError(f"{self.topic}: cannot serialize {self.type_name}: {exc}") from exc
        with self._lock:
            self.published += 1
            sequence = self.published
        message = BusMessage(
            self.topic, self.type_name, msg, self.clock.now(), cdr, self.local, sequence=sequence
        )
        self.bus.publish(message)

    def __repr__(self) -> str:
        kind = "local publisher" if self.local else "publisher"
        return f"<{kind} {self.topic} {self.type_name}>"


class Sensor:
    """Base class of every sensor; override :meth:`start` (and :meth:`stop` if needed).

    ``Config`` is the pydantic model of the sensor's ``[[sensor]]`` section (subclass
    :class:`~uavmesh.uav.config.SensorConfig`; it is validated when the config is loaded).
    """

    Config: ClassVar[type[SensorConfig]] = SensorConfig

    def __init__(self, context: SensorContext) -> None:
        self.context = context
        self.name = context.name
        self.config: Any = context.config
        self.logger = context.logger
        self._timers: list[Timer] = []
        self._subscriptions: list[Subscription] = []
        self._on_error: Callable[[BaseException], None] | None = None

    # -- what sensors call -------------------------------------------------------------------

    def create_publisher(self, type_name: str, topic: str) -> Publisher:
        """A publisher whose messages are transmitted (when they fit) and logged."""
        return Publisher(self.context.bus, self.context.clock, type_name, topic)

    def create_local_publisher(self, type_name: str, topic: str) -> Publisher:
        """A publisher whose messages are logged but never transmitted."""
        return Publisher(self.context.bus, self.context.clock, type_name, topic, local=True)

    def create_timer(
        self, period_s: float, callback: Callable[[], None], *, first: float | None = None
    ) -> Timer:
        """Call ``callback`` every ``period_s`` seconds of the node's clock.

        The first call is one period from now, or at clock time ``first`` when given.
        """
        timer = self.context.executor.create_timer(
            period_s, callback, first=first, on_error=self._failed
        )
        self._timers.append(timer)
        return timer

    def create_subscription(
        self, type_name: str, topic: str, callback: Callable[[Any], None]
    ) -> Subscription:
        """Call ``callback(msg)`` for each message on ``topic`` (e.g. an uplinked plan)."""
        full = resolve_type(self.context.typestore, type_name)

        def deliver(message: BusMessage) -> None:
            try:
                callback(message.msg)
            except Exception as exc:
                self._failed(exc)

        subscription = self.context.bus.subscribe(check_topic(topic), deliver, full)
        self._subscriptions.append(subscription)
        return subscription

    def now(self) -> float:
        """The node's system time, seconds since the Unix epoch."""
        return self.context.clock.now()

    @property
    def clock(self) -> Clock:
        return self.context.clock

    @property
    def typestore(self) -> Typestore:
        return self.context.typestore

    # -- lifecycle hooks -----------------------------------------------------------------------

    def start(self) -> None:
        """Create publishers and timers here."""

    def stop(self) -> None:
        """Release devices here; timers and subscriptions are cancelled for you."""

    # -- used by the runner ------------------------------------------------------------------------

    def _failed(self, exc: BaseException) -> None:
        if self._on_error is not None:
            self._on_error(exc)
        else:
            self.logger.error("sensor %s failed: %s", self.name, exc, exc_info=exc)

    def _release(self) -> None:
        for timer in self._timers:
            timer.cancel()
        for subscription in self._subscriptions:
            subscription.close()
        self._timers.clear()
        self._subscriptions.clear()


SensorFactory = Callable[[SensorContext], Sensor]


class SensorRunner:
    """Runs one sensor: starts it, and restarts a fresh instance with back-off when it fails."""

    def __init__(
        self,
        factory: SensorFactory,
        context: SensorContext,
        *,
        backoff_initial: float = 1.0,
        backoff_max: float = 60.0,
        stable_after: float = 60.0,
    ) -> None:
        self.factory = factory
        self.context = context
        self.backoff_initial = backoff_initial
        self.backoff_max = backoff_max
        self.stable_after = stable_after
        self.sensor: Sensor | None = None
        self.failures = 0
        self.restarts = 0
        self.last_error: BaseException | None = None
        self._backoff = backoff_initial
        self._started_at = 0.0
        self._generation = 0
        self._restart_timer: Timer | None = None
        self._stopped = True
        self._lock = threading.RLock()

    @property
    def name(self) -> str:
        return self.context.name

    @property
    def running(self) -> bool:
        return self.sensor is not None

    def start(self) -> None:
        """Create and start the sensor (a failure schedules a restart)."""
        with self._lock:
            self._stopped = False
            self._generation += 1
            self._launch(self._generation)

    def _launch(self, generation: int) -> None:
        with self._lock:
            if self._stopped or generation != self._generation:
                return
            self._restart_timer = None
            try:
                sensor = self.factory(self.context)
                sensor._on_error = lambda exc, g=generation: self._fail(exc, g)
                self.sensor = sensor
                self._started_at = self.context.clock.now()
                sensor.start()
            except Exception as exc:
                self._fail(exc, generation)
                return
        log.debug("sensor %s started", self.name)

    def _fail(self, exc: BaseException, generation: int) -> None:
        with self._lock:
            if generation != self._generation or self._stopped:
                return  # a stale callback of an instance already replaced
            self.failures += 1
            self.last_error = exc
            now = self.context.clock.now()
            if now - self._started_at >= self.stable_after:
                self._backoff = self.backoff_initial
            delay = self._backoff
            self._backoff = min(self._backoff * 2.0, self.backoff_max)
            self.context.logger.error(
                "sensor %s failed (%s: %s); restarting in %.1f s",
                self.name,
                type(exc).__name__,
                exc,
                delay,
                exc_info=exc,
            )
            self._shutdown_instance()
            self._generation += 1
            next_generation = self._generation
            self.restarts += 1
            self._restart_timer = self.context.executor.call_later(
                delay, lambda: self._launch(next_generation)
            )

    def _shutdown_instance(self) -> None:
        sensor, self.sensor = self.sensor, None
        if sensor is None:
            return
        sensor._release()
        try:
            sensor.stop()
        except Exception:
            self.context.logger.exception("sensor %s: stop() failed", self.name)

    def stop(self) -> None:
        """Stop the sensor for good (no more restarts)."""
        with self._lock:
            self._stopped = True
            self._generation += 1
            if self._restart_timer is not None:
                self._restart_timer.cancel()
                self._restart_timer = None
            self._shutdown_instance()
