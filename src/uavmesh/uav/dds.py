"""A bus on Eclipse Cyclone DDS with ROS 2 naming, so sensors can be separate processes.

Topic ``pth`` is the DDS topic ``rt/pth``; type ``environ_msgs/msg/Pth`` is the DDS type
``environ_msgs::msg::dds_::Pth_``; samples are ROS 2 CDR (XCDR1, little endian). The IDL
classes are generated at run time from the rosbags type definitions, so a ROS 2 node publishing
those topics feeds uavmesh and ``ros2 topic echo`` can read what uavmesh publishes.

Messages published in this process are delivered in-process directly and written to DDS;
readers ignore this participant's own writers. Remote writers are discovered through the
``DCPSPublication`` built-in topic: each one becomes a :class:`PublisherInfo` (``origin``
``dds``), so the transmitter picks up a sensor running in another process. A writer whose
USER_DATA QoS is ``uavmesh:local`` is a local (never transmitted) publisher.

DDS here has no authentication: whoever reaches the participant can publish ``rt/plan`` to the
aircraft. So the domain is bound to loopback unless ``[bus] interface`` names another
interface, and then a warning says so. The binding is Cyclone's own configuration
(:func:`cyclone_config`), given to the domain this process creates, not an environment
variable.
"""

from __future__ import annotations

import ipaddress
import logging
import threading
from collections.abc import Callable
from typing import Any
from xml.sax.saxutils import quoteattr

from rosbags.typesys.base import Nodetype
from rosbags.typesys.store import Typestore

from uavmesh.clock import Clock, SystemClock
from uavmesh.uav.bus import (
    ORIGIN_DDS,
    BusMessage,
    InProcessBus,
    MessageCallback,
    PublisherInfo,
    Subscription,
)
from uavmesh.uav.errors import BusError
from uavmesh.uav.names import dds_topic, dds_type_name, topic_from_dds, type_from_dds

log = logging.getLogger(__name__)

LOCAL_USERDATA = b"uavmesh:local"
_POLL_S = 0.2
LOOPBACK = "127.0.0.1"
"""The default DDS interface: only processes on this machine take part."""


def is_loopback(interface: str) -> bool:
    """Whether ``interface`` (an address or an interface name) is this machine's loopback."""
    if interface in ("lo", "lo0", "localhost"):
        return True
    try:
        return ipaddress.ip_address(interface).is_loopback
    except ValueError:
        return False


def cyclone_config(interface: str = LOOPBACK) -> str:
    """Cyclone DDS's XML configuration binding the domain to ``interface`` only.

    On loopback multicast is off and participants find each other by unicast to 127.0.0.1
    (Linux's ``lo`` has no multicast); another interface keeps Cyclone's multicast discovery.
    ``interface`` is an IP address or an interface name (``eth0``).
    """
    try:
        ipaddress.ip_address(interface)
        attribute = f"address={quoteattr(interface)}"
    except ValueError:
        attribute = f"name={quoteattr(interface)}"
    general = f"<Interfaces><NetworkInterface {attribute}/></Interfaces>"
    discovery = ""
    if is_loopback(interface):
        general += "<AllowMulticast>false</AllowMulticast>"
        discovery = ("<Discovery><ParticipantIndex>auto</ParticipantIndex>"
                     "<MaxAutoParticipantIndex>100</MaxAutoParticipantIndex>"
                     f"<Peers><Peer address={quoteattr(LOOPBACK)}/></Peers></Discovery>")
    return (f"<CycloneDDS><Domain id='any'><General>{general}</General>{discovery}"
            "</Domain></CycloneDDS>")


