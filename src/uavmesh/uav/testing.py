"""Run one sensor without a radio, on a manual clock: for sensor authors' unit tests.

::

    harness = SensorHarness(PthProbe, rate_hz=2.0)
    harness.advance(3.0)                      # 3 s of simulated time, timers fired in order
    [msg.pressure for msg in harness.messages("pth")]
    harness.transmittable("pth")              # does its layout go on the air?
    harness.stop()
"""

from __future__ import annotations

import logging
from typing import Any

from rosbags.typesys.store import Typestore

from uavmesh.clock import ManualClock
from uavmesh.codec import Layout, compile_layout
from uavmesh.msgs import load_typestore
from uavmesh.uav.bus import BusMessage, InProcessBus
from uavmesh.uav.executor import Executor
from uavmesh.uav.sensor import Sensor, SensorContext, SensorRunner

HARNESS_START = 1_700_000_000.0
"""Where the harness's clock starts by default: a Unix time, so stamps look like real ones."""


class SensorHarness:
    """A sensor on an in-process bus, a :class:`ManualClock` and a stepped executor."""

    def __init__(
        self,
        sensor_cls: type[Sensor],
        *,
        name: str | None = None,
        kind: str | None = None,
        typestore: Typestore | None = None,
        clock: ManualClock | None = None,
        sim: Any = None,
        start: bool = True,
        **config: Any,
    ) -> None:
        self.typestore = typestore if typestore is not None else load_typestore()
        self.clock = clock if clock is not None else ManualClock(HARNESS_START)
        self.bus = InProcessBus(self.typestore)
        self.executor = Executor(self.clock, name or sensor_cls.__name__)
        self.received: list[BusMessage] = []
        self.bus.subscribe(None, self.received.append)
        section = {"kind": kind or f"{sensor_cls.__module__}:{sensor_cls.__qualname__}", **config}
        if name is not None:
            section["name"] = name
        validated = sensor_cls.Config.model_validate(section)
        sensor_name = name or sensor_cls.__name__.lower()
        self.context = SensorContext(
            name=sensor_name,
            hostname="test",
            bus=self.bus,
            clock=self.clock,
            executor=self.executor,
            config=validated,
            logger=logging.getLogger(f"uavmesh.sensor.{sensor_name}"),
            sim=sim,
        )
        self.runner = SensorRunner(sensor_cls, self.context)
        if start:
            self.start()

    def start(self) -> None:
        self.runner.start()

    @property
    def sensor(self) -> Sensor | None:
        return self.runner.sensor

    def advance(self, seconds: float) -> None:
        """Move the clock ``seconds`` forward, firing each timer at its due time in order."""
        end = self.clock.now() + seconds
        while (due := self.executor.next_due()) is not None and due <= end:
            if due > self.clock.now():
                self.clock.set(due)
            self.executor.run_due()
        self.clock.set(end)
        self.executor.run_due()

    def messages(self, topic: str | None = None) -> list[Any]:
        """The messages published so far (on ``topic``, or on every topic)."""
        return [m.msg for m in self.received if topic is None or m.topic == topic]

    def topics(self) -> dict[str, str]:
        """topic -> type of every publisher the sensor created."""
        return {info.topic: info.type_name for info in self.bus.publishers()}

    def layout(self, topic: str, max_payload: int = 256) -> Layout:
        """The wire layout the transmitter would compile for ``topic``."""
        return compile_layout(self.typestore, self.topics()[topic], max_payload)

    def transmittable(self, topic: str, max_payload: int = 256) -> bool:
        """Whether ``topic`` would go on the air (not local, a non-empty layout)."""
        info = next(i for i in self.bus.publishers() if i.topic == topic)
        return not info.local and self.layout(topic, max_payload).transmit

    def stop(self) -> None:
        self.runner.stop()
