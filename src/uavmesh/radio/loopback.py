"""In-process transports for unit tests: several :class:`LoopbackTransport` join one
:class:`LoopbackNetwork` and exchange payloads without any radio.

Deliveries run on the network's own dispatcher thread (never on the sender's), after the
configured ``latency``; ``loss`` drops unicasts and broadcasts with a seeded probability.
``flush()`` waits until everything sent so far has been delivered, which makes tests
deterministic.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import random
import threading
import time
import weakref
from concurrent.futures import Future
from typing import TYPE_CHECKING, Any

from uavmesh.clock import Clock, SystemClock
from uavmesh.radio.address import BROADCAST, Address
from uavmesh.radio.errors import PayloadTooLargeError, TransportClosedError
from uavmesh.radio.transport import DeliveryStatus, TransportBase

if TYPE_CHECKING:
    from uavmesh.radio.registry import TransportUrl

__all__ = ["LoopbackNetwork", "LoopbackTransport", "open_loopback_url"]

_log = logging.getLogger(__name__)


class LoopbackNetwork:
    """A perfect (or uniformly lossy) in-process radio network."""

    def __init__(
        self,
        *,
        max_payload: int = 256,
        latency: float = 0.0,
        loss: float = 0.0,
        seed: int | None = None,
        clock: Clock | None = None,
    ) -> None:
        if max_payload < 1:
            raise ValueError("max_payload must be >= 1")
        if latency < 0:
            raise ValueError("latency must be >= 0")
        if not 0.0 <= loss <= 1.0:
            raise ValueError("loss must be in [0, 1]")
        self.max_payload = max_payload
        self.latency = latency
        self.loss = loss
        self.clock = clock if clock is not None else SystemClock()
        self._rng = random.Random(seed)
        self._lock = threading.Condition()
        self._members: dict[Address, LoopbackTransport] = {}
        self._blocked: set[frozenset[Address]] = set()
        self._queue: list[tuple[float, int, Address, Address, bytes]] = []
        self._seq = itertools.count()
        self._busy = False
        self._closed = False
        self._thread: threading.Thread | None = None
        self._next_auto = 1
        self.sent = 0
        self.delivered = 0
        self.lost = 0

    # -- membership -------------------------------------------------------------------------
    def join(self, address: int | None = None, *, name: str | None = None) -> LoopbackTransport:
        """A new transport on this network (address from ``name``, or the next free one)."""
        return LoopbackTransport(self, address, name=name)

    def _attach(
        self, transport: LoopbackTransport, address: int | None, name: str | None
    ) -> Address:
        with self._lock:
            if self._closed:
                raise TransportClosedError("loopback network is closed", DeliveryStatus.CLOSED)
            if address is None:
                if name is not None:
                    addr = Address.from_name(name)
                else:
                    while Address(0x0013A20000000000 | self._next_auto) in self._members:
                        self._next_auto += 1
                    addr = Address(0x0013A20000000000 | self._next_auto)
            else:
                addr = Address(address)
            if addr.is_broadcast:
                raise ValueError("the broadcast address cannot be a node address")
            if addr in self._members:
                raise ValueError(f"address {addr} is already on this network")
            self._members[addr] = transport
            return addr

    def _detach(self, address: Address) -> None:
        with self._lock:
            self._members.pop(address, None)

    @property
    def addresses(self) -> list[Address]:
        with self._lock:
            return list(self._members)

    def set_reachable(self, a: int, b: int, reachable: bool) -> None:
        """Cut (``False``) or restore (``True``) the link between ``a`` and ``b``."""
        key = frozenset((Address(a), Address(b)))
        with self._lock:
            if reachable:
                self._blocked.discard(key)
            else:
                self._blocked.add(key)

    # -- traffic ----------------------------------------------------------------------------
    def _transmit(self, source: Address, dest: Address, payload: bytes) -> DeliveryStatus:
        with self._lock:
            if self._closed:
                raise TransportClosedError("loopback network is closed", DeliveryStatus.CLOSED)
            self.sent += 1
            if dest.is_broadcast:
                for addr in self._members:
                    if addr != source and self._reachable(source, addr):
                        self._enqueue(source, addr, payload)
                return DeliveryStatus.SUCCESS
            if dest == source:
                return DeliveryStatus.SELF_ADDRESSED
            if dest not in self._members or not self._reachable(source, dest):
                return DeliveryStatus.ROUTE_NOT_FOUND
            if not self._enqueue(source, dest, payload):
                return DeliveryStatus.NETWORK_ACK_FAILURE
            return DeliveryStatus.SUCCESS

    def _reachable(self, a: Address, b: Address) -> bool:
        return frozenset((a, b)) not in self._blocked

    def _enqueue(self, source: Address, dest: Address, payload: bytes) -> bool:
        if self.loss and self._rng.random() < self.loss:
            self.lost += 1
            return False
        due = time.monotonic() + self.latency
        heapq.heappush(self._queue, (due, next(self._seq), source, dest, payload))
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="loopback-dispatch", daemon=True)
            self._thread.start()
        self._lock.notify_all()
        return True

    def _run(self) -> None:
        while True:
            with self._lock:
                while True:
                    if self._closed:
                        return
                    if self._queue:
                        wait = self._queue[0][0] - time.monotonic()
                        if wait <= 0:
                            _, _, source, dest, payload = heapq.heappop(self._queue)
                            target = self._members.get(dest)
                            self._busy = True
                            break
                        self._lock.wait(wait)
                    else:
                        self._lock.wait()
            try:
                if target is not None:
                    target._deliver(source, payload)
            finally:
                with self._lock:
                    if target is not None:
                        self.delivered += 1
                    self._busy = False
                    self._lock.notify_all()

    def flush(self, timeout: float = 5.0) -> bool:
        """Wait until every delivery queued so far has been dispatched; False on timeout."""
        deadline = time.monotonic() + timeout
        with self._lock:
            while self._queue or self._busy:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._lock.wait(remaining)
        return True

    def close(self) -> None:
        """Close every member and stop the dispatcher."""
        with self._lock:
            members = list(self._members.values())
        for member in members:
            member.close()
        with self._lock:
            self._closed = True
            self._queue.clear()
            self._lock.notify_all()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=2.0)


class LoopbackTransport(TransportBase):
    """One node of a :class:`LoopbackNetwork` (implements :class:`Transport`)."""

    def __init__(
        self,
        network: LoopbackNetwork,
        address: int | None = None,
        *,
        name: str | None = None,
        clock: Clock | None = None,
    ) -> None:
        super().__init__()
        self._network = network
        self._clock = clock if clock is not None else network.clock
        self._closed = False
        self._address = network._attach(self, address, name)

    @property
    def address(self) -> Address:
        return self._address

    @property
    def max_payload(self) -> int:
        return self._network.max_payload

    @property
    def network(self) -> LoopbackNetwork:
        return self._network

    def _check(self, payload: bytes) -> None:
        if self._closed:
            raise TransportClosedError("transport is closed", DeliveryStatus.CLOSED)
        if len(payload) > self.max_payload:
            raise PayloadTooLargeError(len(payload), self.max_payload)

    def send(self, dest: int, payload: bytes, *, timeout: float | None = None) -> DeliveryStatus:
        self._check(payload)
        dest_addr = Address(dest)
        if dest_addr.is_broadcast:
            return self.broadcast(payload, timeout=timeout)
        return self._network._transmit(self._address, dest_addr, bytes(payload))

    def send_async(self, dest: int, payload: bytes) -> Future[DeliveryStatus]:
        status = self.send(dest, payload)
        future: Future[DeliveryStatus] = Future()
        future.set_result(status)
        return future

    def broadcast(self, payload: bytes, *, timeout: float | None = None) -> DeliveryStatus:
        self._check(payload)
        return self._network._transmit(self._address, BROADCAST, bytes(payload))

    def _deliver(self, source: Address, payload: bytes) -> None:
        if not self._closed:
            self._dispatch(source, payload, self._clock.now())

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._network._detach(self._address)

    def __repr__(self) -> str:
        return f"LoopbackTransport({self._address})"


# Networks opened by name through loopback:// URLs; each lives while a member holds it.
_named_networks: weakref.WeakValueDictionary[str, LoopbackNetwork] = weakref.WeakValueDictionary()
_named_lock = threading.Lock()


def open_loopback_url(
    url: TransportUrl, *, network: LoopbackNetwork | None = None, **options: Any
) -> LoopbackTransport:
    """``loopback://NETWORK?name=NAME&address=ADDR``: join an in-process loopback network.

    The network is ``network=`` if given, else the process's network called NETWORK (created
    with default settings on first use). ``address`` (hex) or ``name`` pick the address as
    :meth:`LoopbackNetwork.join` does.
    """
    url.check_params({"address", "name"})
    address = None
    if "address" in url.params:
        text = url.params["address"]
        try:
            address = int(text, 16)
        except ValueError:
            raise url.error(f"address must be 16 hex digits, got {text!r}") from None
    if network is None:
        with _named_lock:
            network = _named_networks.get(url.target)
            if network is None:
                network = _named_networks[url.target] = LoopbackNetwork()
    return LoopbackTransport(network, address, name=url.params.get("name"), **options)