class _Domains:
    """The DDS domains this process created, shared by its buses (Cyclone allows one per
    id, and deleting it deletes every participant in it)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._held: dict[int, tuple[Any, int, str]] = {}  # id -> (domain, users, config)

    def acquire(self, domain_id: int, config: str) -> None:
        from cyclonedds.domain import Domain

        with self._lock:
            domain, users, held_config = self._held.get(domain_id, (None, 0, config))
            if domain is None:
                domain = Domain(domain_id, config)
            elif held_config != config:
                log.warning("DDS domain %d is already configured in this process; the other"
                            " interface setting is ignored", domain_id)
            self._held[domain_id] = (domain, users + 1, held_config)

    def release(self, domain_id: int) -> None:
        with self._lock:
            domain, users, config = self._held.pop(domain_id, (None, 0, ""))
            if users > 1:
                self._held[domain_id] = (domain, users - 1, config)


_DOMAINS = _Domains()


def _idl_types() -> Any:
    import cyclonedds.idl.types

    return cyclonedds.idl.types


def _idl_base(base: str, bound: int) -> Any:
    t = _idl_types()

    table: dict[str, Any] = {
        "bool": bool,
        "byte": t.byte,
        "octet": t.byte,
        "char": t.uint8,
        "int8": t.int8,
        "uint8": t.uint8,
        "int16": t.int16,
        "uint16": t.uint16,
        "int32": t.int32,
        "uint32": t.uint32,
        "int64": t.int64,
        "uint64": t.uint64,
        "float32": t.float32,
        "float64": t.float64,
    }
    if base in table:
        return table[base]
    if base in ("string", "wstring"):
        return t.bounded_str[bound] if bound else str
    raise BusError(f"no DDS mapping for base type {base!r}")


class IdlTypes:
    """Cyclone DDS IDL classes generated on demand from a rosbags type store."""

    def __init__(self, typestore: Typestore) -> None:
        self.typestore = typestore
        self._classes: dict[str, type] = {}
        self._lock = threading.RLock()

    def get(self, type_name: str) -> Any:
        """The ``IdlStruct`` class for ``type_name`` (nested types generated as needed)."""
        with self._lock:
            if type_name not in self._classes:
                self._classes[type_name] = self._build(type_name)
            return self._classes[type_name]

    def _field_type(self, desc: tuple[Any, Any]) -> Any:
        t = _idl_types()
        node, detail = desc
        if node == Nodetype.BASE:
            return _idl_base(detail[0], detail[1])
        if node == Nodetype.NAME:
            return self.get(detail)
        inner, size = detail
        element = self._field_type(inner)
        if node == Nodetype.ARRAY:
            return t.array[element, size]
        return t.sequence[element, size] if size else t.sequence[element]

    def _build(self, type_name: str) -> type:
        from cyclonedds.idl import make_idl_struct

        fields = self.typestore.fielddefs[type_name][1]
        annotations = {name: self._field_type(desc) for name, desc in fields}
        if not annotations:  # ROS 2 gives empty messages one uint8 member
            annotations = {"structure_needs_at_least_one_member": _idl_types().uint8}
        leaf = type_name.rsplit("/", 1)[-1] + "_"
        cls: type = make_idl_struct(leaf, dds_type_name(type_name), annotations)
        return cls


def ros_qos(*extra: Any) -> Any:
    """Reliable, keep-all, XCDR1 (what ROS 2 with rmw_cyclonedds speaks), plus ``extra``."""
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration

    return Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.History.KeepAll,
        Policy.DataRepresentation(use_cdrv0_representation=True),
        *extra,
    )


class DdsBus(InProcessBus):
    """:class:`InProcessBus` plus Cyclone DDS: :meth:`start` before use, :meth:`close` after."""

    def __init__(
        self,
        typestore: Typestore,
        *,
        domain_id: int = 0,
        clock: Clock | None = None,
        interface: str = LOOPBACK,
    ) -> None:
        super().__init__(typestore)
        self.domain_id = domain_id
        self.interface = interface
        self.clock = clock or SystemClock()
        self.idl = IdlTypes(typestore)
        self.received = 0
        self.unknown_types: set[str] = set()
        self._participant: Any = None
        self._domain_held = False
        self._writers: dict[str, Any] = {}
        self._topics: dict[str, Any] = {}
        self._readers: dict[str, tuple[Any, str, bool]] = {}
        self._pending: list[Callable[[], None]] = []
        self._dds_lock = threading.RLock()
        self._guard: Any = None
        self._waitset: Any = None
        self._discovery: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    # -- lifecycle ---------------------------------------------------------------------------

    def start(self) -> None:
        """Join the DDS domain and start discovery."""
        if self._participant is not None:
            return
        from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
        from cyclonedds.core import (
            GuardCondition,
            InstanceState,
            ReadCondition,
            SampleState,
            ViewState,
            WaitSet,
        )
        from cyclonedds.domain import DomainParticipant

        if not is_loopback(self.interface):
            log.warning("DDS bus on %s: DDS is unauthenticated, anyone who reaches that network"
                        " can publish to this node (plans included)", self.interface)
        try:
            _DOMAINS.acquire(self.domain_id, cyclone_config(self.interface))
            self._domain_held = True
            self._participant = DomainParticipant(self.domain_id)
        except Exception as exc:
            raise BusError(f"cannot join DDS domain {self.domain_id} on {self.interface}:"
                           f" {exc}") from exc
        self._discovery = BuiltinDataReader(self._participant, BuiltinTopicDcpsPublication)
        self._guard = GuardCondition(self._participant)
        self._waitset = WaitSet(self._participant)
        self._waitset.attach(self._guard)
        mask = SampleState.NotRead | ViewState.Any | InstanceState.Any
        self._waitset.attach(ReadCondition(self._discovery, mask))
        self._thread = threading.Thread(target=self._run, name="dds-bus", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._guard is not None:
            self._guard.set(True)
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None
        with self._dds_lock:
            self._writers.clear()
            self._readers.clear()
            self._topics.clear()
            self._participant = None
            if self._domain_held:
                self._domain_held = False
                _DOMAINS.release(self.domain_id)
        super().close()

    # -- publishing --------------------------------------------------------------------------

    def _topic(self, topic: str, type_name: str) -> Any:
        from cyclonedds.topic import Topic

        if topic not in self._topics:
            self._topics[topic] = Topic(
                self._participant, dds_topic(topic), self.idl.get(type_name)
            )
        return self._topics[topic]

    def advertise(self, info: PublisherInfo) -> None:
        super().advertise(info)
        if info.origin == ORIGIN_DDS or self._participant is None:
            return
        from cyclonedds.core import Policy
        from cyclonedds.pub import DataWriter

        with self._dds_lock:
            if info.topic in self._writers:
                return
            qos = ros_qos(Policy.Userdata(LOCAL_USERDATA)) if info.local else ros_qos()
            self._writers[info.topic] = DataWriter(
                self._participant, self._topic(info.topic, info.type_name), qos=qos
            )

    def publish(self, message: BusMessage) -> None:
        self.deliver(message)
        if message.origin == ORIGIN_DDS:
            return
        with self._dds_lock:
            writer = self._writers.get(message.topic)
            if writer is None and self._participant is not None:
                self.advertise(PublisherInfo(message.topic, message.type_name, message.local))
                writer = self._writers.get(message.topic)
        if writer is None:
            return
        sample = self.idl.get(message.type_name).deserialize(message.cdr)
        writer.write(sample)

    # -- subscribing -------------------------------------------------------------------------

    def subscribe(
        self, topic: str | None, callback: MessageCallback, type_name: str | None = None
    ) -> Subscription:
        subscription = super().subscribe(topic, callback, type_name)
        if topic is not None and type_name is not None:
            self._request(lambda: self._ensure_reader(topic, type_name, False))
        return subscription

    def _request(self, action: Callable[[], None]) -> None:
        with self._dds_lock:
            self._pending.append(action)
        if self._guard is not None:
            self._guard.set(True)

    def _ensure_reader(self, topic: str, type_name: str, local: bool) -> None:
        """Create the DDS reader of ``topic`` (on the DDS thread only)."""
        from cyclonedds.core import InstanceState, Policy, ReadCondition, SampleState, ViewState
        from cyclonedds.sub import DataReader

        with self._dds_lock:
            if topic in self._readers or self._participant is None:
                return
            qos = ros_qos(Policy.IgnoreLocal.Participant)
            reader = DataReader(self._participant, self._topic(topic, type_name), qos=qos)
            self._readers[topic] = (reader, type_name, local)
        mask = SampleState.NotRead | ViewState.Any | InstanceState.Alive
        self._waitset.attach(ReadCondition(reader, mask))

    # -- the DDS thread ----------------------------------------------------------------------

    def _run(self) -> None:
        from cyclonedds.util import duration

        while not self._stop.is_set():
            try:
                self._waitset.wait(duration(seconds=_POLL_S))
                self._guard.set(False)
                self._run_pending()
                self._discover()
                self._take_all()
            except Exception:
                if self._stop.is_set():
                    break
                log.exception("DDS bus: error in the receive loop")

    def _run_pending(self) -> None:
        with self._dds_lock:
            pending, self._pending = self._pending, []
        for action in pending:
            action()

    def _is_own(self, sample: Any) -> bool:
        return bool(sample.participant_key == self._participant.guid)

    def _discover(self) -> None:
        for sample in self._discovery.take(N=64):
            if not getattr(sample, "topic_name", None) or self._is_own(sample):
                continue
            topic = topic_from_dds(sample.topic_name)
            type_name = type_from_dds(sample.type_name or "")
            if topic is None or type_name is None:
                continue
            if type_name not in self.typestore.fielddefs:
                if type_name not in self.unknown_types:
                    self.unknown_types.add(type_name)
                    log.warning(
                        "DDS bus: %s on %s is not in the type store; ignored", type_name, topic
                    )
                continue
            local = self._userdata(sample) == LOCAL_USERDATA
            log.info("DDS bus: discovered a publisher of %s on %s", type_name, topic)
            self._ensure_reader(topic, type_name, local)
            super().advertise(PublisherInfo(topic, type_name, local, ORIGIN_DDS))

    @staticmethod
    def _userdata(sample: Any) -> bytes:
        from cyclonedds.core import Policy

        qos = getattr(sample, "qos", None)
        if qos is None:
            return b""
        for policy in qos:
            if isinstance(policy, Policy.Userdata):
                return bytes(policy.data)
        return b""

    def _take_all(self) -> None:
        with self._dds_lock:
            readers = list(self._readers.items())
        for topic, (reader, type_name, _local) in readers:
            for sample in reader.take(N=256):
                self._received(topic, type_name, sample)

    def _received(self, topic: str, type_name: str, sample: Any) -> None:
        if not hasattr(sample, "serialize"):
            return  # an invalid sample (instance disposed / writer gone)
        cdr = bytes(sample.serialize(use_version_2=False))
        msg = self.typestore.deserialize_cdr(cdr, type_name)
        info = self.publisher(topic)
        local = info.local if info is not None else False
        self.received += 1
        self.deliver(BusMessage(topic, type_name, msg, self.clock.now(), cdr, local, ORIGIN_DDS))
