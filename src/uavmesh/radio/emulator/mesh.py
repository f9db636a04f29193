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

Layout: :mod:`.config` and :mod:`.counters` (what callers see), :mod:`.ptyhost` (the
pseudo-terminals), :mod:`.routing` (pure route finding), :mod:`.airtime` (when each radio is
on the air), :mod:`.delivery` and :mod:`.netcommands` (the radio simulation); this module ties
them to one thread and a timer heap.

Randomness: each module draws from its own generator seeded from ``(seed, address)``, so the
outcome of a node's transmissions depends only on the seed and on what that node sends, not
on how threads interleave.
"""

from __future__ import annotations

import functools
import heapq
import itertools
import logging
import os
import random
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol

from uavmesh.radio.address import Address
from uavmesh.radio.emulator.api import (
    EXPLICIT_TX_REQUEST,
    MODEM_STATUS,
    REMOTE_AT_REQUEST,
    TX_REQUEST,
)
from uavmesh.radio.emulator.config import EmulatorConfig, NodeInfo
from uavmesh.radio.emulator.counters import (
    FlowCounters,
    LinkCounters,
    MeshCounters,
    NodeCounters,
)
from uavmesh.radio.emulator.delivery import RadioSimulation
from uavmesh.radio.emulator.model import Position
from uavmesh.radio.emulator.module import FRAME_AT, FRAME_AT_QUEUE, VirtualModule
from uavmesh.radio.emulator.netcommands import NetworkCommands
from uavmesh.radio.emulator.node import MeshNode, parse_position
from uavmesh.radio.emulator.ptyhost import PtyHost
from uavmesh.radio.emulator.routing import forget_routes_through, hop_distances
from uavmesh.radio.errors import EmulatorError
from uavmesh.radio.frames import FrameParser, ParserStats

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

_NAME_OK = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_.-")
_HOST_CHECK_S = 0.01  # how often masters without a host are checked for a new host


class Timebase(Protocol):
    """A simulated clock the emulator can follow (``uavmesh.uav.ScaledClock`` is one)."""

    def now(self) -> float: ...

    def monotonic_at(self, t: float) -> float:
        """The ``time.monotonic()`` reading at which the clock reads ``t``."""
        ...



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
        self._nodes: dict[str, MeshNode] = {}
        self._by_addr: dict[Address, MeshNode] = {}
        self._timers: list[tuple[float, int, Callable[..., object], tuple[Any, ...]]] = []
        self._seq = itertools.count()
        self._t0 = time.monotonic()
        self._frame_wall = 0.0  # wall time of the host frame being handled
        self._floor = self.config.min_latency_s  # least wall time before its replies
        self._timebase: Timebase | None = None
        self._timebase0 = 0.0
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._stopped = False
        self._host = PtyHost(self.config.host_buffer_bytes, self._handle_frame)
        self._sim = RadioSimulation(
            self.config, self._nodes, self._by_addr, self._at, self._host.write_frame
        )
        self._commands = NetworkCommands(self._sim)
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
        pos = parse_position(position)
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
            node = MeshNode(name, addr, pos, module, random.Random(f"{self.seed}/{addr}"))
            module.dynamic["DB"] = node.rssi
            for key in node.stats:
                module.dynamic[key] = functools.partial(node.stat, key)
            link_path = self.link_dir / name if self.link_dir is not None else None
            if link_path is not None and (link_path.exists() or link_path.is_symlink()):
                raise EmulatorError(f"refusing to overwrite existing file {link_path}")
            self._host.open(node, link_path)
            self._nodes[name] = node
            self._by_addr[addr] = node
            self._host.changed()
            _log.info("node %s %s at %s on %s", name, addr, pos, node.info().port)
            return node.info()

    def remove_node(self, name: str) -> None:
        """Take a module out of the mesh for good (its pty and symlink disappear)."""
        with self._lock:
            node = self._node(name)
            self._host.close(node)
            del self._nodes[name]
            del self._by_addr[node.address]
            for other in self._nodes.values():
                forget_routes_through(other.routes, node)
            self._host.changed()

    def unplug(self, name: str) -> None:
        """Pull the module's USB cable: its pty (and symlink) vanish and the radio is off."""
        with self._lock:
            node = self._node(name)
            if node.master is None:
                return
            self._host.close(node)
            node.powered = False
            for other in self._nodes.values():
                forget_routes_through(other.routes, node)
            self._host.changed()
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
            self._host.open(node, link_path)
            node.powered = True
            node.reset_radio()
            node.air.clear()
            node.parser = FrameParser(node.module.api_mode)
            self._host.changed()
            _log.info("node %s re-plugged on %s", name, node.device)
            return node.info()

    def move(self, name: str, position: Iterable[float]) -> None:
        """Move a module (metres); routes over links now out of range break when next used."""
        pos = parse_position(position)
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
            path = self._sim.discover(src, dst, src.module.get("NH"))
            return [n.name for n in path] if path else None

    def expected_loss(self, source: str, dest: str) -> float:
        """Probability the link model loses a unicast from ``source`` to ``dest`` right now.

        Uses the best route (what a fresh discovery finds) and the source's RR and MR.
        """
        with self._lock:
            src, dst = self._node(source), self._node(dest)
            path = self._sim.discover(src, dst, src.module.get("NH"))
            if not path:
                return 1.0
            hops = hop_distances(path)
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
            links = {k: LinkCounters(**asdict(v)) for k, v in self._sim.links.items()}
            flows = {k: FlowCounters(**asdict(v)) for k, v in self._sim.flows.items()}
            return MeshCounters(nodes, links, flows)

    def reset_counters(self) -> None:
        with self._lock:
            for node in self._nodes.values():
                node.counters = NodeCounters()
                node.parser.stats = ParserStats()
            self._sim.links.clear()
            self._sim.flows.clear()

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
            self._host.wake()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=5.0)
        with self._lock:
            for node in self._nodes.values():
                self._host.close(node)
            self._stopped = True
            self._host.shutdown()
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
    # Event loop
    # ======================================================================================
    def _node(self, name: str) -> MeshNode:
        try:
            return self._nodes[name]
        except KeyError:
            raise EmulatorError(f"no node named {name!r}") from None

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
                poller = self._host.poller(self._nodes.values())
                timeout = self._poll_timeout(time.monotonic())
            events = poller.poll(timeout * 1000.0)
            with self._lock:
                if self._stopping:
                    return
                self._host.handle_events(events)
                now = time.monotonic()
                self._run_timers(now)
                if now >= self._next_host_check:
                    self._host.check_hosts(self._nodes.values())
                    self._next_host_check = now + _HOST_CHECK_S

    def _poll_timeout(self, now: float) -> float:
        timeout = 1.0
        if self._timers:
            timeout = min(timeout, max(0.0, self._timers[0][0] - now))
        if self._host.waiting_for_host(self._nodes.values()):
            timeout = min(timeout, max(0.0, self._next_host_check - now))
        return timeout

    def _run_timers(self, now: float) -> None:
        while self._timers and self._timers[0][0] <= now:
            _, _, fn, args = heapq.heappop(self._timers)
            try:
                fn(*args)
            except Exception:
                _log.exception("mesh emulator event %r failed", fn)

    # ======================================================================================
    # Time
    # ======================================================================================
    def follow_clock(self, clock: Timebase) -> None:
        """From now on modelled time runs with ``clock`` (a simulation whose rate changes as
        it runs) instead of ``time_scale``; modelled time stays continuous."""
        with self._lock:
            model_now = self._model_now()
            self._timebase = clock
            self._timebase0 = clock.now() - model_now

    def _model_now(self) -> float:
        if self._timebase is not None:
            return self._timebase.now() - self._timebase0
        return (time.monotonic() - self._t0) * self.config.time_scale

    def _wall_at(self, model_time: float) -> float:
        if self._timebase is not None:
            return self._timebase.monotonic_at(self._timebase0 + model_time)
        return self._t0 + model_time / self.config.time_scale

    def _at(self, model_time: float, fn: Callable[..., object], *args: Any) -> None:
        """Run ``fn(*args)`` at modelled time ``model_time``, never sooner than the floor."""
        wall = self._wall_at(model_time)
        wall = max(wall, self._frame_wall + self._floor)
        heapq.heappush(self._timers, (wall, next(self._seq), fn, args))

    # ======================================================================================
    # Frames from the host
    # ======================================================================================
    def _handle_frame(self, node: MeshNode, data: bytes) -> None:
        self._frame_wall = time.monotonic()
        self._floor = self.config.min_latency_s
        now = self._model_now()
        ftype = data[0]
        if ftype in (FRAME_AT, FRAME_AT_QUEUE):
            self._floor = max(self.config.at_latency_s, self.config.min_latency_s)
            self._handle_at(node, data, now)
        elif ftype == TX_REQUEST and len(data) >= 14:
            dest = Address(data[2:10])
            self._sim.transmit(node, data[1], dest, data[14:], data[12], data[13], now, None)
        elif ftype == EXPLICIT_TX_REQUEST and len(data) >= 20:
            dest = Address(data[2:10])
            explicit = bytes(data[12:18])  # src ep, dst ep, cluster, profile
            self._sim.transmit(node, data[1], dest, data[20:], data[18], data[19], now, explicit)
        elif ftype == REMOTE_AT_REQUEST and len(data) >= 15:
            self._commands.remote_at(node, data, now)
        else:
            node.counters.unknown_frames += 1
            _log.debug("node %s: ignoring frame type 0x%02X", node.name, ftype)

    def _handle_at(self, node: MeshNode, data: bytes, now: float) -> None:
        node.counters.at_commands += 1
        old_mode = node.module.api_mode
        response, result = node.module.handle_frame(data)
        t = now + self.config.processing_s
        if response is not None:
            self._at(t, self._host.write_frame, node, response, old_mode)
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
                self._commands.node_discovery(node, data[1], result.argument, t)
            elif effect == "destination_node":
                self._commands.destination_node(node, data[1], result.argument, t)

    def _modem_reset(self, node: MeshNode) -> None:
        node.reset_radio()
        self._host.write_frame(node, bytes((MODEM_STATUS, 0x01)))  # watchdog timer reset
