"""Delivery over the emulated mesh: what happens to each frame a host hands its module.

:class:`RadioSimulation` plays a Transmit Request (unicast over routes with MAC and mesh
retries and network ACKs, point-to-multipoint, or a broadcast flood) through the
:class:`LinkModel`, and schedules the resulting Receive
Packet and Transmit Status frames at their modelled times (remote AT and discoveries:
:mod:`.netcommands`). It owns the link and
flow counters; the emulator calls it under its lock, from its one thread.
"""

from __future__ import annotations

import heapq
import itertools
import math
import random
from collections.abc import Callable
from typing import Any, Protocol

from uavmesh.radio.address import BROADCAST, Address
from uavmesh.radio.emulator.api import (
    EXPLICIT_RX,
    METHOD_DIGIMESH,
    METHOD_MASK,
    METHOD_POINT_MULTIPOINT,
    OPT_DISABLE_ACK,
    RX_ACKED,
    RX_BROADCAST,
    RX_PACKET,
    TX_STATUS,
)
from uavmesh.radio.emulator.config import EmulatorConfig
from uavmesh.radio.emulator.counters import FlowCounters, LinkCounters
from uavmesh.radio.emulator.model import distance
from uavmesh.radio.emulator.node import MeshNode
from uavmesh.radio.emulator.routing import (
    discover_route,
    discovery_time,
    network_ack_timeout,
)
from uavmesh.radio.transport import DeliveryStatus

__all__ = ["RadioSimulation", "Schedule"]

_NETWORK_ACK_BYTES = 4


class Schedule(Protocol):
    """Run ``fn(*args)`` at modelled time ``model_time`` (the emulator's timer heap)."""

    def __call__(self, model_time: float, fn: Callable[..., object], *args: Any) -> None: ...


