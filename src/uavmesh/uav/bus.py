"""The on-board message bus: publishers, subscriptions and discovery of publishers.

A :class:`Bus` carries :class:`BusMessage` envelopes (a rosbags message plus its topic, type,
publish time and CDR bytes). :class:`InProcessBus` delivers synchronously in the publisher's
thread; :class:`uavmesh.uav.dds.DdsBus` also exchanges messages with other processes over
Eclipse Cyclone DDS using ROS 2 names. Subscriber callbacks must be quick (the transmitter and
the flight log only enqueue).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from rosbags.typesys.store import Typestore

from uavmesh.uav.errors import BusError

log = logging.getLogger(__name__)

ORIGIN_LOCAL = "local"
ORIGIN_DDS = "dds"
ORIGIN_DOWNLINK = "downlink"


@dataclass(frozen=True)
class PublisherInfo:
    """A publisher somewhere on the bus. ``local``: never transmitted over the radio."""

    topic: str
    type_name: str
    local: bool = False
    origin: str = ORIGIN_LOCAL


@dataclass(eq=False)
class BusMessage:
    """One message on the bus.

    ``stamp`` is the system time at which it was published; ``cdr`` its ROS 2 CDR encoding;
    ``origin`` where it came from (``local``, ``dds`` or ``downlink``).
    """

    topic: str
    type_name: str
    msg: Any
    stamp: float
    cdr: bytes
    local: bool = False
    origin: str = ORIGIN_LOCAL
    sequence: int = 0


MessageCallback = Callable[[BusMessage], None]
PublisherCallback = Callable[[PublisherInfo], None]


@dataclass(eq=False)
class Subscription:
    """A callback for the messages of one topic (or of every topic when ``topic`` is None)."""

    topic: str | None
    callback: MessageCallback
    type_name: str | None = None
    _bus: Bus | None = field(default=None, repr=False)

    def matches(self, message: BusMessage) -> bool:
        if self.topic is not None and message.topic != self.topic:
            return False
        return self.type_name is None or message.type_name == self.type_name

    def close(self) -> None:
        """Stop delivery to this subscription."""
        if self._bus is not None:
            self._bus.unsubscribe(self)
            self._bus = None


@runtime_checkable
class Bus(Protocol):
    """What sensors, the transmitter and the flight log need from a message bus."""

    typestore: Typestore

    def advertise(self, info: PublisherInfo) -> None:
        """Declare a publisher; every ``on_publisher`` callback learns about it."""
        ...

    def publish(self, message: BusMessage) -> None:
        """Deliver ``message`` to every matching subscription."""
        ...

    def subscribe(
        self, topic: str | None, callback: MessageCallback, type_name: str | None = None
    ) -> Subscription:
        """Call ``callback`` for each message on ``topic`` (every topic when None)."""
        ...

    def unsubscribe(self, subscription: Subscription) -> None: ...

    def on_publisher(self, callback: PublisherCallback) -> None:
        """Call ``callback`` for every publisher, those already known and each new one."""
        ...

    def publishers(self) -> list[PublisherInfo]: ...

    def start(self) -> None: ...

    def close(self) -> None: ...


class InProcessBus:
    """A bus inside one process. Thread-safe; delivery runs in the publisher's thread."""

    def __init__(self, typestore: Typestore) -> None:
        self.typestore = typestore
        self._lock = threading.RLock()
        self._subscriptions: list[Subscription] = []
        self._publishers: dict[str, PublisherInfo] = {}
        self._publisher_callbacks: list[PublisherCallback] = []
        self.delivered = 0
        self.callback_errors = 0

    def start(self) -> None:
        """Nothing to start in-process."""

    def advertise(self, info: PublisherInfo) -> None:
        with self._lock:
            known = self._publishers.get(info.topic)
            if known is not None:
                if known.type_name != info.type_name:
                    raise BusError(
                        f"topic {info.topic!r} already carries {known.type_name},"
                        f" cannot also carry {info.type_name}"
                    )
                return  # the first advertisement of a topic fixes whether it is local
            self._publishers[info.topic] = info
            callbacks = list(self._publisher_callbacks)
        for callback in callbacks:
            self._call_publisher_callback(callback, info)

    def _call_publisher_callback(self, callback: PublisherCallback, info: PublisherInfo) -> None:
        try:
            callback(info)
        except Exception:
            log.exception("publisher callback %r failed for %s", callback, info.topic)

    def publishers(self) -> list[PublisherInfo]:
        with self._lock:
            return list(self._publishers.values())

    def publisher(self, topic: str) -> PublisherInfo | None:
        with self._lock:
            return self._publishers.get(topic)

    def on_publisher(self, callback: PublisherCallback) -> None:
        with self._lock:
            self._publisher_callbacks.append(callback)
            known = list(self._publishers.values())
        for info in known:
            self._call_publisher_callback(callback, info)

    def subscribe(
        self, topic: str | None, callback: MessageCallback, type_name: str | None = None
    ) -> Subscription:
        subscription = Subscription(topic, callback, type_name, self)
        with self._lock:
            self._subscriptions.append(subscription)
        return subscription

    def unsubscribe(self, subscription: Subscription) -> None:
        with self._lock:
            if subscription in self._subscriptions:
                self._subscriptions.remove(subscription)

    def publish(self, message: BusMessage) -> None:
        self.deliver(message)

    def deliver(self, message: BusMessage) -> None:
        """Hand ``message`` to every matching in-process subscription."""
        with self._lock:
            targets = [s for s in self._subscriptions if s.matches(message)]
        for subscription in targets:
            try:
                subscription.callback(message)
            except Exception:
                self.callback_errors += 1
                log.exception("subscriber of %s failed", message.topic)
        self.delivered += 1

    def close(self) -> None:
        with self._lock:
            self._subscriptions.clear()
            self._publisher_callbacks.clear()
