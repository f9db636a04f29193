"""Route finding of the mesh emulator, as pure functions on plain nodes (no ptys, no threads)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from uavmesh.radio.emulator import LinkModel, Position
from uavmesh.radio.emulator.routing import (
    discover_route,
    discovery_time,
    forget_routes_through,
    hop_distances,
    network_ack_timeout,
)

LINK = LinkModel()  # 4 km range; a relay half-way pays off beyond about 1.6 km


@dataclass(eq=False)
class Node:
    name: str
    position: Position
    powered: bool = True


def names(route: list[Node] | None) -> list[str] | None:
    return None if route is None else [n.name for n in route]


def line(*xs: float) -> list[Node]:
    return [Node(f"n{i}", (x, 0.0, 0.0)) for i, x in enumerate(xs)]


def route(nodes: list[Node], src: int, dst: int, max_hops: int = 7) -> list[str] | None:
    found = discover_route(nodes[src], nodes[dst], nodes, LINK, max_hops=max_hops, mac_retries=10)
    return names(found)


def test_a_short_link_is_direct_even_with_a_relay_between() -> None:
    assert route(line(0, 500, 1000), 0, 2) == ["n0", "n2"]


def test_a_long_link_goes_through_the_relay_half_way() -> None:
    assert route(line(0, 1500, 3000), 0, 2) == ["n0", "n1", "n2"]


def test_out_of_range_without_relays_is_unreachable() -> None:
    assert route(line(0, 4500), 0, 1) is None


def test_a_chain_of_relays_reaches_beyond_range_within_the_hop_limit() -> None:
    nodes = line(0, 3000, 6000, 9000)
    assert route(nodes, 0, 3) == ["n0", "n1", "n2", "n3"]
    assert route(nodes, 0, 3, max_hops=2) is None


def test_unpowered_nodes_neither_route_nor_relay() -> None:
    nodes = line(0, 3000, 6000)
    nodes[1].powered = False
    assert route(nodes, 0, 2) is None
    assert route(nodes, 0, 1) is None
    nodes[1].powered = True
    assert route(nodes, 0, 2) == ["n0", "n1", "n2"]


def test_a_node_routes_to_itself_in_zero_hops() -> None:
    assert route(line(0, 100), 0, 0) == ["n0"]


def test_hop_distances_and_timings_grow_with_the_route() -> None:
    nodes = [Node("a", (0, 0, 0)), Node("b", (300, 400, 0)), Node("c", (300, 400, 120))]
    assert hop_distances(nodes) == pytest.approx([500.0, 120.0])
    assert discovery_time(LINK, nodes[:1]) == pytest.approx(LINK.route_discovery_s)
    assert discovery_time(LINK, nodes) > discovery_time(LINK, nodes[:2]) > LINK.route_discovery_s
    assert network_ack_timeout(LINK, nodes) > network_ack_timeout(LINK, nodes[:2]) > 0.05


def test_forget_routes_through_drops_only_routes_over_the_gone_node() -> None:
    a, b, c, d = line(0, 1, 2, 3)
    routes = {"to_c": [a, b, c], "to_d": [a, d], "to_b": [a, b]}
    forget_routes_through(routes, b)
    assert routes == {"to_d": [a, d]}