class RadioSimulation:
    """The radio side of every node: routes, air time, retries, deliveries."""

    def __init__(
        self,
        config: EmulatorConfig,
        nodes: dict[str, MeshNode],
        by_addr: dict[Address, MeshNode],
        schedule: Schedule,
        write_frame: Callable[[MeshNode, bytes], bool],
    ) -> None:
        self.config = config
        self.nodes = nodes  # the emulator's tables, shared (not copied)
        self.by_addr = by_addr
        self.schedule = schedule
        self.write_frame = write_frame
        self.links: dict[tuple[str, str], LinkCounters] = {}
        self.flows: dict[tuple[str, str], FlowCounters] = {}

    def discover(self, src: MeshNode, dst: MeshNode, max_hops: int) -> list[MeshNode] | None:
        """The route a discovery from ``src`` to ``dst`` finds now (None: unreachable)."""
        return discover_route(
            src,
            dst,
            self.nodes.values(),
            self.config.link,
            max_hops=max_hops,
            mac_retries=src.module.get("RR"),
        )

    def _link(self, a: MeshNode, b: MeshNode) -> LinkCounters:
        key = (a.name, b.name)
        counters = self.links.get(key)
        if counters is None:
            counters = self.links[key] = LinkCounters()
        return counters

    def _flow(self, a: MeshNode, dest: str) -> FlowCounters:
        key = (a.name, dest)
        counters = self.flows.get(key)
        if counters is None:
            counters = self.flows[key] = FlowCounters()
        return counters

    def _status(
        self, node: MeshNode, frame_id: int, retries: int, status: DeliveryStatus, discovery: int
    ) -> None:
        code = int(status)
        node.counters.tx_status[code] = node.counters.tx_status.get(code, 0) + 1
        if frame_id:
            self.write_frame(
                node,
                bytes((TX_STATUS, frame_id, 0xFF, 0xFE, min(retries, 0xFF), status, discovery)),
            )


    def traverse(
        self,
        route: list[MeshNode],
        nbytes: int,
        t: float,
        rng: random.Random,
        mac_retries: int,
        *,
        reply: bool = False,
    ) -> tuple[bool, float, int, float]:
        """Send one packet hop by hop along ``route`` starting at modelled time ``t``.

        ``reply=True`` for a reply that follows a packet which just crossed the same hops
        (network ACK, remote AT response): the shadowing that let the packet through still
        holds, so only fast fading (per-attempt errors) can stop the reply; and each hop's
        firmware sends it after the packet on air, ahead of its queued packets, so no full
        queue drops it (:mod:`.airtime`). A packet takes the first free stretch of air long
        enough for its MAC attempts; ``t`` of a host's packet is after its earlier ones.

        Returns (delivered, time it arrived or was given up, MAC retries on the first hop,
        distance of the last hop crossed).
        """
        link = self.config.link
        air = link.airtime(nbytes)
        first_retries = 0
        last_d = 0.0
        for index, (a, b) in enumerate(itertools.pairwise(route)):
            d = distance(a.position, b.position)
            counters = self._link(a, b)
            reachable = a.powered and b.powered and link.in_range(d)
            faded = not reachable or (not reply and rng.random() < link.fade_probability(d))
            error = link.attempt_error(d) if reachable else 1.0
            if index and not reply and a.air.queued_more_than(t, self.config.tx_queue_s):
                a.counters.queue_drops += 1  # a relay with a full queue drops the packet
                return False, t, first_retries, last_d
            duration, attempts, success = self._attempts(rng, faded, error, mac_retries, air)
            # the callers start a host's packet after its earlier ones (air.host_until)
            start = a.air.reply_at(t) if reply else a.air.free_at(t, duration)
            tt = start + duration
            a.air.book(start, tt, host=index == 0 and not reply)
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

    def _attempts(
        self, rng: random.Random, faded: bool, error: float, mac_retries: int, air: float
    ) -> tuple[float, int, bool]:
        """One hop's MAC attempts: (seconds they hold the air, attempts, delivered)."""
        link = self.config.link
        duration = 0.0
        for attempt in range(mac_retries + 1):
            if attempt:
                duration += rng.random() * link.retry_backoff_s
            duration += air
            if not faded and rng.random() >= error:
                return duration + link.mac_ack_time(), attempt + 1, True
            duration += link.mac_ack_timeout_s
        return duration, mac_retries + 1, False

    def transmit(
        self,
        src: MeshNode,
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
            too_large = DeliveryStatus.PAYLOAD_TOO_LARGE
            self.schedule(t, self._status, src, frame_id, 0, too_large, 0)
            return
        method = options & METHOD_MASK or src.module.get("TO") & METHOD_MASK or METHOD_DIGIMESH
        if dest == BROADCAST:
            self._broadcast(src, frame_id, payload, radius, method, t, explicit)
            return
        if dest == src.address:
            self.schedule(t, self._status, src, frame_id, 0, DeliveryStatus.SELF_ADDRESSED, 0)
            return
        dst = self.by_addr.get(dest)
        flow = self._flow(src, dst.name if dst is not None else str(dest))
        flow.sent += 1
        rng = src.rng
        rr = 0 if options & OPT_DISABLE_ACK else src.module.get("RR")
        if src.air.queued_more_than(t, self.config.tx_queue_s):
            src.counters.queue_drops += 1
            flow.lost += 1 if dst is not None else 0
            self.schedule(t, self._status, src, frame_id, 0, DeliveryStatus.RESOURCE_ERROR, 0)
            return
        t = max(t, src.air.host_until)
        rx_options = RX_ACKED | method
        delivered = 0

        def deliver(at: float, last_d: float) -> None:
            nonlocal delivered
            assert dst is not None
            delivered += 1
            self.schedule(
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
                t = src.air.free_at(t, (rr + 1) * per_attempt)
                t_end = t + (rr + 1) * per_attempt
                src.air.book(t, t_end, host=True)
                ok, retries, last_d = False, rr, 0.0
            else:
                ok, t_end, retries, last_d = self.traverse([src, dst], len(payload), t, rng, rr)
            flow.mac_retries += retries
            if ok:
                deliver(t_end, last_d)
                flow.delivered += 1
            elif dst is not None:
                flow.lost += 1
            p2mp = (
                DeliveryStatus.SUCCESS
                if ok or options & OPT_DISABLE_ACK
                else DeliveryStatus.MAC_ACK_FAILURE
            )
            self.schedule(t_end, self._status, src, frame_id, retries, p2mp, 0)
            return

        nh = radius or src.module.get("NH")
        discovery = 0
        status: DeliveryStatus | None = None
        found_route = False
        retries_total = 0
        for _attempt in range(src.module.get("MR") + 1):
            route = src.routes.get(dest)
            if route is None or any(n.name not in self.nodes or not n.powered for n in route):
                discovery = 0x02
                route = self.discover(src, dst, nh) if dst is not None else None
                if route is None:
                    t += self.config.link.route_discovery_timeout_s
                    continue
                t += discovery_time(self.config.link, route)
                src.routes[dest] = route
            found_route = True
            ok, t_arr, retries, last_d = self.traverse(route, len(payload), t, rng, rr)
            retries_total += retries
            if ok:
                deliver(t_arr, last_d)
                if options & OPT_DISABLE_ACK:
                    status, t = DeliveryStatus.SUCCESS, t_arr
                    break
                assert dst is not None
                back = route[::-1]
                ack_ok, t_ack, _, _ = self.traverse(
                    back, _NETWORK_ACK_BYTES, t_arr, rng, dst.module.get("RR"), reply=True
                )
                if ack_ok:
                    status, t = DeliveryStatus.SUCCESS, t_ack
                    break
                t = t_arr + network_ack_timeout(self.config.link, route)
            else:
                t = t_arr + network_ack_timeout(self.config.link, route)
                if options & OPT_DISABLE_ACK:
                    status = DeliveryStatus.SUCCESS  # the sender cannot know
                    break
            src.routes.pop(dest, None)  # mesh retry: rediscover the route
        if status is None:
            status = (
                DeliveryStatus.NETWORK_ACK_FAILURE
                if found_route
                else DeliveryStatus.ROUTE_NOT_FOUND
            )
        flow.mac_retries += retries_total
        if dst is not None:
            if delivered:
                flow.delivered += 1
                flow.duplicates += delivered - 1
            else:
                flow.lost += 1
        self.schedule(t, self._status, src, frame_id, retries_total, status, discovery)

    def _broadcast(
        self,
        src: MeshNode,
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
        nodes = [n for n in self.nodes.values() if n.powered]
        start = max(t, src.busy_until)
        best: dict[str, tuple[float, float]] = {src.name: (start, 0.0)}
        heap: list[tuple[float, int, int, MeshNode]] = [(start, 0, 0, src)]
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
            begin = tt = max(t_rx, node.busy_until)
            copy_times = []
            for _ in range(copies):
                tt += rng.random() * link.broadcast_slot_s + air
                copy_times.append(tt)
            node.air.book(begin, tt, host=node is src)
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
                self.schedule(
                    arrival,
                    self._deliver,
                    self.nodes[name],
                    src.address,
                    payload,
                    options,
                    explicit,
                    d,
                    False,
                )
        self.schedule(status_time, self._status, src, frame_id, 0, DeliveryStatus.SUCCESS, 0)

    def _deliver(
        self,
        dst: MeshNode,
        source: Address,
        payload: bytes,
        options: int,
        explicit: bytes | None,
        last_d: float,
        duplicate: bool,
    ) -> None:
        if dst.name not in self.nodes or not dst.powered:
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
        self.write_frame(dst, frame + payload)
