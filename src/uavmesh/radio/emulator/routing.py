"""DigiMesh routing as pure functions of node positions and the link model (no I/O, no clock).

A route is the list of nodes from source to destination, both included. Nodes are anything
with a ``name``, a ``position`` and ``powered`` (:class:`RoutingNode`), so the functions are
tested on plain objects.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Hashable, Iterable, MutableMapping, Sequence
from typing import Protocol, TypeVar

from uavmesh.radio.emulator.model import LinkModel, Position, distance

__all__ = [
    "DISCOVERY_FRAME_BYTES",
    "RoutingNode",
    "discover_route",
    "discovery_time",
    "forget_routes_through",
    "hop_distances",
    "network_ack_timeout",
]

DISCOVERY_FRAME_BYTES = 20
"""Size of a route discovery frame on the air."""


class RoutingNode(Protocol):
    @property
    def name(self) -> str: ...

    @property
    def position(self) -> Position: ...

    @property
    def powered(self) -> bool: ...


N = TypeVar("N", bound=RoutingNode)
K = TypeVar("K", bound=Hashable)


def discover_route(
    src: N, dst: N, nodes: Iterable[N], link: LinkModel, *, max_hops: int, mac_retries: int
) -> list[N] | None:
    """Best route (max delivery probability, Dijkstra on link costs) over powered ``nodes``,
    at most ``max_hops`` hops; None when ``dst`` cannot be reached."""
    if not (src.powered and dst.powered):
        return None
    candidates = [n for n in nodes if n.powered]
    best: dict[str, float] = {src.name: 0.0}
    prev: dict[str, N] = {}
    heap: list[tuple[float, int, int, N]] = [(0.0, 0, 0, src)]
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
        for other in candidates:
            if other.name in done:
                continue
            c = link.link_cost(distance(node.position, other.position), mac_retries)
            if math.isinf(c):
                continue
            total = cost + c
            if total < best.get(other.name, math.inf):
                best[other.name] = total
                prev[other.name] = node
                heapq.heappush(heap, (total, hops + 1, next(order), other))
    if dst.name not in done:
        return None
    path = [dst]
    while path[-1] is not src:
        path.append(prev[path[-1].name])
    path.reverse()
    return path


def hop_distances(route: Sequence[RoutingNode]) -> list[float]:
    """Length in metres of each hop of ``route``."""
    return [distance(a.position, b.position) for a, b in itertools.pairwise(route)]


def discovery_time(link: LinkModel, route: Sequence[object]) -> float:
    """Modelled seconds a route discovery takes (request out, reply back along ``route``)."""
    per_hop = link.hop_delay_s + link.airtime(DISCOVERY_FRAME_BYTES)
    return link.route_discovery_s + 2 * (len(route) - 1) * per_hop


def network_ack_timeout(link: LinkModel, route: Sequence[object]) -> float:
    """Modelled seconds a source waits for the network ACK over ``route``."""
    return 0.05 + 2 * (len(route) - 1) * (link.hop_delay_s + link.hop_jitter_s + link.airtime(64))


def forget_routes_through(routes: MutableMapping[K, list[N]], gone: N) -> None:
    """Drop every cached route of ``routes`` that passes through ``gone``."""
    for dest in [d for d, route in routes.items() if gone in route]:
        del routes[dest]
