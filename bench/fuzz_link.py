"""Fuzz the ground's decoding path at scale: endpoint -> verify -> decode -> receiver session.

The hypothesis target (tests/link/test_link_fuzz.py) is bounded for CI; this runs the same
kind of input, from a seeded generator, for a million frames or more: streams of 48
payloads from a few sources (one of them usually registered first), mixing arbitrary bytes,
damaged valid frames and valid frames, half of the streams signed. After every stream the
counters must be exact: every frame counted once (with state or as an unregistered source),
every bad frame once, and per code ``samples + duplicates + bad == frames``.

Prints one JSON object per result (docs/CONVENTIONS.md): frames fuzzed, escaped exceptions,
counter mismatches, frames per second. ``--quick`` runs 20,000 frames.
"""

from __future__ import annotations

import argparse
import json
import logging
import random
import sys
import time
import traceback
from collections import Counter
from typing import Any

from uavmesh.codec import compile_layout
from uavmesh.link import HostnameFrame, Outcome, Signer, SpecFrame
from uavmesh.link.frames import SENDER_FRAMES
from uavmesh.link.fuzzing import SOURCES, FrameGenerator, counter_mismatches, fuzz_node
from uavmesh.msgs import load_typestore

STREAM = 48


class Generator(FrameGenerator):
    """Payloads of every kind: arbitrary bytes, valid frames and damaged ones."""

    def __init__(self, rng: random.Random, typestore: Any) -> None:
        super().__init__(rng)
        self.layouts = {s: compile_layout(typestore, "environ_msgs/msg/Pth", 256, s)
                        for s in (0, 8)}

    def valid(self, trailer: int) -> bytes:
        kind = self.rng.randrange(3)
        if kind == 0:
            return self.frame().encode()
        layout = self.layouts[trailer]
        if kind == 1:
            return SpecFrame.for_layout(4, "pth", layout).encode()
        return self.registered_data(layout).encode()

    def mutated(self, raw: bytes) -> bytes:
        rng = self.rng
        data = bytearray(raw)
        for _ in range(rng.randrange(1, 4)):
            op = rng.randrange(4)
            if op == 0 and data:
                data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
            elif op == 1 and data:
                del data[rng.randrange(len(data)):]
            elif op == 2:
                data += rng.randbytes(rng.randrange(1, 8))
            elif data:
                data[rng.randrange(len(data))] = rng.randrange(256)
        return bytes(data)

    def payload(self, trailer: int) -> bytes:
        roll = self.rng.random()
        if roll < 0.2:
            return self.rng.randbytes(self.rng.randrange(81))
        raw = self.valid(trailer)
        return self.mutated(raw) if roll < 0.5 else raw


def run_stream(gen: Generator, typestore: Any, signer: Signer | None) -> tuple[int, int, int]:
    """One stream: (frames fed, escaped exceptions, counter mismatches)."""
    rng = gen.rng
    node = fuzz_node(typestore, signer)
    trailer = 8 if signer is not None else 0
    items = [(rng.choice((SOURCES[0],) * 4 + SOURCES), gen.payload(trailer))
             for _ in range(STREAM)]
    if rng.random() < 0.5:
        hello = [HostnameFrame("uav1").encode(),
                 SpecFrame.for_layout(4, "pth", gen.layouts[trailer]).encode()]
        items[:0] = [(SOURCES[0], raw) for raw in hello]
    bad = escaped = 0
    to_receiver: Counter[int] = Counter()
    for source, raw in items:
        node.clock.advance(rng.choice((0.0, 0.01, 0.5, 2.0)))
        wire = signer.sign(source, raw) if signer is not None and rng.random() < 0.9 else raw
        try:
            result = node.endpoint.receive(source, wire)
        except Exception:
            escaped += 1
            traceback.print_exc(file=sys.stderr)
            continue
        if not isinstance(result.frame, SENDER_FRAMES):
            to_receiver[source] += 1
            bad += result.outcome is Outcome.BAD
    return len(items), escaped, len(counter_mismatches(node.receiver, to_receiver, bad))


def emit(name: str, value: float, unit: str, baseline: str, baseline_value: float) -> None:
    ratio = round(value / baseline_value, 4) if baseline_value else None
    print(json.dumps({"name": name, "value": value, "unit": unit, "baseline": baseline,
                      "baseline_value": baseline_value, "ratio": ratio}), flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20,000 frames (< 20 s)")
    parser.add_argument("--frames", type=int, default=1_000_000)
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args(argv)
    target = 20_000 if args.quick else args.frames
    logging.disable(logging.CRITICAL)  # the session logs every first bad frame: millions here
    typestore = load_typestore()
    gen = Generator(random.Random(args.seed), typestore)
    signer = Signer(bytes(range(16)))
    frames = escaped = broken = 0
    started = time.perf_counter()
    while frames < target:
        n, e, b = run_stream(gen, typestore, signer if gen.rng.random() < 0.5 else None)
        frames, escaped, broken = frames + n, escaped + e, broken + b
    seconds = time.perf_counter() - started
    emit("fuzz_link_frames", frames, "frames", "target", target)
    emit("fuzz_link_escaped_exceptions", escaped, "exceptions", "allowed", 0)
    emit("fuzz_link_counter_mismatches", broken, "mismatches", "allowed", 0)
    emit("fuzz_link_rate", round(frames / seconds), "frames/s", "none", 0)
    return 1 if escaped or broken else 0


if __name__ == "__main__":
    raise SystemExit(main())
