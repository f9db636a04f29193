"""Where an uplink sample's delay goes: on board, host -> module, the radio model, the
emulator thread, module -> ground host.

Runs one in-process mission (default 10 UAVs, 60 simulated s, ``--realtime``, seed 5;
``--quick``: 2 UAVs, 15 s) with probes wrapped around the transmitter, the packer, the
emulator and the ground's digi-xbee transport, matches every uplink payload through those
stages by its bytes and prints, per stage, the mean / p50 / p95 over all samples and the mean
over the slowest 5 % (the p95 tail), in seconds (simulated = wall at ``--realtime``):

* ``on_board``: sample stamp -> payload handed to the radio (packing budget, the sender
  thread waiting for the previous payload's transmit status, the topic queues);
* ``host_to_module``: the radio call -> the emulator has read the Transmit Request (digi-xbee
  write, the emulator's poll waking up);
* ``radio_model``: modelled time from the request to delivery at the ground module (air time,
  MAC and mesh retries, hops, the module's transmit queue); ``radio_queue``: the part of it
  the request waited behind the module's earlier transmissions;
* ``emulator_late``: how late the emulator thread ran the delivery after its modelled time;
* ``module_to_host``: delivery -> the ground transport's callback stamped ``rx_time``
  (digi-xbee's reader thread).

Also the sender threads' status wait (radio call -> transmit status) and how much of their
time they spend in it (``delivered_to_status``: delivery -> the emulator writes the status;
``status_to_sender``: -> the sender thread has it), how long the uplinks' network ACKs
waited for the ground's radio (``ground_ack_queue``, modelled) and the share of the time
that radio was busy sending.
A probe, not a timed test: the numbers describe the machine. It wraps private methods of
the transmitter, the packer, the emulator and the XBee transport, so it follows their code.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

from uavmesh.link.packing import Packer
from uavmesh.mission.config import MissionConfig
from uavmesh.mission.fleet import GROUND
from uavmesh.mission.runner import Mission
from uavmesh.radio.emulator.airtime import AirSchedule
from uavmesh.radio.emulator.delivery import RadioSimulation
from uavmesh.radio.emulator.mesh import MeshEmulator
from uavmesh.radio.xbee import XBeeTransport
from uavmesh.timescale import unix_to_gps
from uavmesh.uav.transmitter import Transmitter

_lock = threading.Lock()
frames_of: dict[bytes, list[float]] = {}  # signed payload -> GPS times of its frames
handed: dict[bytes, tuple[str, float, float, float]] = {}  # host, gps, wall in, wall out
emu_in: dict[bytes, tuple[float, float, float]] = {}  # wall read, model now, radio queued
emu_due: dict[bytes, tuple[float, float]] = {}  # model delivery time, wall it was due
emu_out: dict[bytes, float] = {}  # wall delivered
ground_rx: dict[bytes, tuple[float, float]] = {}  # wall, rx_time (ground clock)
send_busy: dict[str, float] = defaultdict(float)
awaiting_status: dict[tuple[str, int], bytes] = {}  # (module, frame id) -> payload
emu_status: dict[bytes, float] = {}  # wall the emulator wrote the transmit status
ack_queue: list[float] = []  # modelled s a network ACK waited for the ground's radio
ground_busy = [0.0]  # modelled s the ground's radio held the air (all it sent)
ground_air: list[AirSchedule | None] = [None]


def install_probes() -> None:
    close, send_batch = Packer._close, Transmitter._send_batch
    transmit, at, deliver = RadioSimulation.transmit, MeshEmulator._at, RadioSimulation._deliver
    on_packet = XBeeTransport._on_packet
    traverse = RadioSimulation.traverse
    status = RadioSimulation._status
    book = AirSchedule.book
    watching: list[AirSchedule | None] = [None]
    first_start: list[float] = []

    def probe_status(self: RadioSimulation, node: Any, frame_id: int, *args: Any) -> None:
        payload = awaiting_status.pop((node.name, frame_id), None)
        if payload is not None:
            emu_status.setdefault(payload, time.monotonic())
        status(self, node, frame_id, *args)

    def probe_close(self: Packer[Any]) -> Any:
        times = [struct.unpack_from("<d", f, 2)[0] for f in self._frames]
        batch = close(self)
        frames_of[batch.payload] = times
        return batch

    def probe_send_batch(self: Transmitter, batch: Any) -> bool:
        start = time.monotonic()
        gps = self.gps.to_gps_or_nominal(self.clock.now())
        ok = send_batch(self, batch)
        end = time.monotonic()
        with _lock:
            handed[batch.payload] = (self.hostname, gps, start, end)
            send_busy[self.hostname] += end - start
        return ok

    def probe_transmit(self: RadioSimulation, src: Any, frame_id: int, dest: Any,
                       payload: bytes, *args: Any) -> None:
        read = time.monotonic()
        first_start.clear()
        watching[0] = src.air
        transmit(self, src, frame_id, dest, payload, *args)
        watching[0] = None
        ready = args[-2] + self.config.processing_s
        queued = max(0.0, first_start[0] - ready) if first_start else 0.0
        emu_in.setdefault(bytes(payload), (read, args[-2], queued))
        awaiting_status[(src.name, frame_id)] = bytes(payload)

    def probe_book(self: AirSchedule, start: float, end: float, *, host: bool = False) -> None:
        if host and self is watching[0] and not first_start:
            first_start.append(start)  # the payload's first hop: how long it queued
        if self is ground_air[0]:
            ground_busy[0] += end - start
        book(self, start, end, host=host)

    def probe_at(self: MeshEmulator, model_time: float, fn: Any, *args: Any) -> None:
        if getattr(fn, "__func__", None) is probe_deliver:
            wall = max(self._wall_at(model_time), self._frame_wall + self._floor)
            emu_due.setdefault(bytes(args[2]), (model_time, wall))
        at(self, model_time, fn, *args)

    def probe_deliver(self: RadioSimulation, dst: Any, source: Any, payload: bytes,
                      *args: Any) -> None:
        emu_out.setdefault(bytes(payload), time.monotonic())
        deliver(self, dst, source, payload, *args)

    def probe_traverse(self: RadioSimulation, route: list[Any], nbytes: int, t: float,
                       *args: Any, **kwargs: Any) -> tuple[bool, float, int, float]:
        first = route[0]
        if first.name == GROUND:
            ground_air[0] = first.air
            if kwargs.get("reply", False):  # a network ACK of an uplink
                ack_queue.append(first.air.reply_at(t) - t)
        return traverse(self, route, nbytes, t, *args, **kwargs)

    def probe_on_packet(self: XBeeTransport, packet: Any) -> None:
        data = getattr(packet, "rf_data", None)
        if data is not None:  # uplink payloads reach only the ground
            ground_rx.setdefault(bytes(data), (time.monotonic(), self._clock.now()))
        on_packet(self, packet)

    RadioSimulation._status = probe_status  # type: ignore[method-assign]
    AirSchedule.book = probe_book  # type: ignore[method-assign]
    RadioSimulation.traverse = probe_traverse  # type: ignore[method-assign]
    Packer._close = probe_close  # type: ignore[method-assign]
    Transmitter._send_batch = probe_send_batch  # type: ignore[method-assign]
    RadioSimulation.transmit = probe_transmit  # type: ignore[method-assign]
    MeshEmulator._at = probe_at  # type: ignore[method-assign]
    RadioSimulation._deliver = probe_deliver  # type: ignore[method-assign]
    XBeeTransport._on_packet = probe_on_packet  # type: ignore[method-assign]


def _quantile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def breakdown() -> dict[str, Any]:
    """Per sample: its stages (the sample's own on-board wait, its payload's later stages)."""
    stages: dict[str, list[float]] = defaultdict(list)
    totals: list[float] = []
    for payload, times in frames_of.items():
        if not all(payload in d for d in (handed, emu_in, emu_due, emu_out, ground_rx)):
            continue
        _, gps, start, end = handed[payload]
        read, model_in, queued = emu_in[payload]
        model_at, due = emu_due[payload]
        out = emu_out[payload]
        rx_wall, rx_time = ground_rx[payload]
        for sample_gps in times:
            parts = {
                "on_board": gps - sample_gps,
                "host_to_module": read - start,
                "radio_model": model_at - model_in,
                "radio_queue": queued,
                "emulator_late": out - due,
                "module_to_host": rx_wall - out,
                "status_wait": end - start,
                "delivered_to_status": emu_status.get(payload, out) - out,
                "status_to_sender": end - emu_status.get(payload, end),
            }
            for name, value in parts.items():
                stages[name].append(value)
            totals.append(unix_to_gps(rx_time) - sample_gps)  # as the station stores it
    if not totals:
        sizes = {"frames_of": len(frames_of), "handed": len(handed), "emu_in": len(emu_in),
                 "emu_due": len(emu_due), "emu_out": len(emu_out), "ground_rx": len(ground_rx)}
        return {"samples": 0, "probes": sizes}
    cut = _quantile(totals, 0.95)
    tail = [i for i, t in enumerate(totals) if t >= cut]
    report: dict[str, Any] = {"samples": len(totals), "payloads": len(handed)}
    report["delay"] = _row(totals, tail)
    for name, values in stages.items():
        report[name] = _row(values, tail)
    return report


def _row(values: list[float], tail: list[int]) -> dict[str, float]:
    row = {
        "mean": round(sum(values) / len(values), 4),
        "p50": round(_quantile(values, 0.5), 4),
        "p95": round(_quantile(values, 0.95), 4),
    }
    if tail:
        row["tail_mean"] = round(sum(values[i] for i in tail) / len(tail), 4)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, default=10)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--quick", action="store_true",
                        help="2 UAVs, 15 simulated s (a smoke run: the probes still fit)")
    args = parser.parse_args()
    if args.quick:
        args.uavs, args.duration = 2, 15.0
    install_probes()
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="uavmesh-bench-delay-") as tmp:
        config = MissionConfig(uavs=args.uavs, duration_s=args.duration, realtime=True, speed=1.0,
                               seed=args.seed, out_dir=Path(tmp) / "run", view="off")
        result = Mission(config).run()
    summary = result.summary()
    per_uav = summary["per_uav"].values()
    wall = time.monotonic() - started
    report = breakdown()
    report["status_wait_share"] = round(sum(send_busy.values()) / max(1, len(send_busy)) / wall, 3)
    report["ground_ack_queue"] = _row(ack_queue, []) if ack_queue else None
    report["ground_busy_share"] = round(ground_busy[0] / wall, 3)
    report["mission"] = {
        "delay_p50_max": max((u["delay_median"] or 0) for u in per_uav),
        "delay_p95_max": max((u["delay_p95"] or 0) for u in per_uav),
        "plans": summary["plans"],
        "left_map": sum(1 for u in per_uav if u["left_map_at"] is not None),
        "load": os.getloadavg(),
    }
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
