"""Network AT commands of the emulated mesh: Remote AT (0x17), ND and DN.

They cross the mesh like data (:meth:`RadioSimulation.traverse`) and answer the host with AT
Response frames at their modelled times.
"""

from __future__ import annotations

from uavmesh.radio.address import Address
from uavmesh.radio.emulator.api import REMOTE_AT_RESPONSE
from uavmesh.radio.emulator.delivery import RadioSimulation
from uavmesh.radio.emulator.module import AT_ERROR, AT_OK, AT_TX_FAILURE, FRAME_AT_RESPONSE
from uavmesh.radio.emulator.node import MeshNode
from uavmesh.radio.emulator.routing import discovery_time, hop_distances, network_ack_timeout

__all__ = ["NetworkCommands"]


class NetworkCommands:
    """Remote AT commands and node discovery over ``sim``'s mesh."""

    def __init__(self, sim: RadioSimulation) -> None:
        self.sim = sim

    def _answer(self, src: MeshNode, model_time: float, frame: bytes) -> None:
        self.sim.schedule(model_time, self.sim.write_frame, src, frame)

    def remote_at(self, src: MeshNode, data: bytes, now: float) -> None:
        frame_id = data[1]
        dest = Address(data[2:10])
        options = data[12]
        command = data[13:15]
        parameter = bytes(data[15:])
        t = max(now + self.sim.config.processing_s, src.air.host_until)
        dst = self.sim.by_addr.get(dest)
        route = self.sim.discover(src, dst, src.module.get("NH")) if dst is not None else None
        status, value = AT_TX_FAILURE, b""
        if dst is not None and route is not None:
            rng = src.rng
            rr = src.module.get("RR")
            ok, t_arr, _, _ = self.sim.traverse(route, 4 + len(parameter), t, rng, rr)
            if ok:
                try:
                    name = command.decode("ascii").upper()
                except UnicodeDecodeError:
                    name = "??"
                result = dst.module.execute(name, parameter, queued=not options & 0x02)
                if "api_mode" in result.effects:
                    dst.parser.api_mode = dst.module.api_mode
                back_ok, t_back, _, _ = self.sim.traverse(
                    route[::-1],
                    4 + len(result.value),
                    t_arr,
                    rng,
                    dst.module.get("RR"),
                    reply=True,
                )
                if back_ok:
                    status, value, t = result.status, result.value, t_back
                else:
                    t = t_arr + network_ack_timeout(self.sim.config.link, route) * 4
            else:
                t = t_arr + network_ack_timeout(self.sim.config.link, route) * 4
        else:
            t += self.sim.config.link.route_discovery_timeout_s
        if frame_id:
            frame = (
                bytes((REMOTE_AT_RESPONSE, frame_id))
                + dest.packed
                + b"\xff\xfe"
                + command
                + bytes((status,))
                + value
            )
            self._answer(src, t, frame)

    def _reachable(self, src: MeshNode) -> list[tuple[MeshNode, list[MeshNode]]]:
        found = []
        for other in self.sim.nodes.values():
            if other is src or not other.powered:
                continue
            route = self.sim.discover(src, other, src.module.get("NH"))
            if route is not None:
                found.append((other, route))
        return found

    def node_discovery(self, src: MeshNode, frame_id: int, argument: bytes, t: float) -> None:
        """ATND: every reachable node answers at a random time within NT (x 100 ms)."""
        window = src.module.get("NT") * 0.1
        wanted = argument.decode("ascii", errors="replace") if argument else None
        rng = src.rng
        link = self.sim.config.link
        for other, route in self._reachable(src):
            if wanted is not None and other.module.node_id != wanted:
                continue
            hops = hop_distances(route)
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
                self._answer(src, t + rng.uniform(0.05, max(0.05, window)), frame)
        if frame_id:
            frame = bytes((FRAME_AT_RESPONSE, frame_id)) + b"ND" + bytes((AT_OK,))
            self._answer(src, t + window + 0.01, frame)

    def destination_node(self, src: MeshNode, frame_id: int, argument: bytes, t: float) -> None:
        """ATDN: resolve a node identifier to its address (and set DH/DL to it)."""
        wanted = argument.decode("ascii", errors="replace")
        for other, route in self._reachable(src):
            if other.module.node_id == wanted:
                src.module.set_value("DH", other.address.high)
                src.module.set_value("DL", other.address.low)
                value = b"\xff\xfe" + other.address.packed
                frame = bytes((FRAME_AT_RESPONSE, frame_id)) + b"DN" + bytes((AT_OK,)) + value
                self._answer(src, t + discovery_time(self.sim.config.link, route), frame)
                return
        frame = bytes((FRAME_AT_RESPONSE, frame_id)) + b"DN" + bytes((AT_ERROR,))
        self._answer(src, t + self.sim.config.link.route_discovery_timeout_s, frame)
