"""The mesh emulator: virtual XBee DigiMesh modules on pseudo-terminals.

Each virtual module is a pseudo-terminal whose master end the emulator reads and writes and
whose slave end (``/dev/pts/N``, optionally behind a symlink) a host opens like the serial
port of a real module, e.g. with digi-xbee's ``DigiMeshDevice(port, 9600).open()``. One
thread polls every master, parses API frames (mode 1 or 2, robust to garbage), answers AT
commands and simulates each transmission over the mesh with the :class:`LinkModel`
(routes through relays, MAC and mesh retries, air time, delays), scheduling the resulting
Receive Packet (0x90/0x91), Transmit Status (0x8B) and other frames on a timer heap.

Timing: modelled delays are divided by ``time_scale`` (a mission that runs N times faster than
real time passes ``time_scale=N``), but no reply ever leaves less than ``min_latency_s`` of wall
time after the frame that caused it: digi-xbee's synchronous calls only start waiting once they
have written their frame, so an instant reply would be missed.

Randomness: each module draws from its own generator seeded from ``(seed, address)``, so the
outcome of a node's transmissions depends only on the seed and on what that node sends, not
on how threads interleave.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import functools
import heapq
import itertools
import logging
import math
import os
import random
import select
import threading
import time
import tty
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any
from urllib.parse import quote

from uavmesh.radio.address import BROADCAST, Address
from uavmesh.radio.emulator.model import LinkModel, Position, distance
from uavmesh.radio.emulator.module import (
    AT_ERROR,
    AT_OK,
    AT_TX_FAILURE,
    FRAME_AT,
    FRAME_AT_QUEUE,
    FRAME_AT_RESPONSE,
    VirtualModule,
)
from uavmesh.radio.errors import EmulatorError
from uavmesh.radio.frames import FrameParser, ParserStats, encode_frame

__all__ = [
    "EmulatorConfig",
    "FlowCounters",
    "LinkCounters",
    "MeshCounters",
    "MeshEmulator",
    "NodeCounters",
    "NodeInfo",
]

_log = logging.getLogger(__name__)

# API frame types.
TX_REQUEST = 0x10
EXPLICIT_TX_REQUEST = 0x11
REMOTE_AT_REQUEST = 0x17
MODEM_STATUS = 0x8A
TX_STATUS = 0x8B
RX_PACKET = 0x90
EXPLICIT_RX = 0x91
REMOTE_AT_RESPONSE = 0x97

# Transmit Status delivery codes the emulator produces.
ST_SUCCESS = 0x00
ST_MAC_ACK_FAILURE = 0x01
ST_NETWORK_ACK_FAILURE = 0x21
ST_SELF_ADDRESSED = 0x23
ST_ROUTE_NOT_FOUND = 0x25
ST_RESOURCE_ERROR = 0x32
ST_PAYLOAD_TOO_LARGE = 0x74

# Transmit options / receive options (DigiMesh).
OPT_DISABLE_ACK = 0x01
METHOD_MASK = 0xC0
METHOD_POINT_MULTIPOINT = 0x40
METHOD_DIGIMESH = 0xC0
RX_ACKED = 0x01
RX_BROADCAST = 0x02

_NAME_OK = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_.-")
_HOST_CHECK_S = 0.01  # how often masters without a host are checked for a new host
_NETWORK_ACK_BYTES = 4
_DISCOVERY_FRAME_BYTES = 20


@dataclass(frozen=True)
class EmulatorConfig:
    """Settings of a :class:`MeshEmulator` (defaults: sub-GHz XBee-PRO DigiMesh)."""

    link: LinkModel = field(default_factory=LinkModel)
    #: ``NP``: maximum RF payload (256 sub-GHz XBee-PRO; 73 emulates an XBee 3 at 2.4 GHz).
    max_payload: int = 256
    #: ``AP`` of new modules: 1 (API) or 2 (API with escaping).
    api_mode: int = 1
    #: Seed of all randomness; ``None`` picks one (see :attr:`MeshEmulator.seed`).
    seed: int | None = None
    #: Modelled delays are divided by this (simulated time runs this much faster).
    time_scale: float = 1.0
    #: Wall-clock floor between a frame from the host and any reply it causes (>= 1 ms:
    #: digi-xbee misses replies that come back before it waits for them; 2 ms is about
    #: what a real module on a 115200 baud UART needs to answer an AT command).
    min_latency_s: float = 0.002
    #: Wall-clock floor for answers to local AT commands (0x08/0x09). Larger than
    #: ``min_latency_s`` because digi-xbee's synchronous AT calls (``open()`` sends about ten)
    #: stall for their whole timeout when an answer beats them, and a busy Python process can
    #: hold the sending thread off for a few milliseconds (the GIL switch interval is 5 ms).
    at_latency_s: float = 0.005
    #: Modelled time a module takes to process a frame from its host.
    processing_s: float = 0.001
    #: ``RR``, ``MR``, ``NH``, ``MT`` of new modules.
    mac_retries: int = 10
    mesh_retries: int = 1
    max_hops: int = 7
    broadcast_transmissions: int = 3
    #: ``HV`` and ``VR`` (XBee-PRO 900HP DigiMesh; an XBee 3 would be 0x4241 and 0x300B).
    hardware_version: int = 0x2341
    firmware_version: int = 0x8075
    #: Modelled seconds of queued transmissions a module's radio holds; beyond that a frame
    #: from the host gets status 0x32 (resource error) and a relay drops what it would forward.
    tx_queue_s: float = 1.0
    #: Bytes held for a host that does not read before frames are dropped.
    host_buffer_bytes: int = 1 << 20

    def __post_init__(self) -> None:
        if not 1 <= self.max_payload <= 1500:
            raise ValueError("max_payload must be in [1, 1500]")
        if self.api_mode not in (1, 2):
            raise ValueError("api_mode must be 1 or 2")
        if not self.time_scale > 0 or not math.isfinite(self.time_scale):
            raise ValueError("time_scale must be a positive number")
        if self.min_latency_s < 0.001 or self.at_latency_s < 0.001:
            raise ValueError(
                "min_latency_s and at_latency_s must be >= 0.001 (digi-xbee misses instant replies)"
            )
        if self.processing_s < 0:
            raise ValueError("processing_s must be >= 0")
        if not self.tx_queue_s > 0:
            raise ValueError("tx_queue_s must be > 0")
        if not 0 <= self.mac_retries <= 0xF:
            raise ValueError("mac_retries must be in [0, 15]")
        if not 0 <= self.mesh_retries <= 7:
            raise ValueError("mesh_retries must be in [0, 7]")
        if not 1 <= self.max_hops <= 0x20:
            raise ValueError("max_hops must be in [1, 32]")
        if not 0 <= self.broadcast_transmissions <= 0xF:
            raise ValueError("broadcast_transmissions must be in [0, 15]")


@dataclass(frozen=True)
class NodeInfo:
    """A virtual module as a host sees it."""

    name: str
    address: Address
    #: Path a host opens: the symlink in ``link_dir`` if there is one, else ``device``.
    port: str
    #: The pseudo-terminal slave (``/dev/pts/N``); changes when the node is re-plugged.
    device: str
    position: Position

    @property
    def url(self) -> str:
        """``emulator://PORT``: open it with :func:`uavmesh.radio.open_transport`."""
        return f"emulator://{quote(self.port, safe='/')}"

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "address": str(self.address),
            "port": self.port,
            "device": self.device,
            "position": list(self.position),
        }


