"""BeliefMap: footprint, update, decay, entropy and gain against docs/planning.md's formulas."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.plan.formulas import entropy, footprint
from uavmesh.plan import THESIS_2022, UAVMESH, BeliefMap, StateError, binary_entropy
from uavmesh.world import random_confidence


def uav_map(seed: int = 0, shape: tuple[int, int] = (100, 50)) -> BeliefMap:
    return BeliefMap.from_preset(UAVMESH, random_confidence(np.random.default_rng(seed), shape))


def thesis_map(seed: int = 0) -> BeliefMap:
    c = random_confidence(np.random.default_rng(seed), (50, 100), low=0.0, high=1.0, mode="clip")
    return BeliefMap.from_preset(THESIS_2022, c)


def test_footprint_matches_formula_everywhere() -> None:
    b = uav_map()
    for cx, cy, u, v in [
        (50, 25, 0.3, -0.1),
        (0, 0, 0.0, 0.0),
        (99, 49, -0.45, 0.5),
        (3, 40, 0.7, 0.02),
    ]:
        full = b.footprint(cx, cy, u, v)
        ref = footprint(UAVMESH, (100, 50), cx, cy, u, v)
        np.testing.assert_allclose(full, ref, rtol=0, atol=2e-7)  # cut beyond 5.5 sigma
        xs, ys, f = b.footprint_box(cx, cy, u, v)
        np.testing.assert_allclose(f, ref[xs, ys], rtol=1e-14, atol=0)
        assert full[cx, cy] == pytest.approx(0.95)
    # a calm cell still gets a footprint (variance floor 0.5 cell²)
    f = b.footprint(10, 10, 0.0, 0.0)
    assert f[11, 10] == pytest.approx(0.5 + 0.45 * np.exp(-1.0))


@pytest.mark.parametrize("kind", ["uavmesh", "thesis"])
def test_measure_equals_whole_map_formula(kind: str) -> None:
    b = uav_map(1) if kind == "uavmesh" else thesis_map(1)
    preset = UAVMESH if kind == "uavmesh" else THESIS_2022
    rng = np.random.default_rng(7)
    c = b.confidence.copy()
    for _ in range(40):
        cx, cy = int(rng.integers(0, b.shape[0])), int(rng.integers(0, b.shape[1]))
        u, v = rng.uniform(-0.6, 0.6, size=2)
        new = np.maximum(c, footprint(preset, b.shape, cx, cy, u, v))
        expected = entropy(c) - entropy(new) if preset.gain == "entropy" else float(np.sum(new - c))
        got = b.measure(cx, cy, float(u), float(v))
        assert got == pytest.approx(expected, rel=1e-9, abs=1e-9)
        np.testing.assert_allclose(b.confidence, new, rtol=0, atol=3e-7)
        c = b.confidence.copy()
        assert b.entropy() == pytest.approx(entropy(c), rel=1e-12)


def test_decay_formula_and_entropy_cache() -> None:
    b = BeliefMap.from_preset(UAVMESH, random_confidence(np.random.default_rng(2), (100, 50)))
    c0 = b.confidence.copy()
    k = UAVMESH.decay_factor
    b.decay()
    np.testing.assert_allclose(b.confidence, 0.5 + (c0 - 0.5) * k, rtol=1e-15)
    for step in range(30):
        b.decay()
        b.measure(20 + step, 25, 0.2, 0.3)
        assert b.entropy() == pytest.approx(entropy(b.confidence), rel=1e-12)
    t = thesis_map()
    before = t.confidence.copy()
    t.decay()
    np.testing.assert_array_equal(t.confidence, before)


def test_preview_equals_measure_exactly() -> None:
    for b in (uav_map(3), thesis_map(3)):
        for cx, cy, u, v in [(30, 20, 0.2, 0.4), (30, 21, 0.2, 0.4), (5, 5, 0.0, 0.1)]:
            plain = b.preview(cx, cy, u, v)
            after_decay = b.preview(cx, cy, u, v, decayed=True)
            twin = b.copy()
            twin.decay()
            assert twin.measure(cx, cy, u, v) == after_decay
            assert b.copy().measure(cx, cy, u, v) == plain
            b.measure(cx, cy, u, v)


def test_copy_is_independent() -> None:
    b = uav_map()
    c = b.copy()
    c.measure(10, 10, 0.3, 0.3)
    c.decay()
    assert not np.array_equal(b.confidence, c.confidence)
    assert b.entropy() == pytest.approx(entropy(b.confidence))


def test_confidence_is_read_only_and_validated() -> None:
    b = uav_map()
    with pytest.raises(ValueError):
        b.confidence[0, 0] = 0.9
    with pytest.raises(StateError):
        BeliefMap.from_preset(UAVMESH, np.full((10, 10), 0.3))  # below "knows nothing"
    with pytest.raises(StateError):
        BeliefMap.from_preset(UAVMESH, np.full((10, 10), 1.0))
    with pytest.raises(StateError):
        BeliefMap.from_preset(UAVMESH, np.full((10,), 0.6))
    with pytest.raises(StateError):
        b.measure(100, 0, 0.1, 0.1)
    with pytest.raises(StateError):
        BeliefMap(np.full((4, 4), 0.5), footprint_amp=0.5)  # peak 1 breaks the entropy gain


def test_thesis_map_with_exact_zeros_and_ones() -> None:
    c = np.zeros((50, 100))
    c[:10] = 1.0
    b = BeliefMap.from_preset(THESIS_2022, c)
    assert b.entropy() == pytest.approx(0.0, abs=1e-12)
    g = b.measure(30, 50, 0.2, 0.2)
    assert g > 0 and np.isfinite(b.entropy())
    assert b.entropy() == pytest.approx(entropy(b.confidence), rel=1e-9)
    assert binary_entropy([0.0, 0.5, 1.0]) == pytest.approx([0.0, np.log(2), 0.0])


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    cx=st.integers(0, 29),
    cy=st.integers(0, 19),
    u=st.floats(-1.0, 1.0),
    v=st.floats(-1.0, 1.0),
)
def test_measurement_never_lowers_confidence_and_gains_are_nonnegative(
    seed: int, cx: int, cy: int, u: float, v: float
) -> None:
    c = np.random.default_rng(seed).uniform(0.5, 0.95, size=(30, 20))
    b = BeliefMap.from_preset(UAVMESH, c)
    g = b.measure(cx, cy, u, v)
    assert g >= 0.0
    assert np.all(b.confidence >= c)
    assert b.confidence[cx, cy] == pytest.approx(max(c[cx, cy], 0.95))
