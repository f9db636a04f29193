"""Link-statistics arithmetic: the per-stream percentiles agree with numpy's."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from uavmesh.ground.stats import percentile

DELAYS = st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=1, max_size=60)


@given(DELAYS, st.sampled_from([0, 25, 50, 75, 95, 100]))
def test_percentile_is_numpys_linear_method(delays: list[float], q: int) -> None:
    assert percentile(sorted(delays), q) == pytest.approx(np.percentile(delays, q),
                                                          rel=1e-9, abs=1e-6)


def test_percentile_of_one_and_two_values() -> None:
    assert percentile([0.5], 95) == 0.5
    assert percentile([1.0, 3.0], 25) == 1.5 and percentile([1.0, 3.0], 100) == 3.0
