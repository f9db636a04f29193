"""LinkCounts: what the pacer and the fleet table count per aircraft from stored rows."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from uavmesh.ground.linkcounts import RECENT_DELAYS, LinkCounts
from uavmesh.ground.schema import Row


def row(topic: str, seq: int, t_rx: float, delay: float) -> Row:
    return Row("uav1", topic, "x", t_rx - delay, t_rx, delay, seq, {})


def test_nothing_counted_before_the_first_row() -> None:
    counts = LinkCounts()
    assert (counts.packets, counts.drops, counts.last_heard) == (0, 0, None)
    assert counts.delay_quantiles() == (None, None)


def test_gaps_in_each_topics_seq_are_drops_and_topics_do_not_mix() -> None:
    counts = LinkCounts()
    for seq in (0, 1, 4):  # 2 and 3 lost
        counts.add(row("wind", seq, 10.0 + seq, 0.2))
    for seq in (0, 1, 2):  # another topic's seq starts at 0 again: no gap
        counts.add(row("gas", seq, 20.0 + seq, 0.2))
    assert counts.packets == 6
    assert counts.drops == 2


def test_last_heard_is_the_newest_reception_even_out_of_order() -> None:
    counts = LinkCounts()
    counts.add(row("wind", 1, 12.0, 0.1))
    counts.add(row("wind", 0, 11.0, 0.1))
    assert counts.last_heard == 12.0


def test_delay_quantiles_cover_only_the_recent_rows() -> None:
    counts = LinkCounts()
    for seq in range(RECENT_DELAYS):
        counts.add(row("wind", seq, float(seq), 9.0))
    for seq in range(RECENT_DELAYS, 2 * RECENT_DELAYS):
        counts.add(row("wind", seq, float(seq), 0.5 + (seq % 2)))
    p50, p95 = counts.delay_quantiles()
    assert p50 == pytest.approx(1.0)
    assert p95 == pytest.approx(1.5)


@given(st.lists(st.floats(0.0, 1e4, allow_nan=False), min_size=1, max_size=2 * RECENT_DELAYS),
       st.floats(0.0, 100.0))
def test_a_delay_quantile_is_numpys_percentile_of_the_recent_delays(
        delays: list[float], percent: float) -> None:
    counts = LinkCounts()
    for seq, delay in enumerate(delays):
        counts.add(row("wind", seq, 1e4 + seq, delay))
    recent = delays[-RECENT_DELAYS:]
    assert counts.delay_quantile(percent) == pytest.approx(
        float(np.percentile(recent, percent)), rel=1e-12, abs=1e-9)


def test_a_new_row_moves_the_quantiles_read_before_it() -> None:
    counts = LinkCounts()
    counts.add(row("wind", 0, 10.0, 1.0))
    assert counts.delay_quantile(50.0) == 1.0  # sorted once, read again below
    counts.add(row("wind", 1, 11.0, 3.0))
    assert counts.delay_quantiles() == (2.0, pytest.approx(2.9))
