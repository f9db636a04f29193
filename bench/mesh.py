"""Mesh emulator benchmark: sustained messages/s, loss, air time and CPU with 2, 10 and 50 nodes,
frames one per radio payload (unpacked) against packed payloads, in the same run.

Every node is a virtual XBee module driven by Digi's digi-xbee library, as on real hardware:
UAV modules (in one worker process) send ``--rate`` samples/s each to the ground module (in
another worker process); the emulator runs in this process. A sample is a 40-byte data frame
(10-byte header + 30 bytes of fields). Unpacked, each frame is one unicast; packed, each UAV
puts its frames back to back with :class:`~uavmesh.link.Packer` (``--budgets`` latency
budgets, seconds) and the ground splits them with :func:`~uavmesh.link.split_packed`.
Per node count, unpacked (names without a packing tag):

* ``delivered_rate`` — unique messages/s the ground application received, against the same
  traffic over :class:`~uavmesh.radio.LoopbackTransport` (baseline, measured in this run);
* ``loss`` — measured application loss, against the loss the link model caused (the
  emulator's own count of transmissions that never reached the ground module);
* ``unexplained_loss`` — radio packets lost that the emulator did not count as lost
  (emulator overload, host drops, client bugs), against the aim of 1 %;
* ``model_loss`` — packets the emulator lost (range, fades, and full radio queues), against
  the analytic range/fade expectation for the routes in use;
* ``emulator_cpu`` / ``client_cpu`` — CPU seconds per second of the emulator thread and of
  the digi-xbee worker processes, against the CPU of the loopback run;
* ``non_range_loss`` — sample loss beyond the analytic range/fade loss of the link model
  (full radio queues — congestion —, host or client drops), against the aim of 1 %;
* ``airtime_per_sample`` — modelled seconds on air per delivered sample: every byte the
  radios transmitted (``ATBC``: data, retries, relays, network ACKs, PHY/MAC headers) plus
  the MAC ACKs, at the RF data rate.

Packed, per budget (``mesh.n50.packed100ms.*``), against the unpacked run: ``delivered_rate``,
``airtime_per_sample`` (aim: <= 0.5x), ``non_range_loss``, ``samples_per_payload``,
``delay_p50`` / ``delay_p95`` (sample taken -> split at the ground application) and
``unexplained_loss``.

At ``--rate`` r samples/s per UAV a payload packs at most ``1 + floor(budget * r)`` samples
(a sample taken at its payload's deadline rides along): 2 at 100 ms and 10 samples/s.

Prints one JSON object per line (details per run on stderr). ``--quick`` makes 1-2.5 s runs;
each node count now runs twice (unpacked, then each budget), so it takes about twice as long
as before.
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

from uavmesh.link import DataFrame, Packer, decode, split_packed
from uavmesh.radio import LoopbackNetwork
from uavmesh.radio.emulator import EmulatorConfig, MeshEmulator

PAYLOAD = 40  # bytes: a data frame of a small sensor (10-byte header + 30 bytes of fields)
CODE = 4
FIELDS = PAYLOAD - 10
MAX_PAYLOAD = 256  # the emulated modules' NP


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


def sample_frame(uav: int, seq: int, taken: float) -> bytes:
    """The data frame of one sample: its fields name the UAV and a 32-bit sequence; its GPS
    time is the ``time.monotonic()`` at which it was taken (one clock for both workers)."""
    fields = uav.to_bytes(2, "big") + seq.to_bytes(4, "big") + bytes(FIELDS - 6)
    return DataFrame(CODE, seq % 256, taken, fields).encode()


def frame_size(code: int) -> int | None:
    return FIELDS if code == CODE else None


# -- worker processes (digi-xbee) ---------------------------------------------------------------
def ground_worker(port: str, conn: Connection) -> None:
    from digi.xbee.devices import DigiMeshDevice

    device = DigiMeshDevice(port, 115200)
    device.open()
    lock = threading.Lock()
    seen: set[tuple[int, int]] = set()
    payloads: set[tuple[int, int]] = set()
    delays: list[float] = []
    frames = 0

    def on_data(message: Any) -> None:
        nonlocal frames
        data = bytes(message.data)
        now = time.monotonic()
        first = decode(data)
        parts = split_packed(first, frame_size) if isinstance(first, DataFrame) else []
        keys = [(int.from_bytes(p.payload[:2], "big"), int.from_bytes(p.payload[2:6], "big"))
                for p in parts if isinstance(p, DataFrame) and len(p.payload) == FIELDS]
        with lock:
            frames += 1
            payloads.update(keys[:1])
            for key, part in zip(keys, parts, strict=False):
                if key not in seen:
                    seen.add(key)
                    assert isinstance(part, DataFrame)
                    delays.append(now - part.gps_time)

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
        delays.sort()
        conn.send({"unique": len(seen), "payloads": len(payloads), "frames": frames, "cpu": cpu,
                   "delay_p50": percentile(delays, 0.5), "delay_p95": percentile(delays, 0.95)})
    device.close()


def percentile(ordered: list[float], q: float) -> float:
    return ordered[min(len(ordered) - 1, int(len(ordered) * q))] if ordered else math.nan


def uav_worker(
    ports: list[str], ground: bytes, rate: float, duration: float, budget: float,
    conn: Connection,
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
    packers: list[Packer[int]] = [Packer(MAX_PAYLOAD, budget) for _ in devices]
    sent = 0
    packets = 0

    def transmit(index: int, rf_data: bytes) -> None:
        nonlocal packets
        device = devices[index]
        # What send_data_async_64 does, keeping the frame id to time the status.
        packet = TransmitPacket(
            device.get_next_frame_id(), dest, XBee16BitAddress.UNKNOWN_ADDRESS, 0, 0,
            rf_data=rf_data,
        )
        with lock:
            sent_at[(index, packet.frame_id)] = time.monotonic()
        device.send_packet(packet)
        packets += 1

    start = time.monotonic()
    while True:
        target = start + sent / total_rate
        if target - start >= duration:
            break
        dues = [due for p in packers if (due := p.due()) is not None]
        wake = min([target, *dues])
        now = time.monotonic()
        if wake > now:
            time.sleep(wake - now)
        now = time.monotonic()
        # Every sample taken by now joins its payload before any payload is taken (as the
        # transmitter drains its queues first): one taken at the deadline still rides along.
        while target <= now and target - start < duration:
            index = sent % n
            frame = sample_frame(index + 1, seqs[index], target)
            for batch in packers[index].add(frame, seqs[index], target, now):
                transmit(index, batch.payload)
            seqs[index] += 1
            sent += 1
            target = start + sent / total_rate
        for index, packer in enumerate(packers):
            if (batch := packer.take(now)) is not None:
                transmit(index, batch.payload)
    for index, packer in enumerate(packers):  # what is still open goes now
        if (batch := packer.take(0.0, force=True)) is not None:
            transmit(index, batch.payload)
    send_time = time.monotonic() - start
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        with lock:
            if sum(statuses.values()) >= packets:
                break
        time.sleep(0.01)
    cpu = time.process_time() - cpu0
    with lock:
        lat = sorted(latencies)
        conn.send(
            {
                "sent": sent,
                "packets": packets,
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


def radio_bytes(mesh: MeshEmulator) -> int:
    """Bytes every module has transmitted (its ``ATBC`` counter: headers, retries, relays)."""
    with mesh._lock:
        return sum(node.stats["BC"] for node in mesh._nodes.values())


def run_mesh(
    nodes: int, rate: float, duration: float, seed: int, radius: float, budget: float = 0.0
) -> dict[str, Any]:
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
                args=([u.port for u in uavs], ground.address.packed, rate, duration, budget,
                      u_child),
                daemon=True,
            )
            gp.start()
            up.start()
            assert g_conn.recv() == "ready"
            uav_ready = u_conn.recv()
            assert mesh._thread is not None
            clock = time.pthread_getcpuclockid(mesh._thread.ident)  # type: ignore[arg-type]
            mesh.reset_counters()
            bytes0 = radio_bytes(mesh)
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
            on_air = radio_bytes(mesh) - bytes0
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
    link = mesh.config.link
    mac_acks = sum(c.acked for c in counters.links.values())
    airtime = (on_air + mac_acks * link.mac_ack_bytes) * 8.0 / link.data_rate_bps
    return {
        "sent": uav["sent"],
        "packets": uav["packets"],
        "payloads_unique": gnd["payloads"],
        "airtime": airtime,
        "delay_p50": gnd["delay_p50"],
        "delay_p95": gnd["delay_p95"],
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
        lambda s, p, t: seen.add((int.from_bytes(p[10:12], "big"),
                                  int.from_bytes(p[12:16], "big")))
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
        uavs[index].send(ground.address, sample_frame(index + 1, seqs[index], target))
        seqs[index] += 1
        sent += 1
    network.flush()
    wall = time.monotonic() - start
    cpu = time.process_time() - cpu0
    network.close()
    return {"sent": sent, "unique": len(seen), "rate": len(seen) / duration, "cpu": cpu / wall}


def summary(res: dict[str, Any], duration: float) -> dict[str, float]:
    """Per-sample figures of one run (loss per sample; unexplained loss per radio packet)."""
    sent, packets = max(res["sent"], 1), max(res["packets"], 1)
    loss = 1 - res["unique"] / sent
    return {
        "rate": res["unique"] / duration,
        "loss": loss,
        "model_loss": res["model_lost"] / packets,
        "non_range_loss": max(0.0, loss - res["expected_loss"]),
        "unexplained": (packets - res["payloads_unique"] - res["model_lost"]) / packets,
        "airtime": res["airtime"] / max(res["unique"], 1),
        "per_payload": res["sent"] / packets,
    }


def report_unpacked(prefix: str, res: dict[str, Any], got: dict[str, float],
                    base: dict[str, Any]) -> None:
    emit(f"{prefix}.delivered_rate", got["rate"], "msg/s", "loopback delivered_rate",
         base["rate"])
    emit(f"{prefix}.loss", got["loss"], "fraction", "link-model loss (emulator count)",
         got["model_loss"])
    emit(f"{prefix}.unexplained_loss", got["unexplained"], "fraction", "aim", 0.01)
    emit(f"{prefix}.model_loss", got["model_loss"], "fraction", "analytic expected loss",
         res["expected_loss"])
    emit(f"{prefix}.non_range_loss", got["non_range_loss"], "fraction", "aim", 0.01)
    emit(f"{prefix}.airtime_per_sample", got["airtime"], "s", "loopback (no air)", 0.0)
    emit(f"{prefix}.emulator_cpu", res["emulator_cpu"], "cpu-s/s", "loopback cpu", base["cpu"])
    emit(f"{prefix}.client_cpu", res["client_cpu"], "cpu-s/s", "loopback cpu", base["cpu"])


def report_packed(prefix: str, res: dict[str, Any], got: dict[str, float],
                  unpacked: dict[str, Any], plain: dict[str, float]) -> None:
    emit(f"{prefix}.delivered_rate", got["rate"], "msg/s", "unpacked delivered_rate",
         plain["rate"])
    emit(f"{prefix}.airtime_per_sample", got["airtime"], "s", "unpacked airtime_per_sample",
         plain["airtime"])
    emit(f"{prefix}.non_range_loss", got["non_range_loss"], "fraction",
         "unpacked non_range_loss", plain["non_range_loss"])
    emit(f"{prefix}.loss", got["loss"], "fraction", "unpacked loss", plain["loss"])
    emit(f"{prefix}.unexplained_loss", got["unexplained"], "fraction", "aim", 0.01)
    emit(f"{prefix}.samples_per_payload", got["per_payload"], "samples", "unpacked", 1.0)
    for q in ("delay_p50", "delay_p95"):
        emit(f"{prefix}.{q}", res[q], "s", f"unpacked {q}", unpacked[q])
    emit(f"{prefix}.client_cpu", res["client_cpu"], "cpu-s/s", "unpacked client_cpu",
         unpacked["client_cpu"])


def details(name: str, res: dict[str, Any]) -> None:
    keys = ("sent", "packets", "unique", "host_drops", "queue_drops", "relayed", "statuses")
    out: dict[str, Any] = {"name": name, **{k: res[k] for k in keys}}
    out.update(send_time=round(res["send_time"], 3), open_time_s=round(res["open_time"], 3),
               status_latency_p50_s=round(res["latency_p50"], 4))
    print(json.dumps(out), file=sys.stderr, flush=True)


def budget_tag(budget: float) -> str:
    return f"packed{round(budget * 1000)}ms"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs")
    parser.add_argument("--nodes", default="2,10,50", help="node counts (ground included)")
    parser.add_argument("--rate", type=float, default=10.0, help="messages/s per UAV")
    parser.add_argument("--duration", type=float, default=None, help="seconds of traffic")
    parser.add_argument("--radius", type=float, default=2000.0, help="UAVs within this (m)")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--budgets", default="0.1",
                        help="packing latency budgets to compare, seconds (comma-separated)")
    args = parser.parse_args(argv)
    budgets = [float(b) for b in args.budgets.split(",") if b.strip()]
    if any(not b > 0 for b in budgets):
        parser.error("packing budgets must be > 0 (the unpacked run is always made)")
    for nodes in (int(n) for n in args.nodes.split(",")):
        if nodes < 2:
            parser.error("a run needs at least 2 nodes")
        duration = args.duration or ((2.5 if nodes > 10 else 1.0) if args.quick else 10.0)
        base = run_loopback(nodes, args.rate, min(duration, 1.0) if args.quick else duration)
        prefix = f"mesh.n{nodes}"
        unpacked = run_mesh(nodes, args.rate, duration, args.seed, args.radius)
        plain = summary(unpacked, duration)
        report_unpacked(prefix, unpacked, plain, base)
        details(f"{prefix}.details", unpacked)
        for budget in budgets:
            res = run_mesh(nodes, args.rate, duration, args.seed, args.radius, budget)
            name = f"{prefix}.{budget_tag(budget)}"
            report_packed(name, res, summary(res, duration), unpacked, plain)
            details(f"{name}.details", res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
