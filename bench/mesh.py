"""Mesh emulator benchmark: sustained messages/s, loss and CPU with 2, 10 and 50 nodes.

Every node is a virtual XBee module driven by Digi's digi-xbee library, as on real hardware:
UAV modules (in one worker process) send unicasts at ``--rate`` messages/s each to the ground
module (in another worker process); the emulator runs in this process. Per node count:

* ``delivered_rate`` — unique messages/s the ground application received, against the same
  traffic over :class:`~uavmesh.radio.LoopbackTransport` (baseline, measured in this run);
* ``loss`` — measured application loss, against the loss the link model caused (the
  emulator's own count of transmissions that never reached the ground module);
* ``unexplained_loss`` — loss the link model did not cause (emulator overload, host drops,
  client bugs), against the aim of 1 %;
* ``model_loss`` — the link model's losses, against its analytic expectation for the
  routes in use (checks the calibration at this geometry);
* ``emulator_cpu`` / ``client_cpu`` — CPU seconds per second of the emulator thread and of
  the digi-xbee worker processes, against the CPU of the loopback run.

Prints one JSON object per line. ``--quick`` finishes in under 20 s.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import random
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from multiprocessing.connection import Connection
from typing import Any

from uavmesh.radio import LoopbackNetwork
from uavmesh.radio.emulator import EmulatorConfig, MeshEmulator

PAYLOAD = 40  # bytes: a data frame of a small sensor (10-byte header + 30 bytes of fields)


def emit(name: str, value: float, unit: str, baseline: str, baseline_value: float) -> None:
    ratio = value / baseline_value if baseline_value else None
    print(
        json.dumps(
            {
                "name": name,
                "value": round(value, 6),
                "unit": unit,
                "baseline": baseline,
                "baseline_value": round(baseline_value, 6),
                "ratio": round(ratio, 4) if ratio is not None else None,
            }
        ),
        flush=True,
    )


def payload(uav: int, seq: int) -> bytes:
    return uav.to_bytes(2, "big") + seq.to_bytes(4, "big") + bytes(PAYLOAD - 6)


# -- worker processes (digi-xbee) ---------------------------------------------------------------
def ground_worker(port: str, conn: Connection) -> None:
    from digi.xbee.devices import DigiMeshDevice

    device = DigiMeshDevice(port, 115200)
    device.open()
    lock = threading.Lock()
    seen: set[tuple[int, int]] = set()
    frames = 0

    def on_data(message: Any) -> None:
        nonlocal frames
        data = bytes(message.data)
        with lock:
            frames += 1
            seen.add((int.from_bytes(data[:2], "big"), int.from_bytes(data[2:6], "big")))

    device.add_data_received_callback(on_data)
    conn.send("ready")
    conn.recv()  # go
    cpu0 = time.process_time()
    expected_frames = conn.recv()  # the emulator's count of frames written to this host
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        with lock:
            if frames >= expected_frames:
                break
        time.sleep(0.01)
    cpu = time.process_time() - cpu0
    with lock:
        conn.send({"unique": len(seen), "frames": frames, "cpu": cpu})
    device.close()


def uav_worker(
    ports: list[str], ground: bytes, rate: float, duration: float, conn: Connection
) -> None:
    from digi.xbee.devices import DigiMeshDevice
    from digi.xbee.models.address import XBee16BitAddress, XBee64BitAddress
    from digi.xbee.packets.common import TransmitPacket, TransmitStatusPacket

    def open_device(port: str) -> Any:
        device = DigiMeshDevice(port, 115200)
        device.open()
        return device

    t_open = time.monotonic()
    with ThreadPoolExecutor(4) as pool:
        devices = list(pool.map(open_device, ports))
    open_time = time.monotonic() - t_open
    lock = threading.Lock()
    statuses: dict[int, int] = {}
    sent_at: dict[tuple[int, int], float] = {}
    latencies: list[float] = []

    def on_packet(index: int, packet: Any) -> None:
        if isinstance(packet, TransmitStatusPacket):
            now = time.monotonic()
            with lock:
                code = packet.transmit_status.code
                statuses[code] = statuses.get(code, 0) + 1
                start = sent_at.pop((index, packet.frame_id), None)
                if start is not None:
                    latencies.append(now - start)

    for index, device in enumerate(devices):
        device.add_packet_received_callback(lambda p, i=index: on_packet(i, p))
    dest = XBee64BitAddress(ground)
    conn.send({"ready": True, "open_time": open_time})
    conn.recv()  # go
    cpu0 = time.process_time()
    n = len(devices)
    total_rate = n * rate
    seqs = [0] * n
    sent = 0
    start = time.monotonic()
    while True:
        target = start + sent / total_rate
        now = time.monotonic()
        if target - start >= duration:
            break
        if target > now:
            time.sleep(target - now)
        index = sent % n
        device = devices[index]
        # What send_data_async_64 does, keeping the frame id to time the status.
        packet = TransmitPacket(
            device.get_next_frame_id(),
            dest,
            XBee16BitAddress.UNKNOWN_ADDRESS,
            0,
            0,
            rf_data=payload(index + 1, seqs[index]),
        )
        with lock:
            sent_at[(index, packet.frame_id)] = time.monotonic()
        device.send_packet(packet)
        seqs[index] += 1
        sent += 1
    send_time = time.monotonic() - start
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        with lock:
            if sum(statuses.values()) >= sent:
                break
        time.sleep(0.01)
    cpu = time.process_time() - cpu0
    with lock:
        lat = sorted(latencies)
        conn.send(
            {
                "sent": sent,
                "send_time": send_time,
                "statuses": dict(statuses),
                "cpu": cpu,
                "latency_p50": lat[len(lat) // 2] if lat else math.nan,
                "latency_p95": lat[int(len(lat) * 0.95)] if lat else math.nan,
            }
        )
    for device in devices:
        device.close()


# -- runs -----------------------------------------------------------------------------------
def positions(n_uavs: int, seed: int, radius: float) -> list[tuple[float, float, float]]:
    rng = random.Random(seed)
    out = []
    for _ in range(n_uavs):
        r = radius * math.sqrt(rng.random())
        a = rng.uniform(0, 2 * math.pi)
        out.append((r * math.cos(a), r * math.sin(a), 100.0))
    return out


def run_mesh(nodes: int, rate: float, duration: float, seed: int, radius: float) -> dict[str, Any]:
    ctx = mp.get_context("spawn")
    with tempfile.TemporaryDirectory() as tmp:
        mesh = MeshEmulator(EmulatorConfig(seed=seed), link_dir=tmp)
        mesh.start()
        try:
            ground = mesh.add_node("ground", (0.0, 0.0, 0.0))
            uavs = [
                mesh.add_node(f"uav{i + 1}", pos)
                for i, pos in enumerate(positions(nodes - 1, seed, radius))
            ]
            expected = sum(mesh.expected_loss(u.name, "ground") for u in uavs) / len(uavs)
            g_conn, g_child = ctx.Pipe()
            u_conn, u_child = ctx.Pipe()
            gp = ctx.Process(target=ground_worker, args=(ground.port, g_child), daemon=True)
            up = ctx.Process(
                target=uav_worker,
                args=([u.port for u in uavs], ground.address.packed, rate, duration, u_child),
                daemon=True,
            )
            gp.start()
            up.start()
            assert g_conn.recv() == "ready"
            uav_ready = u_conn.recv()
            assert mesh._thread is not None
            clock = time.pthread_getcpuclockid(mesh._thread.ident)  # type: ignore[arg-type]
            mesh.reset_counters()
            cpu0 = time.clock_gettime(clock)
            t0 = time.monotonic()
            g_conn.send("go")
            u_conn.send("go")
            uav = u_conn.recv()
            # Wait until the emulator has written everything, then for the ground host.
            deadline = time.monotonic() + 10
            while mesh.pending() and time.monotonic() < deadline:
                time.sleep(0.01)
            counters = mesh.counters()
            gnode = counters.nodes["ground"]
            g_conn.send(gnode.frames_out)  # frames for the ground host since the reset
            gnd = g_conn.recv()
            wall = time.monotonic() - t0
            emulator_cpu = time.clock_gettime(clock) - cpu0
            gp.join(10)
            up.join(10)
        finally:
            mesh.stop()
    flow = counters.total_flow()
    return {
        "sent": uav["sent"],
        "send_time": uav["send_time"],
        "unique": gnd["unique"],
        "model_lost": flow.lost,
        "host_drops": counters.nodes["ground"].host_drops,
        "queue_drops": sum(n.queue_drops for n in counters.nodes.values()),
        "relayed": sum(n.relayed for n in counters.nodes.values()),
        "expected_loss": expected,
        "emulator_cpu": emulator_cpu / wall,
        "client_cpu": (uav["cpu"] + gnd["cpu"]) / wall,
        "open_time": uav_ready["open_time"],
        "latency_p50": uav["latency_p50"],
        "statuses": uav["statuses"],
    }


def run_loopback(nodes: int, rate: float, duration: float) -> dict[str, Any]:
    network = LoopbackNetwork(max_payload=256)
    ground = network.join(name="ground")
    uavs = [network.join(name=f"uav{i + 1}") for i in range(nodes - 1)]
    seen: set[tuple[int, int]] = set()
    ground.add_receive_callback(
        lambda s, p, t: seen.add((int.from_bytes(p[:2], "big"), int.from_bytes(p[2:6], "big")))
    )
    cpu0 = time.process_time()
    start = time.monotonic()
    total_rate = len(uavs) * rate
    sent = 0
    seqs = [0] * len(uavs)
    while True:
        target = start + sent / total_rate
        if target - start >= duration:
            break
        now = time.monotonic()
        if target > now:
            time.sleep(target - now)
        index = sent % len(uavs)
        uavs[index].send(ground.address, payload(index + 1, seqs[index]))
        seqs[index] += 1
        sent += 1
    network.flush()
    wall = time.monotonic() - start
    cpu = time.process_time() - cpu0
    network.close()
    return {"sent": sent, "unique": len(seen), "rate": len(seen) / duration, "cpu": cpu / wall}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (under 20 s in all)")
    parser.add_argument("--nodes", default="2,10,50", help="node counts (ground included)")
    parser.add_argument("--rate", type=float, default=10.0, help="messages/s per UAV")
    parser.add_argument("--duration", type=float, default=None, help="seconds of traffic")
    parser.add_argument("--radius", type=float, default=2000.0, help="UAVs within this (m)")
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args(argv)
    for nodes in (int(n) for n in args.nodes.split(",")):
        if nodes < 2:
            parser.error("a run needs at least 2 nodes")
        duration = args.duration or ((2.5 if nodes > 10 else 1.0) if args.quick else 10.0)
        base = run_loopback(nodes, args.rate, min(duration, 1.0) if args.quick else duration)
        res = run_mesh(nodes, args.rate, duration, args.seed, args.radius)
        sent = max(res["sent"], 1)
        rate = res["unique"] / duration
        loss = 1 - res["unique"] / sent
        model_loss = res["model_lost"] / sent
        unexplained = (sent - res["unique"] - res["model_lost"]) / sent
        prefix = f"mesh.n{nodes}"
        emit(f"{prefix}.delivered_rate", rate, "msg/s", "loopback delivered_rate", base["rate"])
        emit(f"{prefix}.loss", loss, "fraction", "link-model loss (emulator count)", model_loss)
        emit(f"{prefix}.unexplained_loss", unexplained, "fraction", "aim", 0.01)
        emit(
            f"{prefix}.model_loss",
            model_loss,
            "fraction",
            "analytic expected loss",
            res["expected_loss"],
        )
        emit(f"{prefix}.emulator_cpu", res["emulator_cpu"], "cpu-s/s", "loopback cpu", base["cpu"])
        emit(f"{prefix}.client_cpu", res["client_cpu"], "cpu-s/s", "loopback cpu", base["cpu"])
        print(
            json.dumps(
                {
                    "name": f"{prefix}.details",
                    "sent": res["sent"],
                    "send_time": round(res["send_time"], 3),
                    "received_unique": res["unique"],
                    "ground_host_drops": res["host_drops"],
                    "queue_drops": res["queue_drops"],
                    "relayed": res["relayed"],
                    "statuses": res["statuses"],
                    "status_latency_p50_s": round(res["latency_p50"], 4),
                    "open_time_s": round(res["open_time"], 3),
                }
            ),
            file=sys.stderr,
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
