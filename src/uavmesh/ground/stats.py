"""Link statistics from the store: the thesis's table (drop rate, delay mean and quartiles).

Per (uav, topic): ``packets`` (stored rows), ``drops`` (gaps in the 8-bit ``seq`` of the rows
in sample-time order, see :func:`count_drops`), ``duplicates`` (link events), delay statistics.
Per UAV (``topic="*"``): the same over all its topics, plus ``bad_frames`` and
``unknown_code`` from the link events (which the receiver session recorded).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from uavmesh.ground.errors import GroundError
from uavmesh.ground.schema import EventKind
from uavmesh.ground.store import Store
from uavmesh.link.tracker import SeqTracker

ALL_TOPICS = "*"
NAVSATFIX = "sensor_msgs/msg/NavSatFix"


@dataclass(frozen=True)
class LinkStats:
    """One line of the link-statistics table; delays in seconds, ``drop_rate`` in percent."""

    uav: str
    topic: str
    packets: int
    drops: int
    drop_rate: float
    duplicates: int
    delay_mean: float | None
    delay_q1: float | None
    delay_median: float | None
    delay_q3: float | None
    delay_p95: float | None
    bad_frames: int | None = None
    unknown_code: int | None = None

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        if self.topic != ALL_TOPICS:
            del out["bad_frames"], out["unknown_code"]
        return out


def count_drops(series: Sequence[tuple[float, int]]) -> int:
    """Frames missing from one stream's ``(t, seq)`` rows, counted as the live link counts.

    The rows run through link's :class:`~uavmesh.link.tracker.SeqTracker` in sample-time
    order, so a gap of fewer than 128 frames counts exactly across ``seq`` wraps and a sender
    restart (``seq`` back while time moved on) resyncs instead of counting drops.
    """
    tracker = SeqTracker(replay_window=math.inf)
    for t, seq in sorted(series):
        tracker.check(seq, t)
    return tracker.drops


def drop_rate(packets: int, drops: int) -> float:
    """Percent of the sent packets (received + dropped) that were lost."""
    sent = packets + drops
    return 100.0 * drops / sent if sent else 0.0


def percentile(ordered: Sequence[float], q: float) -> float:
    """The ``q``-th percentile of the sorted, non-empty ``ordered`` by linear interpolation
    (numpy's default method), without numpy's per-call cost: link-stats takes five per
    stream, and thousands of streams are common."""
    position = (len(ordered) - 1) * q / 100.0
    low = math.floor(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def _delay_summary(delays: Sequence[float]) -> dict[str, float | None]:
    if not delays:
        return dict.fromkeys(("mean", "q1", "median", "q3", "p95"), None)
    ordered = sorted(delays)
    q1, median, q3, p95 = (percentile(ordered, q) for q in (25, 50, 75, 95))
    return {"mean": math.fsum(ordered) / len(ordered), "q1": q1, "median": median, "q3": q3,
            "p95": p95}


def _line(uav: str, topic: str, packets: int, drops: int, duplicates: int,
          delays: Sequence[float], **extra: int) -> LinkStats:
    d = _delay_summary(delays)
    return LinkStats(uav, topic, packets, drops, drop_rate(packets, drops), duplicates,
                     d["mean"], d["q1"], d["median"], d["q3"], d["p95"], **extra)


class _EventSums:
    """The link-event totals summed once per (uav, topic, kind) and per (uav, kind)."""

    def __init__(self, totals: dict[tuple[str, str, str], int]) -> None:
        self.by_stream: Counter[tuple[str, str, str]] = Counter(totals)
        self.by_uav: Counter[tuple[str, str]] = Counter()
        for (uav, _topic, kind), count in totals.items():
            self.by_uav[uav, kind] += count
        self.uavs = {uav for uav, _topic, _kind in totals}

    def stream(self, uav: str, topic: str, kind: str) -> int:
        return self.by_stream[uav, topic, kind]

    def uav(self, uav: str, kind: str) -> int:
        return self.by_uav[uav, kind]


def link_stats(store: Store) -> list[LinkStats]:
    """Per (uav, topic) lines, then one ``topic="*"`` line per UAV, sorted by UAV.

    Linear in streams: every stream's rows come from one query per data table and the link
    events are summed once.
    """
    sums = _EventSums(store.event_totals())
    series_of = store.all_series()
    topics_of: dict[str, list[str]] = {}
    for uav, topic in sorted({(s.uav, s.topic) for s in store.streams()}):
        topics_of.setdefault(uav, []).append(topic)
    out: list[LinkStats] = []
    for uav in sorted(topics_of.keys() | sums.uavs):
        per_topic: list[tuple[LinkStats, list[float]]] = []
        for topic in topics_of.get(uav, []):
            series = series_of.get((uav, topic), [])
            delays = [d for _t, _s, d in series]
            line = _line(uav, topic, len(series), count_drops([(t, s) for t, s, _d in series]),
                         sums.stream(uav, topic, EventKind.DUPLICATE), delays)
            per_topic.append((line, delays))
        out.extend(line for line, _ in per_topic)
        out.append(_uav_line(uav, per_topic, sums))
    return out


def _uav_line(uav: str, per_topic: Iterable[tuple[LinkStats, list[float]]],
              sums: _EventSums) -> LinkStats:
    lines = list(per_topic)
    delays = [d for _, topic_delays in lines for d in topic_delays]
    return _line(
        uav, ALL_TOPICS, sum(s.packets for s, _ in lines), sum(s.drops for s, _ in lines),
        sums.uav(uav, EventKind.DUPLICATE), delays,
        bad_frames=sums.uav(uav, EventKind.BAD_FRAME),
        unknown_code=sums.uav(uav, EventKind.UNKNOWN_CODE),
    )


def format_table(lines: Sequence[LinkStats]) -> str:
    """The statistics as a fixed-width text table (delays in milliseconds)."""
    header = (f"{'uav':<16} {'topic':<16} {'packets':>8} {'drops':>6} {'drop%':>6} {'dups':>5}"
              f" {'mean ms':>8} {'Q1':>7} {'median':>7} {'Q3':>7} {'p95':>7} {'bad':>5}"
              f" {'unk':>4}")
    rows = [header]
    for s in lines:
        delays = [s.delay_mean, s.delay_q1, s.delay_median, s.delay_q3, s.delay_p95]
        ms = " ".join(f"{'-' if d is None else f'{d * 1e3:.1f}':>{w}}"
                      for d, w in zip(delays, (8, 7, 7, 7, 7), strict=True))
        extra = "" if s.bad_frames is None else f" {s.bad_frames:>5} {s.unknown_code:>4}"
        rows.append(f"{s.uav:<16} {s.topic:<16} {s.packets:>8} {s.drops:>6} {s.drop_rate:>6.2f}"
                    f" {s.duplicates:>5} {ms}{extra}")
    return "\n".join(rows)


def plot_delay_map(store: Store, path: str) -> int:
    """Save the delay map: each UAV's NavSatFix positions coloured by delay; return points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    tracks = {}
    for stream in store.streams():
        if stream.type == NAVSATFIX:
            rows = store.query(uav=stream.uav, topic=stream.topic, type=NAVSATFIX)
            points = [(r.fields["longitude"], r.fields["latitude"], r.delay) for r in rows]
            points = [p for p in points if math.isfinite(p[0]) and math.isfinite(p[1])]
            if points:
                tracks[f"{stream.uav} {stream.topic}"] = np.array(points)
    if not tracks:
        raise GroundError(f"no {NAVSATFIX} rows in {store.url}: nothing to plot")
    all_delays = np.concatenate([t[:, 2] for t in tracks.values()])
    fig, ax = plt.subplots(figsize=(8, 6))
    markers = "o^sDvP*X"
    norm = Normalize(float(all_delays.min()) * 1e3, float(all_delays.max()) * 1e3)
    for index, (label, track) in enumerate(sorted(tracks.items())):
        ax.scatter(track[:, 0], track[:, 1], c=track[:, 2] * 1e3, s=12, norm=norm,
                   marker=markers[index % len(markers)], cmap="viridis", label=label)
    fig.colorbar(ScalarMappable(norm=norm, cmap="viridis"), ax=ax, label="delay (ms)")
    ax.set_xlabel("longitude (deg)")
    ax.set_ylabel("latitude (deg)")
    ax.set_title("Packet delay along the flight paths")
    ax.legend(loc="best", fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return int(all_delays.size)
