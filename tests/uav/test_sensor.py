from typing import Any

import numpy as np
import pytest
from rosbags.typesys.store import Typestore

from uavmesh.clock import ManualClock
from uavmesh.uav import (
    BusError,
    InProcessBus,
    PublishError,
    Sensor,
    StrictSensorConfig,
    TopicNameError,
)
from uavmesh.uav.bus import BusMessage
from uavmesh.uav.sensor import Publisher
from uavmesh.uav.testing import SensorHarness


class PthProbe(Sensor):
    """The example of the issue: a sensor as short as a ROS 2 publisher."""

    def start(self) -> None:
        self.pub = self.create_publisher("environ_msgs/msg/Pth", "pth")
        self.local = self.create_local_publisher("std_msgs/msg/String", "pth/raw")
        self.create_timer(1.0 / self.config.rate_hz, self.tick)
        self.count = 0

    def tick(self) -> None:
        self.count += 1
        self.pub.publish(self.pub.new(serial=7, pressure=1000.0 + self.count, temperature=21.5))
        self.local.publish(self.local.new(data=f"raw line {self.count}"))


def test_sensor_publishes_on_its_timer(typestore: Typestore) -> None:
    harness = SensorHarness(PthProbe, typestore=typestore, rate_hz=2.0)
    start = harness.clock.now()
    harness.advance(3.0)
    msgs = harness.messages("pth")
    assert [m.pressure for m in msgs] == [1001.0 + i for i in range(6)]
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs]
    assert stamps == pytest.approx([start + 0.5 * (i + 1) for i in range(6)], abs=1e-6)
    assert harness.topics() == {"pth": "environ_msgs/msg/Pth", "pth/raw": "std_msgs/msg/String"}
    assert harness.transmittable("pth")
    assert not harness.transmittable("pth/raw")  # local publisher
    assert harness.messages("pth/raw")[0].data == "raw line 1"


class Flaky(Sensor):
    instances = 0

    def start(self) -> None:
        type(self).instances += 1
        self.pub = self.create_publisher("std_msgs/msg/Int32", "flaky")
        self.create_timer(1.0, self.tick)

    def tick(self) -> None:
        raise OSError("device unplugged")


def test_a_failing_sensor_is_restarted_with_back_off(typestore: Typestore) -> None:
    Flaky.instances = 0
    harness = SensorHarness(Flaky, typestore=typestore)
    runner = harness.runner
    t0 = harness.clock.now()
    restarts_at: list[float] = []
    for _ in range(40):
        harness.advance(0.5)
        if Flaky.instances > len(restarts_at) + 1:
            restarts_at.append(harness.clock.now() - t0)
    # fails 1 s after each start; back-off 1, 2, 4, 8 s between failure and restart
    assert restarts_at[:4] == pytest.approx([2.0, 5.0, 10.0, 19.0])
    assert runner.failures >= 4
    assert isinstance(runner.last_error, OSError)
    harness.stop()
    assert not runner.running


class BadStart(Sensor):
    def start(self) -> None:
        raise RuntimeError("no such device")


def test_a_sensor_failing_at_start_never_raises_out(typestore: Typestore) -> None:
    harness = SensorHarness(BadStart, typestore=typestore)
    harness.advance(10.0)
    assert harness.runner.failures >= 3
    harness.stop()


class Subscriber(Sensor):
    def start(self) -> None:
        self.got: list[Any] = []
        self.create_subscription("std_msgs/msg/String", "cmd", self.got.append)


def test_subscription_and_failure_in_callback(typestore: Typestore) -> None:
    harness = SensorHarness(Subscriber, typestore=typestore)
    pub = Publisher(harness.bus, harness.clock, "std_msgs/String", "cmd")
    pub.publish(pub.new(data="hello"))
    sensor = harness.sensor
    assert isinstance(sensor, Subscriber)
    assert [m.data for m in sensor.got] == ["hello"]
    harness.stop()


def test_publisher_validation(typestore: Typestore) -> None:
    bus = InProcessBus(typestore)
    clock = ManualClock()
    pub = Publisher(bus, clock, "environ_msgs/Pth", "/pth")
    assert pub.topic == "pth" and pub.type_name == "environ_msgs/msg/Pth"
    with pytest.raises(PublishError, match="expected a environ_msgs/msg/Pth"):
        pub.publish(typestore.types["std_msgs/msg/String"](data="x"))
    with pytest.raises(PublishError, match="no field"):
        pub.new(bogus=1)
    with pytest.raises(PublishError, match="cannot serialize"):
        pub.publish(pub.new(serial="not a number"))
    with pytest.raises(BusError, match="already carries"):
        Publisher(bus, clock, "std_msgs/msg/String", "pth")
    with pytest.raises(TopicNameError):
        Publisher(bus, clock, "std_msgs/msg/String", "bad,topic")


def test_new_fills_defaults_and_converts_lists(typestore: Typestore) -> None:
    bus = InProcessBus(typestore)
    pub = Publisher(bus, ManualClock(12.5), "sensor_msgs/msg/NavSatFix", "fix")
    msg = pub.new(latitude=1.0, position_covariance=[1.0] * 9)
    assert msg.header.stamp.sec == 12 and msg.header.stamp.nanosec == 500_000_000
    assert msg.position_covariance.dtype == np.float64
    assert msg.status.status == 0
    got: list[BusMessage] = []
    bus.subscribe("fix", got.append)
    pub.publish(msg)
    decoded: Any = typestore.deserialize_cdr(got[0].cdr, "sensor_msgs/msg/NavSatFix")
    assert decoded.latitude == 1.0


def test_subscriber_errors_do_not_reach_the_publisher(typestore: Typestore) -> None:
    bus = InProcessBus(typestore)

    def broken(message: BusMessage) -> None:
        raise ValueError("subscriber bug")

    got: list[BusMessage] = []
    bus.subscribe(None, broken)
    bus.subscribe(None, got.append)
    pub = Publisher(bus, ManualClock(), "std_msgs/msg/String", "s")
    pub.publish(pub.new(data="x"))
    assert len(got) == 1 and bus.callback_errors == 1


class Configured(Sensor):
    class Config(StrictSensorConfig):
        gain: float = 2.0

    def start(self) -> None:
        self.pub = self.create_publisher("std_msgs/msg/Float64", "value")
        self.create_timer(1.0, lambda: self.pub.publish(self.pub.new(data=self.config.gain)))


def test_config_section_reaches_the_sensor(typestore: Typestore) -> None:
    harness = SensorHarness(Configured, typestore=typestore, gain=3.5)
    harness.advance(1.0)
    assert [m.data for m in harness.messages("value")] == [3.5]
    with pytest.raises(ValueError, match="gian"):
        SensorHarness(Configured, typestore=typestore, gian=1.0)