@dataclass
class NodeCounters:
    """Per-module counters (host side and radio side)."""

    frames_in: int = 0
    frames_out: int = 0
    bad_frames: int = 0  # bad checksum or impossible length
    garbage_bytes: int = 0
    unknown_frames: int = 0
    at_commands: int = 0
    tx_requests: int = 0
    broadcasts: int = 0
    tx_status: dict[int, int] = field(default_factory=dict)
    rx_unicast: int = 0
    rx_broadcast: int = 0
    rx_duplicates: int = 0
    relayed: int = 0
    queue_drops: int = 0  # packets this radio refused or dropped because its queue was full
    host_drops: int = 0  # frames for the host dropped: no host connected or host not reading


@dataclass
class LinkCounters:
    """Per directed radio link (MAC level)."""

    transmissions: int = 0  # MAC attempts (broadcast copies included)
    acked: int = 0  # unicast attempts that got a MAC ACK
    fades: int = 0  # packets lost to slow fading
    failures: int = 0  # unicast hops given up after all MAC retries
    frames: int = 0  # packets that crossed the link
    bytes: int = 0


@dataclass
class FlowCounters:
    """Per source/destination pair (end to end, unicast)."""

    sent: int = 0
    delivered: int = 0  # transmissions whose data reached the destination module
    lost: int = 0  # transmissions the link model lost (never reached the destination)
    duplicates: int = 0  # extra copies delivered by mesh retries
    mac_retries: int = 0


