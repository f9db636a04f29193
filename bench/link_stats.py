"""``uavmesh link-stats`` over many streams: seconds for the whole table, SQLite store.

Each store holds ``streams`` (uav, topic) streams of ``ROWS`` PTH rows each (one seq gap, so
drops are counted) and one duplicate event per stream. The current :func:`link_stats` (one
query per data table, events summed once) is compared, in the same run, with the per-stream
reading it replaced (one ``series`` query per stream, the events rescanned for each stream,
numpy percentiles per stream), kept here as the baseline and checked to give the same table
(to 1e-12).

Prints one JSON object per result (docs/CONVENTIONS.md). ``--quick`` finishes in under 20 s
(1,000 streams, baseline on 200); the full run measures 1,000 and 4,000 streams, baseline
included (the baseline is quadratic: about 30 min for 4,000 streams on a loaded
2-core machine; ``--streams N`` measures one size).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from uavmesh.codec import compile_layout
from uavmesh.ground.schema import EventKind, LinkEvent, Sample
from uavmesh.ground.stats import ALL_TOPICS, LinkStats, count_drops, drop_rate, link_stats
from uavmesh.ground.store import Store, open_store
from uavmesh.msgs import load_typestore

TOPICS_PER_UAV = 4
ROWS = 10


def fill_store(store: Store, typestore: Any, streams: int) -> None:
    """``streams`` streams (``TOPICS_PER_UAV`` per UAV) of ``ROWS`` rows, seq 5 missing."""
    layout = compile_layout(typestore, "environ_msgs/msg/Pth")
    samples, events = [], []
    for index in range(streams):
        uav, topic = f"uav{index // TOPICS_PER_UAV}", f"topic{index % TOPICS_PER_UAV}"
        for seq in range(ROWS + 1):
            if seq != 5:
                t = 1.4e9 + seq * 0.1
                samples.append(Sample(layout, uav, topic, t, t + 0.05 + index * 1e-6, seq,
                                      (1, 1013.0, 20.0, 50.0)))
        events.append(LinkEvent(EventKind.DUPLICATE, 1.4e9 + 1.0, uav, topic, 3, 1.4e9))
        if len(samples) >= 20_000:
            store.write(samples, events)
            samples, events = [], []
    store.write(samples, events)


def _line(uav: str, topic: str, packets: int, drops: int, duplicates: int,
          delays: list[float], **extra: int) -> LinkStats:
    """One line as the replaced code computed it (numpy percentiles per call)."""
    summary: list[float | None] = [None] * 5
    if delays:
        array = np.array(delays, dtype=np.float64)
        summary = [float(np.mean(array)), *map(float, np.percentile(array, [25, 50, 75, 95]))]
    return LinkStats(uav, topic, packets, drops, drop_rate(packets, drops), duplicates,
                     *summary, **extra)


def same_table(a: list[LinkStats], b: list[LinkStats]) -> bool:
    def close(x: Any, y: Any) -> bool:
        if isinstance(x, float) and isinstance(y, float):
            return math.isclose(x, y, rel_tol=1e-12, abs_tol=1e-12)
        return bool(x == y)

    return len(a) == len(b) and all(
        close(getattr(x, f.name), getattr(y, f.name))
        for x, y in zip(a, b, strict=True) for f in dataclasses.fields(LinkStats))


def per_stream_link_stats(store: Store) -> list[LinkStats]:
    """The replaced reading: one query per stream, the event totals scanned per stream."""
    totals = store.event_totals()

    def summed(uav: str, kind: str, topic: str | None = None) -> int:
        return sum(n for (u, tp, k), n in totals.items()
                   if u == uav and k == kind and (topic is None or tp == topic))

    pairs = sorted({(s.uav, s.topic) for s in store.streams()})
    out: list[LinkStats] = []
    for uav in sorted({u for u, _ in pairs} | {u for u, _, _ in totals}):
        lines, all_delays = [], []
        for topic in (tp for u, tp in pairs if u == uav):
            series = store.series(uav, topic)
            delays = [d for _t, _s, d in series]
            lines.append(_line(uav, topic, len(series),
                               count_drops([(t, s) for t, s, _d in series]),
                               summed(uav, EventKind.DUPLICATE, topic), delays))
            all_delays.append(delays)
        out.extend(lines)
        out.append(_line(uav, ALL_TOPICS, sum(s.packets for s in lines),
                         sum(s.drops for s in lines), summed(uav, EventKind.DUPLICATE),
                         [d for delays in all_delays for d in delays],
                         bad_frames=summed(uav, EventKind.BAD_FRAME),
                         unknown_code=summed(uav, EventKind.UNKNOWN_CODE)))
    return out


def seconds(reader: Callable[[Store], list[LinkStats]], store: Store) -> tuple[float, list[Any]]:
    started = time.perf_counter()
    lines = reader(store)
    return time.perf_counter() - started, lines


def emit(name: str, value: float, baseline: str, baseline_value: float, unit: str) -> None:
    print(json.dumps({"name": name, "value": round(value, 3), "unit": unit,
                      "baseline": baseline, "baseline_value": round(baseline_value, 3),
                      "ratio": round(value / baseline_value, 4)}), flush=True)


def measure(root: Path, typestore: Any, streams: int, baseline_streams: int) -> None:
    """Emit the seconds of :func:`link_stats` on ``streams`` against the per-stream baseline
    on ``baseline_streams`` (the same number in a full run)."""
    results = {}
    for count in sorted({streams, baseline_streams}):
        with open_store(f"sqlite:///{root}/streams-{count}.sqlite") as store:
            fill_store(store, typestore, count)
            results[count] = store
            if count == streams:
                current, lines = seconds(link_stats, store)
                if len(lines) != count + count // TOPICS_PER_UAV:
                    raise RuntimeError(f"{count} streams: {len(lines)} lines")
            if count == baseline_streams:
                before, old_lines = seconds(per_stream_link_stats, store)
                if count == streams and not same_table(old_lines, lines):
                    raise RuntimeError(f"{count} streams: the two readings differ")
    emit(f"link_stats_{streams}_streams", current,
         f"link_stats_per_stream_query_{baseline_streams}_streams", before, "s")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="1,000 streams against a 200-stream baseline (< 20 s)")
    parser.add_argument("--streams", type=int, action="append", metavar="N",
                        help="measure N streams, baseline included (repeatable; default: 1000"
                        " and 4000)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    typestore = load_typestore()
    with tempfile.TemporaryDirectory(prefix="uavmesh-bench-") as tmp:
        if args.quick:
            measure(Path(tmp), typestore, 1000, 200)
        else:
            for streams in args.streams or (1000, 4000):
                measure(Path(tmp), typestore, streams, streams)
    return 0


if __name__ == "__main__":
    sys.exit(main())