@dataclass
class MeshCounters:
    """Snapshot returned by :meth:`MeshEmulator.counters`."""

    nodes: dict[str, NodeCounters]
    links: dict[tuple[str, str], LinkCounters]
    flows: dict[tuple[str, str], FlowCounters]

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly form (tuple keys become ``"a->b"``)."""
        return {
            "nodes": {k: asdict(v) for k, v in self.nodes.items()},
            "links": {f"{a}->{b}": asdict(v) for (a, b), v in self.links.items()},
            "flows": {f"{a}->{b}": asdict(v) for (a, b), v in self.flows.items()},
        }

    def total_flow(self) -> FlowCounters:
        total = FlowCounters()
        for flow in self.flows.values():
            total.sent += flow.sent
            total.delivered += flow.delivered
            total.lost += flow.lost
            total.duplicates += flow.duplicates
            total.mac_retries += flow.mac_retries
        return total


class _Node:
    """Internal state of one virtual module."""

    def __init__(
        self,
        name: str,
        address: Address,
        position: Position,
        module: VirtualModule,
        rng: random.Random,
    ) -> None:
        self.name = name
        self.address = address
        self.position = position
        self.module = module
        self.rng = rng
        self.counters = NodeCounters()
        self.parser = FrameParser(module.api_mode)
        self.master: int | None = None
        self.device = ""
        self.link_path: Path | None = None
        self.host_present = False
        self.outbuf = bytearray()
        self.powered = True
        self.busy_until = 0.0  # modelled time the radio is free again
        self.routes: dict[Address, list[_Node]] = {}
        self.last_rssi = 0
        self.stats = {"GD": 0, "EA": 0, "TR": 0, "UA": 0, "ER": 0, "BC": 0}

    def rssi(self) -> int:
        return self.last_rssi

    def stat(self, key: str) -> int:
        return self.stats[key]

    def info(self) -> NodeInfo:
        port = str(self.link_path) if self.link_path is not None else self.device
        return NodeInfo(self.name, self.address, port, self.device, self.position)


def _position(value: Iterable[float]) -> Position:
    coords = tuple(float(v) for v in value)
    if len(coords) == 2:
        coords = (*coords, 0.0)
    if len(coords) != 3 or not all(math.isfinite(c) for c in coords):
        raise ValueError(f"a position is 2 or 3 finite coordinates in metres, got {value!r}")
    return coords[0], coords[1], coords[2]


class MeshEmulator:
    """A mesh of virtual XBee DigiMesh modules, each on its own pseudo-terminal.

    >>> with MeshEmulator(EmulatorConfig(seed=1)) as mesh:          # doctest: +SKIP
    ...     ground = mesh.add_node("ground", (0, 0))
    ...     uav = mesh.add_node("uav1", (3000, 0, 120))
    ...     dev = DigiMeshDevice(uav.port, 115200); dev.open()
    ...     mesh.move("uav1", (3500, 0, 120))

    ``link_dir``: if given, each node also gets a symlink ``link_dir/NAME`` to its pty, which
    stays the same when the node is re-plugged; existing files are never overwritten.
    """

    def __init__(
        self,
        config: EmulatorConfig | None = None,
        *,
        link_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        self.config = config or EmulatorConfig()
        self.seed = (
            self.config.seed
            if self.config.seed is not None
            else random.SystemRandom().randrange(1 << 32)
        )
        self.link_dir = Path(link_dir) if link_dir is not None else None
        self._lock = threading.RLock()
        self._nodes: dict[str, _Node] = {}
        self._by_addr: dict[Address, _Node] = {}
        self._by_fd: dict[int, _Node] = {}
        self._links: dict[tuple[str, str], LinkCounters] = {}
        self._flows: dict[tuple[str, str], FlowCounters] = {}
        self._timers: list[tuple[float, int, Callable[..., object], tuple[Any, ...]]] = []
        self._seq = itertools.count()
        self._t0 = time.monotonic()
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._stopped = False
        self._dirty = True
        self._wake_r, self._wake_w = os.pipe()
        for fd in (self._wake_r, self._wake_w):
            os.set_blocking(fd, False)
        self._poll = select.poll()
        self._next_host_check = 0.0
        _log.info("mesh emulator seed %d", self.seed)

    # ======================================================================================
    # Public API
    # ======================================================================================
    def add_node(
        self,
        name: str,
        position: Iterable[float],
        *,
        api_mode: int | None = None,
        max_payload: int | None = None,
        address: int | None = None,
    ) -> NodeInfo:
        """Create a module named ``name`` (also its ``NI``) at ``position`` (metres)."""
        if not name or len(name) > 20 or not set(name) <= _NAME_OK:
            raise EmulatorError(f"bad node name {name!r}: 1-20 characters of [A-Za-z0-9_.-]")
        pos = _position(position)
        addr = Address(address) if address is not None else Address.from_name(name)
        mode = api_mode if api_mode is not None else self.config.api_mode
        if mode not in (1, 2):
            raise EmulatorError("api_mode must be 1 or 2")
        np_ = max_payload if max_payload is not None else self.config.max_payload
        if not 1 <= np_ <= 1500:
            raise EmulatorError("max_payload must be in [1, 1500]")
        with self._lock:
            if self._stopped:
                raise EmulatorError("the emulator has been stopped")
            if name in self._nodes:
                raise EmulatorError(f"a node named {name!r} already exists")
            if addr in self._by_addr or addr.is_broadcast:
                raise EmulatorError(f"address {addr} is already in use")
            module = VirtualModule(
                addr,
                name,
                max_payload=np_,
                api_mode=mode,
                hardware_version=self.config.hardware_version,
                firmware_version=self.config.firmware_version,
                overrides={
                    "RR": self.config.mac_retries,
                    "MR": self.config.mesh_retries,
                    "NH": self.config.max_hops,
                    "MT": self.config.broadcast_transmissions,
                },
            )
            node = _Node(name, addr, pos, module, random.Random(f"{self.seed}/{addr}"))
            module.dynamic["DB"] = node.rssi
            for key in node.stats:
                module.dynamic[key] = functools.partial(node.stat, key)
            link_path = self.link_dir / name if self.link_dir is not None else None
            if link_path is not None and (link_path.exists() or link_path.is_symlink()):
                raise EmulatorError(f"refusing to overwrite existing file {link_path}")
            self._open_pty(node, link_path)
            self._nodes[name] = node
            self._by_addr[addr] = node
            self._changed()
            _log.info("node %s %s at %s on %s", name, addr, pos, node.info().port)
            return node.info()

    def remove_node(self, name: str) -> None:
        """Take a module out of the mesh for good (its pty and symlink disappear)."""
        with self._lock:
            node = self._node(name)
            self._close_pty(node)
            del self._nodes[name]
            del self._by_addr[node.address]
            for other in self._nodes.values():
                self._forget_routes_through(other, node)
            self._changed()

    def unplug(self, name: str) -> None:
        """Pull the module's USB cable: its pty (and symlink) vanish and the radio is off."""
        with self._lock:
            node = self._node(name)
            if node.master is None:
                return
            self._close_pty(node)
            node.powered = False
            for other in self._nodes.values():
                self._forget_routes_through(other, node)
            self._changed()
            _log.info("node %s unplugged", name)

    def replug(self, name: str) -> NodeInfo:
        """Plug the module back in: a new pty (same symlink path), the radio on again."""
        with self._lock:
            node = self._node(name)
            if node.master is not None:
                return node.info()
            if self._stopped:
                raise EmulatorError("the emulator has been stopped")
            link_path = self.link_dir / name if self.link_dir is not None else None
            if link_path is not None and (link_path.exists() or link_path.is_symlink()):
                raise EmulatorError(f"refusing to overwrite existing file {link_path}")
            self._open_pty(node, link_path)
            node.powered = True
            node.routes.clear()
            node.busy_until = 0.0
            node.module._pending.clear()
            node.parser = FrameParser(node.module.api_mode)
            self._changed()
            _log.info("node %s re-plugged on %s", name, node.device)
            return node.info()

    def move(self, name: str, position: Iterable[float]) -> None:
        """Move a module (metres); routes over links now out of range break when next used."""
        pos = _position(position)
        with self._lock:
            self._node(name).position = pos

    def position(self, name: str) -> Position:
        with self._lock:
            return self._node(name).position

    def node(self, name: str) -> NodeInfo:
        with self._lock:
            return self._node(name).info()

    def nodes(self) -> list[NodeInfo]:
        with self._lock:
            return [n.info() for n in self._nodes.values()]

    def reset_routes(self) -> None:
        """Forget every cached route (as ``ATNR`` on every module)."""
        with self._lock:
            for node in self._nodes.values():
                node.routes.clear()

    def route(self, source: str, dest: str) -> list[str] | None:
        """The route a discovery from ``source`` to ``dest`` would find now, or None."""
        with self._lock:
            src, dst = self._node(source), self._node(dest)
            path = self._discover(src, dst, src.module.get("NH"))
            return [n.name for n in path] if path else None

    def expected_loss(self, source: str, dest: str) -> float:
        """Probability the link model loses a unicast from ``source`` to ``dest`` right now.

        Uses the best route (what a fresh discovery finds) and the source's RR and MR.
        """
        with self._lock:
            src, dst = self._node(source), self._node(dest)
            path = self._discover(src, dst, src.module.get("NH"))
            if not path:
                return 1.0
            hops = [distance(a.position, b.position) for a, b in itertools.pairwise(path)]
            return self.config.link.unicast_loss(hops, src.module.get("RR"), src.module.get("MR"))

    def pending(self) -> int:
        """Frames scheduled for hosts but not yet written (0 when the mesh is quiet)."""
        with self._lock:
            return len(self._timers)

    def counters(self) -> MeshCounters:
        """A snapshot (deep copy) of every counter."""
        with self._lock:
            nodes = {}
            for name, node in self._nodes.items():
                c = NodeCounters(**asdict(node.counters))
                c.garbage_bytes = node.parser.stats.discarded_bytes
                c.bad_frames = node.parser.stats.bad_checksum + node.parser.stats.bad_length
                nodes[name] = c
            links = {k: LinkCounters(**asdict(v)) for k, v in self._links.items()}
            flows = {k: FlowCounters(**asdict(v)) for k, v in self._flows.items()}
            return MeshCounters(nodes, links, flows)

    def reset_counters(self) -> None:
        with self._lock:
            for node in self._nodes.values():
                node.counters = NodeCounters()
                node.parser.stats = ParserStats()
            self._links.clear()
            self._flows.clear()

    def start(self) -> MeshEmulator:
        """Start the emulator thread (idempotent)."""
        with self._lock:
            if self._stopped:
                raise EmulatorError("the emulator has been stopped; create a new one")
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="mesh-emulator", daemon=True)
                self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread, close every pty and remove every symlink (idempotent)."""
        with self._lock:
            if self._stopped:
                return
            self._stopping = True
            self._wake()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=5.0)
        with self._lock:
            for node in self._nodes.values():
                self._close_pty(node)
            self._stopped = True
            for fd in (self._wake_r, self._wake_w):
                with contextlib.suppress(OSError):
                    os.close(fd)
        _log.info("mesh emulator stopped")

    close = stop

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive() and not self._stopping

    def __enter__(self) -> MeshEmulator:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # ======================================================================================
    # Pseudo-terminals
    # ======================================================================================
    def _node(self, name: str) -> _Node:
        try:
            return self._nodes[name]
        except KeyError:
            raise EmulatorError(f"no node named {name!r}") from None

    def _open_pty(self, node: _Node, link_path: Path | None) -> None:
        try:
            master, slave = os.openpty()
        except OSError as exc:
            raise EmulatorError(f"cannot create a pseudo-terminal: {exc}") from exc
        try:
            tty.setraw(slave)  # no echo, no CR/LF or XON/XOFF processing, until a host sets its own
            device = os.ttyname(slave)
            os.set_blocking(master, False)
            fcntl.fcntl(master, fcntl.F_SETFD, fcntl.FD_CLOEXEC)
            if link_path is not None:
                os.symlink(device, link_path)
        except FileExistsError as exc:
            os.close(master)
            raise EmulatorError(f"refusing to overwrite existing file {link_path}") from exc
        except OSError as exc:
            os.close(master)
            raise EmulatorError(f"cannot set up a pseudo-terminal: {exc}") from exc
        finally:
            os.close(slave)
        node.master = master
        node.device = device
        node.link_path = link_path
        node.host_present = False
        node.outbuf.clear()
        self._by_fd[master] = node

    def _close_pty(self, node: _Node) -> None:
        if node.master is not None:
            self._by_fd.pop(node.master, None)
            with contextlib.suppress(OSError):
                os.close(node.master)
            node.master = None
        if node.link_path is not None:
            with contextlib.suppress(OSError):
                if os.readlink(node.link_path) == node.device:
                    os.unlink(node.link_path)
        node.host_present = False
        node.outbuf.clear()

    def _changed(self) -> None:
        self._dirty = True
        self._wake()

    def _wake(self) -> None:
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"\0")

    # ======================================================================================
    # Event loop
    # ======================================================================================
    def _run(self) -> None:
        try:
            self._loop()
        except Exception:
            _log.exception("mesh emulator thread crashed")
            raise

    def _loop(self) -> None:
        while True:
            with self._lock:
                if self._stopping:
                    return
                if self._dirty:
                    self._rebuild_poll()
                now = time.monotonic()
                timeout = 1.0
                if self._timers:
                    timeout = min(timeout, max(0.0, self._timers[0][0] - now))
                if any(n.master is not None and not n.host_present for n in self._nodes.values()):
                    timeout = min(timeout, max(0.0, self._next_host_check - now))
                poller = self._poll
            events = poller.poll(timeout * 1000.0)
            with self._lock:
                if self._stopping:
                    return
                for fd, mask in events:
                    if fd == self._wake_r:
                        with contextlib.suppress(OSError):
                            os.read(self._wake_r, 4096)
                        continue
                    node = self._by_fd.get(fd)
                    if node is None or not node.host_present:
                        continue
                    if mask & (select.POLLIN | select.POLLHUP | select.POLLERR):
                        self._read_host(node)
                    if node.host_present and mask & select.POLLOUT:
                        self._flush(node)
                now = time.monotonic()
                while self._timers and self._timers[0][0] <= now:
                    _, _, fn, args = heapq.heappop(self._timers)
                    try:
                        fn(*args)
                    except Exception:
                        _log.exception("mesh emulator event %r failed", fn)
                if now >= self._next_host_check:
                    self._check_hosts()
                    self._next_host_check = now + _HOST_CHECK_S

    def _rebuild_poll(self) -> None:
        poller = select.poll()
        poller.register(self._wake_r, select.POLLIN)
        for node in self._nodes.values():
            if node.master is not None and node.host_present:
                poller.register(node.master, self._mask(node))
        self._poll = poller
        self._dirty = False

    @staticmethod
    def _mask(node: _Node) -> int:
        return select.POLLIN | (select.POLLOUT if node.outbuf else 0)

    def _check_hosts(self) -> None:
        """A master without a host reports POLLHUP; once it stops, a host has opened the pty."""
        waiting = [n for n in self._nodes.values() if n.master is not None and not n.host_present]
        if not waiting:
            return
        probe = select.poll()
        for node in waiting:
            assert node.master is not None
            probe.register(node.master, select.POLLIN)
        hung = {fd for fd, mask in probe.poll(0) if mask & select.POLLHUP}
        for node in waiting:
            if node.master not in hung:
                node.host_present = True
                node.parser.reset()
                self._dirty = True
                _log.debug("host connected to %s", node.name)
                self._read_host(node)

    def _host_gone(self, node: _Node) -> None:
        if node.host_present:
            _log.debug("host disconnected from %s", node.name)
        node.host_present = False
        node.outbuf.clear()
        node.parser.reset()
        self._dirty = True

    def _read_host(self, node: _Node) -> None:
        assert node.master is not None
        while True:
            try:
                data = os.read(node.master, 65536)
            except BlockingIOError:
                return
            except OSError as exc:
                if exc.errno == errno.EIO:
                    self._host_gone(node)
                    return
                raise
            if not data:
                self._host_gone(node)
                return
            for frame in node.parser.feed(data):
                node.counters.frames_in += 1
                try:
                    self._handle_frame(node, frame)
                except Exception:
                    _log.exception("node %s: failed to handle frame %s", node.name, frame.hex())
            if len(data) < 65536:
                return

    def _write_frame(self, node: _Node, frame_data: bytes, api_mode: int | None = None) -> bool:
        """Send one frame to the node's host; False (and counted) if it had to be dropped."""
        if node.master is None or not node.host_present:
            node.counters.host_drops += 1
            return False
        raw = encode_frame(frame_data, api_mode or node.module.api_mode)
        if node.outbuf:
            if len(node.outbuf) + len(raw) > self.config.host_buffer_bytes:
                node.counters.host_drops += 1
                return False
            node.outbuf += raw
            node.counters.frames_out += 1
            return True
        try:
            written = os.write(node.master, raw)
        except BlockingIOError:
            written = 0
        except OSError as exc:
            if exc.errno == errno.EIO:
                self._host_gone(node)
                node.counters.host_drops += 1
                return False
            raise
        node.counters.frames_out += 1
        if written < len(raw):
            node.outbuf += raw[written:]
            with contextlib.suppress(KeyError, ValueError):
                self._poll.modify(node.master, self._mask(node))
        return True

    def _flush(self, node: _Node) -> None:
        assert node.master is not None
        try:
            written = os.write(node.master, node.outbuf)
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno == errno.EIO:
                self._host_gone(node)
                return
            raise
        del node.outbuf[:written]
        if not node.outbuf:
            with contextlib.suppress(KeyError, ValueError):
                self._poll.modify(node.master, self._mask(node))

    # ======================================================================================
    # Time
    # ======================================================================================
    def _model_now(self) -> float:
        return (time.monotonic() - self._t0) * self.config.time_scale

    def _at(self, model_time: float, fn: Callable[..., object], *args: Any) -> None:
        """Run ``fn(*args)`` at modelled time ``model_time``, never sooner than the floor."""
        wall = self._t0 + model_time / self.config.time_scale
        wall = max(wall, self._frame_wall + self._floor)
        heapq.heappush(self._timers, (wall, next(self._seq), fn, args))

    _frame_wall = 0.0
    _floor = 0.002

    # ======================================================================================
    # Frames from the host
    # ======================================================================================
    def _handle_frame(self, node: _Node, data: bytes) -> None:
        self._frame_wall = time.monotonic()
        self._floor = self.config.min_latency_s
        now = self._model_now()
        ftype = data[0]
        if ftype in (FRAME_AT, FRAME_AT_QUEUE):
            self._floor = max(self.config.at_latency_s, self.config.min_latency_s)
            self._handle_at(node, data, now)
        elif ftype == TX_REQUEST and len(data) >= 14:
            dest = Address(data[2:10])
            self._transmit(node, data[1], dest, data[14:], data[12], data[13], now, None)
        elif ftype == EXPLICIT_TX_REQUEST and len(data) >= 20:
            dest = Address(data[2:10])
            explicit = bytes(data[12:18])  # src ep, dst ep, cluster, profile
            self._transmit(node, data[1], dest, data[20:], data[18], data[19], now, explicit)
        elif ftype == REMOTE_AT_REQUEST and len(data) >= 15:
            self._remote_at(node, data, now)
        else:
            node.counters.unknown_frames += 1
            _log.debug("node %s: ignoring frame type 0x%02X", node.name, ftype)

    def _handle_at(self, node: _Node, data: bytes, now: float) -> None:
        node.counters.at_commands += 1
        old_mode = node.module.api_mode
        response, result = node.module.handle_frame(data)
        t = now + self.config.processing_s
        if response is not None:
            self._at(t, self._write_frame, node, response, old_mode)
        for effect in result.effects:
            if effect == "api_mode":
                node.parser.api_mode = node.module.api_mode
            elif effect == "reset":
                self._at(t + 0.1, self._modem_reset, node)
            elif effect == "network_reset":
                node.routes.clear()
            elif effect.startswith("reset_counter:"):
                node.stats[effect.split(":", 1)[1]] = 0
            elif effect == "node_discovery":
                self._node_discovery(node, data[1], result.argument, t)
            elif effect == "destination_node":
                self._destination_node(node, data[1], result.argument, t)

    def _modem_reset(self, node: _Node) -> None:
        node.routes.clear()
        node.module._pending.clear()
        self._write_frame(node, bytes((MODEM_STATUS, 0x01)))  # watchdog timer reset

    # ======================================================================================
    # Radio simulation
    # ======================================================================================
    def _link(self, a: _Node, b: _Node) -> LinkCounters:
        key = (a.name, b.name)
        counters = self._links.get(key)
        if counters is None:
            counters = self._links[key] = LinkCounters()
        return counters

    def _flow(self, a: _Node, dest: str) -> FlowCounters:
        key = (a.name, dest)
        counters = self._flows.get(key)
        if counters is None:
            counters = self._flows[key] = FlowCounters()
        return counters

    def _status(
        self, node: _Node, frame_id: int, retries: int, status: int, discovery: int
    ) -> None:
        node.counters.tx_status[status] = node.counters.tx_status.get(status, 0) + 1
        if frame_id:
            self._write_frame(
                node,
                bytes((TX_STATUS, frame_id, 0xFF, 0xFE, min(retries, 0xFF), status, discovery)),
            )

    def _discover(self, src: _Node, dst: _Node, max_hops: int) -> list[_Node] | None:
        """Best route (max delivery probability, Dijkstra) over powered nodes, <= max_hops."""
        if not (src.powered and dst.powered):
            return None
        link = self.config.link
        rr = src.module.get("RR")
        nodes = [n for n in self._nodes.values() if n.powered]
        best: dict[str, tuple[float, int]] = {src.name: (0.0, 0)}
        prev: dict[str, _Node] = {}
        heap: list[tuple[float, int, int, _Node]] = [(0.0, 0, 0, src)]
        order = itertools.count(1)
        done: set[str] = set()
        while heap:
            cost, hops, _, node = heapq.heappop(heap)
            if node.name in done:
                continue
            done.add(node.name)
            if node is dst:
                break
            if hops >= max_hops:
                continue
            for other in nodes:
                if other.name in done:
                    continue
                c = link.link_cost(distance(node.position, other.position), rr)
                if math.isinf(c):
                    continue
                total = cost + c
                if total < best.get(other.name, (math.inf, 0))[0]:
                    best[other.name] = (total, hops + 1)
                    prev[other.name] = node
                    heapq.heappush(heap, (total, hops + 1, next(order), other))
        if dst.name not in done:
            return None
        path = [dst]
        while path[-1] is not src:
            path.append(prev[path[-1].name])
        path.reverse()
        return path

    def _discovery_time(self, route: list[_Node]) -> float:
        link = self.config.link
        per_hop = link.hop_delay_s + link.airtime(_DISCOVERY_FRAME_BYTES)
        return link.route_discovery_s + 2 * (len(route) - 1) * per_hop

    def _network_ack_timeout(self, route: list[_Node]) -> float:
        link = self.config.link
        return 0.05 + 2 * (len(route) - 1) * (
            link.hop_delay_s + link.hop_jitter_s + link.airtime(64)
        )

    @staticmethod
    def _forget_routes_through(node: _Node, gone: _Node) -> None:
        for dest in [d for d, r in node.routes.items() if gone in r]:
            del node.routes[dest]

    def _traverse(
        self,
        route: list[_Node],
        nbytes: int,
        t: float,
        rng: random.Random,
        mac_retries: int,
        *,
        slow_fade: bool = True,
    ) -> tuple[bool, float, int, float]:
        """Send one packet hop by hop along ``route`` starting at modelled time ``t``.

        ``slow_fade=False`` for a reply that follows a packet which just crossed the same
        hops (network ACK, remote AT response): the shadowing that let the packet through
        still holds, so only fast fading (per-attempt errors) can stop the reply.

        Returns (delivered, time it arrived or was given up, MAC retries on the first hop,
        distance of the last hop crossed).
        """
        link = self.config.link
        air = link.airtime(nbytes)
        ack = link.mac_ack_time()
        first_retries = 0
        last_d = 0.0
        for index, (a, b) in enumerate(itertools.pairwise(route)):
            d = distance(a.position, b.position)
            counters = self._link(a, b)
            reachable = a.powered and b.powered and link.in_range(d)
            faded = not reachable or (slow_fade and rng.random() < link.fade_probability(d))
            error = link.attempt_error(d) if reachable else 1.0
            if index and a.busy_until - t > self.config.tx_queue_s:
                a.counters.queue_drops += 1  # a relay with a full queue drops the packet
                return False, t, first_retries, last_d
            tt = max(t, a.busy_until)
            success = False
            attempts = 0
            for attempt in range(mac_retries + 1):
                if attempt:
                    tt += rng.random() * link.retry_backoff_s
                tt += air
                attempts += 1
                if not faded and rng.random() >= error:
                    tt += ack
                    success = True
                    break
                tt += link.mac_ack_timeout_s
            a.busy_until = tt
            a.stats["UA"] += 1
            a.stats["BC"] += attempts * (nbytes + link.frame_overhead_bytes)
            counters.transmissions += attempts
            if index == 0:
                first_retries = attempts - 1
            if not success:
                counters.failures += 1
                if faded and reachable:
                    counters.fades += 1
                a.stats["EA"] += 1
                a.stats["TR"] += 1
                return False, tt, first_retries, last_d
            counters.acked += 1
            counters.frames += 1
            counters.bytes += nbytes
            if index:
                a.counters.relayed += 1
            last_d = d
            t = tt + link.hop_delay_s + rng.random() * link.hop_jitter_s
        return True, t, first_retries, last_d

    def _transmit(
        self,
        src: _Node,
        frame_id: int,
        dest: Address,
        payload: bytes,
        radius: int,
        options: int,
        now: float,
        explicit: bytes | None,
    ) -> None:
        src.counters.tx_requests += 1
        t = now + self.config.processing_s
        payload = bytes(payload)
        if len(payload) > src.module.get("NP"):
            self._at(t, self._status, src, frame_id, 0, ST_PAYLOAD_TOO_LARGE, 0)
            return
        method = options & METHOD_MASK or src.module.get("TO") & METHOD_MASK or METHOD_DIGIMESH
        if dest == BROADCAST:
            self._broadcast(src, frame_id, payload, radius, method, t, explicit)
            return
        if dest == src.address:
            self._at(t, self._status, src, frame_id, 0, ST_SELF_ADDRESSED, 0)
            return
        dst = self._by_addr.get(dest)
        flow = self._flow(src, dst.name if dst is not None else str(dest))
        flow.sent += 1
        rng = src.rng
        rr = 0 if options & OPT_DISABLE_ACK else src.module.get("RR")
        if src.busy_until - t > self.config.tx_queue_s:
            src.counters.queue_drops += 1
            flow.lost += 1 if dst is not None else 0
            self._at(t, self._status, src, frame_id, 0, ST_RESOURCE_ERROR, 0)
            return
        t = max(t, src.busy_until)
        rx_options = RX_ACKED | method
        delivered = 0

        def deliver(at: float, last_d: float) -> None:
            nonlocal delivered
            assert dst is not None
            delivered += 1
            self._at(
                at,
                self._deliver,
                dst,
                src.address,
                payload,
                rx_options,
                explicit,
                last_d,
                delivered > 1,
            )

        if method == METHOD_POINT_MULTIPOINT:
            # One hop, no mesh: the MAC ACK is the delivery confirmation.
            if dst is None:
                link = self.config.link
                per_attempt = link.airtime(len(payload)) + link.mac_ack_timeout_s
                t_end = t + (rr + 1) * per_attempt
                src.busy_until = t_end
                ok, retries, last_d = False, rr, 0.0
            else:
                ok, t_end, retries, last_d = self._traverse([src, dst], len(payload), t, rng, rr)
            flow.mac_retries += retries
            if ok:
                deliver(t_end, last_d)
                flow.delivered += 1
            elif dst is not None:
                flow.lost += 1
            p2mp = ST_SUCCESS if ok or options & OPT_DISABLE_ACK else ST_MAC_ACK_FAILURE
            self._at(t_end, self._status, src, frame_id, retries, p2mp, 0)
            return

        nh = radius or src.module.get("NH")
        discovery = 0
        status: int | None = None
        found_route = False
        retries_total = 0
        for _attempt in range(src.module.get("MR") + 1):
            route = src.routes.get(dest)
            if route is None or any(n.name not in self._nodes or not n.powered for n in route):
                discovery = 0x02
                route = self._discover(src, dst, nh) if dst is not None else None
                if route is None:
                    t += self.config.link.route_discovery_timeout_s
                    continue
                t += self._discovery_time(route)
                src.routes[dest] = route
            found_route = True
            ok, t_arr, retries, last_d = self._traverse(route, len(payload), t, rng, rr)
            retries_total += retries
            if ok:
                deliver(t_arr, last_d)
                if options & OPT_DISABLE_ACK:
                    status, t = ST_SUCCESS, t_arr
                    break
                assert dst is not None
                back = route[::-1]
                ack_ok, t_ack, _, _ = self._traverse(
                    back, _NETWORK_ACK_BYTES, t_arr, rng, dst.module.get("RR"), slow_fade=False
                )
                if ack_ok:
                    status, t = ST_SUCCESS, t_ack
                    break
                t = t_arr + self._network_ack_timeout(route)
            else:
                t = t_arr + self._network_ack_timeout(route)
                if options & OPT_DISABLE_ACK:
                    status = ST_SUCCESS  # the sender cannot know
                    break
            src.routes.pop(dest, None)  # mesh retry: rediscover the route
        if status is None:
            status = ST_NETWORK_ACK_FAILURE if found_route else ST_ROUTE_NOT_FOUND
        flow.mac_retries += retries_total
        if dst is not None:
            if delivered:
                flow.delivered += 1
                flow.duplicates += delivered - 1
            else:
                flow.lost += 1
        self._at(t, self._status, src, frame_id, retries_total, status, discovery)

    def _broadcast(
        self,
        src: _Node,
        frame_id: int,
        payload: bytes,
        radius: int,
        method: int,
        t: float,
        explicit: bytes | None,
    ) -> None:
        """Flood: every node that hears the packet first repeats it, up to the hop limit."""
        src.counters.broadcasts += 1
        link = self.config.link
        rng = src.rng
        copies = src.module.get("MT") + 1
        limit = (
            1
            if method == METHOD_POINT_MULTIPOINT
            else (radius or src.module.get("BH") or src.module.get("NH"))
        )
        air = link.airtime(len(payload))
        nodes = [n for n in self._nodes.values() if n.powered]
        start = max(t, src.busy_until)
        best: dict[str, tuple[float, float]] = {src.name: (start, 0.0)}
        heap: list[tuple[float, int, int, _Node]] = [(start, 0, 0, src)]
        order = itertools.count(1)
        done: set[str] = set()
        status_time = start
        while heap:
            t_rx, hops, _, node = heapq.heappop(heap)
            if node.name in done:
                continue
            done.add(node.name)
            if hops >= limit:
                continue
            tt = max(t_rx, node.busy_until)
            copy_times = []
            for _ in range(copies):
                tt += rng.random() * link.broadcast_slot_s + air
                copy_times.append(tt)
            node.busy_until = tt
            node.stats["BC"] += copies * (len(payload) + link.frame_overhead_bytes)
            if node is src:
                status_time = tt
            elif hops:
                node.counters.relayed += 1
            for other in nodes:
                if other.name in done:
                    continue
                d = distance(node.position, other.position)
                if not link.in_range(d):
                    continue
                counters = self._link(node, other)
                counters.transmissions += copies
                if rng.random() < link.fade_probability(d):
                    counters.fades += 1
                    continue
                error = link.attempt_error(d)
                arrival = None
                for ct in copy_times:
                    if rng.random() >= error:
                        arrival = ct + link.hop_delay_s + rng.random() * link.hop_jitter_s
                        break
                if arrival is None:
                    continue
                counters.frames += 1
                counters.bytes += len(payload)
                if arrival < best.get(other.name, (math.inf, 0.0))[0]:
                    best[other.name] = (arrival, d)
                    heapq.heappush(heap, (arrival, hops + 1, next(order), other))
        options = RX_BROADCAST | method
        for name, (arrival, d) in best.items():
            if name != src.name:
                self._at(
                    arrival,
                    self._deliver,
                    self._nodes[name],
                    src.address,
                    payload,
                    options,
                    explicit,
                    d,
                    False,
                )
        self._at(status_time, self._status, src, frame_id, 0, ST_SUCCESS, 0)

    def _deliver(
        self,
        dst: _Node,
        source: Address,
        payload: bytes,
        options: int,
        explicit: bytes | None,
        last_d: float,
        duplicate: bool,
    ) -> None:
        if dst.name not in self._nodes or not dst.powered:
            return
        dst.last_rssi = min(0xFF, round(-self.config.link.rssi_dbm(last_d)))
        dst.stats["GD"] += 1
        if options & RX_BROADCAST:
            dst.counters.rx_broadcast += 1
        else:
            dst.counters.rx_unicast += 1
        if duplicate:
            dst.counters.rx_duplicates += 1
        if dst.module.get("AO") & 0x01:
            ep = explicit or bytes((0xE8, 0xE8, 0x00, 0x11, 0xC1, 0x05))
            frame = bytes((EXPLICIT_RX,)) + source.packed + b"\xff\xfe" + ep + bytes((options,))
        else:
            frame = bytes((RX_PACKET,)) + source.packed + b"\xff\xfe" + bytes((options,))
        self._write_frame(dst, frame + payload)

    # -- remote AT, node discovery ------------------------------------------------------------
    def _remote_at(self, src: _Node, data: bytes, now: float) -> None:
        frame_id = data[1]
        dest = Address(data[2:10])
        options = data[12]
        command = data[13:15]
        parameter = bytes(data[15:])
        t = max(now + self.config.processing_s, src.busy_until)
        dst = self._by_addr.get(dest)
        route = self._discover(src, dst, src.module.get("NH")) if dst is not None else None
        status, value = AT_TX_FAILURE, b""
        if dst is not None and route is not None:
            rng = src.rng
            rr = src.module.get("RR")
            ok, t_arr, _, _ = self._traverse(route, 4 + len(parameter), t, rng, rr)
            if ok:
                try:
                    name = command.decode("ascii").upper()
                except UnicodeDecodeError:
                    name = "??"
                result = dst.module.execute(name, parameter, queued=not options & 0x02)
                if "api_mode" in result.effects:
                    dst.parser.api_mode = dst.module.api_mode
                back_ok, t_back, _, _ = self._traverse(
                    route[::-1],
                    4 + len(result.value),
                    t_arr,
                    rng,
                    dst.module.get("RR"),
                    slow_fade=False,
                )
                if back_ok:
                    status, value, t = result.status, result.value, t_back
                else:
                    t = t_arr + self._network_ack_timeout(route) * 4
            else:
                t = t_arr + self._network_ack_timeout(route) * 4
        else:
            t += self.config.link.route_discovery_timeout_s
        if frame_id:
            frame = (
                bytes((REMOTE_AT_RESPONSE, frame_id))
                + dest.packed
                + b"\xff\xfe"
                + command
                + bytes((status,))
                + value
            )
            self._at(t, self._write_frame, src, frame)

    def _reachable(self, src: _Node) -> list[tuple[_Node, list[_Node]]]:
        found = []
        for other in self._nodes.values():
            if other is src or not other.powered:
                continue
            route = self._discover(src, other, src.module.get("NH"))
            if route is not None:
                found.append((other, route))
        return found

    def _node_discovery(self, src: _Node, frame_id: int, argument: bytes, t: float) -> None:
        """ATND: every reachable node answers at a random time within NT (x 100 ms)."""
        window = src.module.get("NT") * 0.1
        wanted = argument.decode("ascii", errors="replace") if argument else None
        rng = src.rng
        link = self.config.link
        for other, route in self._reachable(src):
            if wanted is not None and other.module.node_id != wanted:
                continue
            hops = [distance(a.position, b.position) for a, b in itertools.pairwise(route)]
            if rng.random() > link.route_delivery(hops, src.module.get("RR")) ** 2:
                continue
            data = b"\xff\xfe" + other.address.packed + other.module.node_id.encode("ascii") + b"\0"
            data += b"\xff\xfe" + bytes((0x01, 0x00)) + b"\xc1\x05" + b"\x10\x1e"
            no = src.module.get("NO")
            if no & 0x01:
                data += other.module.get("DD").to_bytes(4, "big")
            if no & 0x04:
                data += bytes((min(0xFF, round(-link.rssi_dbm(hops[-1]))),))
            if frame_id:
                frame = bytes((FRAME_AT_RESPONSE, frame_id)) + b"ND" + bytes((AT_OK,)) + data
                self._at(t + rng.uniform(0.05, max(0.05, window)), self._write_frame, src, frame)
        if frame_id:
            frame = bytes((FRAME_AT_RESPONSE, frame_id)) + b"ND" + bytes((AT_OK,))
            self._at(t + window + 0.01, self._write_frame, src, frame)

    def _destination_node(self, src: _Node, frame_id: int, argument: bytes, t: float) -> None:
        """ATDN: resolve a node identifier to its address (and set DH/DL to it)."""
        wanted = argument.decode("ascii", errors="replace")
        for other, route in self._reachable(src):
            if other.module.node_id == wanted:
                src.module.set_value("DH", other.address.high)
                src.module.set_value("DL", other.address.low)
                value = b"\xff\xfe" + other.address.packed
                frame = bytes((FRAME_AT_RESPONSE, frame_id)) + b"DN" + bytes((AT_OK,)) + value
                self._at(t + self._discovery_time(route), self._write_frame, src, frame)
                return
        frame = bytes((FRAME_AT_RESPONSE, frame_id)) + b"DN" + bytes((AT_ERROR,))
        self._at(t + self.config.link.route_discovery_timeout_s, self._write_frame, src, frame)
