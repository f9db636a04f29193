"""BeliefMap: footprint, update, decay, entropy and gain against docs/planning.md's formulas."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.plan.formulas import entropy, footprint
from uavmesh.plan import (
    THESIS_2022,
    UAVMESH,
    BeliefMap,
    Preset,
    StateError,
    binary_entropy,
    footprint_variances,
)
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
        assert not f.flags.writeable
        assert full[cx, cy] == pytest.approx(0.95)
    # the box reaches cutoff_sigmas standard deviations each way: var (6, 2) -> 13 and 7 cells
    assert b.footprint_box(50, 25, 0.3, -0.1)[:2] == (slice(37, 64), slice(18, 33))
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


def test_footprint_variances_follow_the_wind_with_a_floor() -> None:
    assert footprint_variances(0.1, -0.02) == (pytest.approx(2.0), 0.5)
    assert footprint_variances(-0.3, 0.0, cov_scale=10.0, var_floor=0.2) == (
        pytest.approx(3.0),
        0.2,
    )
    b = BeliefMap(np.full((4, 4), 0.5), cov_scale=4.0, var_floor=0.25)
    assert b.variances(0.5, -0.01) == (pytest.approx(2.0), 0.25)


def test_binary_entropy_computes_in_float64() -> None:
    c32 = np.array([0.3, 0.999], dtype=np.float32)
    h = binary_entropy(c32)
    assert h.dtype == np.float64
    assert h == pytest.approx(binary_entropy(c32.astype(np.float64)), rel=1e-15)


def test_footprints_are_cached_per_cell_and_wind_with_their_entropy() -> None:
    b = uav_map()
    fp = b.footprint_at(10, 12, 0.2, -0.1)
    assert b.footprint_at(10, 12, 0.2, -0.1) is fp
    assert b.footprint_at(10, 12, 0.2, -0.2) is not fp
    assert fp.neg_entropy is None  # filled on first use
    b.preview(10, 12, 0.2, -0.1)
    hf = fp.neg_entropy
    assert hf is not None and not hf.flags.writeable
    np.testing.assert_allclose(hf, -binary_entropy(fp.f), rtol=1e-13)
    b.measure(10, 12, 0.2, -0.1)
    assert fp.neg_entropy is hf


def test_cells_off_either_edge_are_refused_with_the_cell() -> None:
    b = uav_map()  # (100, 50)
    for cx, cy in [(100, 0), (0, 50), (-1, 0), (0, -1)]:
        with pytest.raises(StateError, match=rf"cell \({cx}, {cy}\) is off the \(100, 50\) map"):
            b.measure(cx, cy, 0.1, 0.1)
        with pytest.raises(StateError):
            b.preview(cx, cy, 0.1, 0.1)
    b.measure(99, 49, 0.1, 0.1)


def test_copy_has_its_own_scratch_for_the_whole_map_entropy() -> None:
    b = uav_map()
    twin = b.copy()
    twin.decay()
    assert twin.entropy() == pytest.approx(entropy(twin.confidence), rel=1e-12)
    b.decay()
    assert b.entropy() == pytest.approx(twin.entropy(), rel=1e-15)


def test_entropy_gain_below_half_uses_the_exact_entropy_change() -> None:
    """Entropy gain with a footprint base under 0.5: H is not monotone, so no shortcut."""
    params = dict(footprint_base=0.1, footprint_amp=0.8, gain="entropy")
    c = np.random.default_rng(5).uniform(0.1, 0.95, size=(30, 20))
    b = BeliefMap(c, **params)  # type: ignore[arg-type]
    h0 = b.entropy()
    for cx, cy, u, v in [(10, 10, 0.2, 0.1), (11, 10, 0.2, 0.1), (25, 3, 0.0, 0.4)]:
        preset = dataclasses.replace(UAVMESH, footprint_base=0.1, footprint_amp=0.8)
        new = np.maximum(b.confidence, footprint(preset, b.shape, cx, cy, u, v))
        expected = entropy(b.confidence) - entropy(new)
        assert b.preview(cx, cy, u, v) == pytest.approx(expected, rel=1e-9, abs=1e-12)
        assert b.measure(cx, cy, u, v) == pytest.approx(expected, rel=1e-9, abs=1e-12)
        h0 -= expected
        assert b.entropy() == pytest.approx(h0, rel=1e-9)
        assert b.entropy() == pytest.approx(entropy(b.confidence), rel=1e-9)


def test_decay_of_a_map_with_certain_cells_keeps_exact_ones_finite() -> None:
    """A peak of 1 (confidence gain) can write exact 1s after a decay cleared the 0s and 1s."""
    c = np.zeros((20, 20))
    c[:5] = 1.0
    b = BeliefMap(c, footprint_base=0.0, footprint_amp=1.0, gain="confidence", decay_factor=0.9)
    b.decay()
    assert b.confidence.min() > 0.0 and b.confidence.max() < 1.0
    assert b.entropy() == pytest.approx(entropy(b.confidence), rel=1e-12)
    b.measure(10, 10, 0.1, 0.1)
    assert b.confidence[10, 10] == 1.0
    assert b.entropy() == pytest.approx(entropy(b.confidence), rel=1e-9)


def test_constructor_defaults_are_the_uavmesh_footprint() -> None:
    b = BeliefMap(np.full((4, 3), 0.5))
    params = (b.footprint_base, b.footprint_amp, b.cov_scale, b.var_floor, b.cutoff_sigmas)
    assert params == (0.5, 0.45, 20.0, 0.5, 5.5)
    assert (b.gain_kind, b.decay_factor) == ("entropy", 1.0)
    assert repr(b) == "BeliefMap(shape=(4, 3), gain='entropy', decay_factor=1.0)"


FOOTPRINT_RANGE = r"the footprint needs 0 <= base <= base \+ amp <= 1"


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"gain": "variance"}, "unknown gain kind 'variance'"),
        ({"var_floor": 0.0}, "var_floor must be > 0"),
        ({"cutoff_sigmas": 0.0}, "cutoff_sigmas must be > 0"),
        ({"footprint_base": -0.1, "gain": "confidence"}, FOOTPRINT_RANGE),
        ({"footprint_amp": -0.1}, FOOTPRINT_RANGE),
        ({"footprint_base": 0.6, "footprint_amp": 0.5}, FOOTPRINT_RANGE),
        ({"footprint_amp": 0.5}, "the entropy gain needs a footprint peak < 1"),
        ({"decay_factor": 0.0}, r"decay_factor must be in \(0, 1\]"),
        ({"decay_factor": 1.01}, r"decay_factor must be in \(0, 1\]"),
    ],
)
def test_constructor_refuses_bad_parameters_saying_which(
    params: dict[str, object], message: str
) -> None:
    with pytest.raises(StateError, match=f"^{message}$"):
        BeliefMap(np.full((4, 4), 0.5), **params)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "params",
    [
        {"var_floor": 1e-9, "cutoff_sigmas": 0.5},
        {"footprint_base": 0.0, "footprint_amp": 1.0, "gain": "confidence"},
        {"decay_factor": 1e-6},
        {"footprint_base": 0.5, "footprint_amp": 0.0},
    ],
)
def test_constructor_accepts_the_edges_of_each_range(params: dict[str, object]) -> None:
    b = BeliefMap(np.full((4, 4), 0.5), **params)  # type: ignore[arg-type]
    assert b.measure(1, 1, 0.0, 0.0) >= 0.0


def test_from_preset_takes_every_parameter_of_the_preset() -> None:
    preset = dataclasses.replace(
        THESIS_2022,
        footprint_base=0.1,
        footprint_amp=0.7,
        cov_scale=7.0,
        var_floor=0.3,
        cutoff_sigmas=4.0,
        decay_rate=0.5,
    )
    b = BeliefMap.from_preset(preset, np.full((6, 5), 0.2))
    assert (b.footprint_base, b.footprint_amp, b.cov_scale, b.var_floor, b.cutoff_sigmas) == (
        0.1,
        0.7,
        7.0,
        0.3,
        4.0,
    )
    assert (b.gain_kind, b.decay_factor) == (preset.gain, preset.decay_factor)
    assert b.decay_factor == pytest.approx(0.9)


@pytest.mark.parametrize(
    ("confidence", "message"),
    [
        (np.full((0, 5), 0.5), r"confidence must be a 2-D \(X, Y\) array, got shape \(0, 5\)"),
        (np.full((5, 0), 0.5), r"confidence must be a 2-D \(X, Y\) array, got shape \(5, 0\)"),
        (np.full((5,), 0.5), r"confidence must be a 2-D \(X, Y\) array, got shape \(5,\)"),
        (np.array([[0.5, np.nan]]), "confidence contains NaN or infinite values"),
        (np.array([[0.5, np.inf]]), "confidence contains NaN or infinite values"),
        (np.array([[0.5, 0.4]]), r"confidence must lie in \[0.5, 1\], got \[0.4, 0.5\]"),
        (np.array([[0.5, 1.0]]), "the entropy gain needs confidence < 1"),
    ],
)
def test_set_confidence_refuses_saying_why(confidence: np.ndarray, message: str) -> None:
    with pytest.raises(StateError, match=f"^{message}$"):
        BeliefMap(confidence)


def test_confidence_gain_maps_hold_values_up_to_one_only() -> None:
    with pytest.raises(StateError, match=r"^confidence must lie in \[0.0, 1\], got \[0.2, 1.5\]$"):
        BeliefMap.from_preset(THESIS_2022, np.array([[0.2, 1.5]]))


def test_single_row_and_column_maps_are_maps() -> None:
    for shape in [(1, 5), (5, 1), (1, 1)]:
        b = BeliefMap(np.full(shape, 0.5))
        assert b.measure(0, 0, 0.0, 0.0) > 0.0
        assert b.entropy() == pytest.approx(entropy(b.confidence), rel=1e-12)


def test_confidence_is_stored_in_float64() -> None:
    b = BeliefMap(np.full((6, 4), 0.6, dtype=np.float32))
    assert b.confidence.dtype == np.float64
    assert b.entropy() == pytest.approx(entropy(np.full((6, 4), np.float64(np.float32(0.6)))))


@pytest.mark.parametrize(("cx", "cy"), [(0, 0), (9, 6), (0, 6), (9, 0)])
def test_a_footprint_wider_than_the_map_covers_it_from_any_corner(cx: int, cy: int) -> None:
    b = BeliefMap.from_preset(UAVMESH, np.full((10, 7), 0.5))
    full = b.footprint(cx, cy, 1.0, -1.0)  # variance 20 cells²: 24 cells to the cutoff
    np.testing.assert_allclose(full, footprint(UAVMESH, (10, 7), cx, cy, 1.0, -1.0), rtol=1e-14)


@pytest.mark.parametrize("certain", [0.0, 1.0])
def test_maps_with_exact_zeros_or_exact_ones_have_finite_entropy(certain: float) -> None:
    c = np.full((20, 30), 0.5)
    c[3:6, 4:9] = certain
    b = BeliefMap.from_preset(THESIS_2022, c)
    assert b.entropy() == pytest.approx(entropy(c), rel=1e-12)
    b.measure(15, 20, 0.3, 0.1)
    assert np.isfinite(b.entropy())
    assert b.entropy() == pytest.approx(entropy(b.confidence), rel=1e-9)


@pytest.mark.parametrize("clone", [copy.deepcopy, lambda b: pickle.loads(pickle.dumps(b))])
def test_deepcopy_and_pickle_keep_the_map_one_array(clone: object) -> None:
    b = uav_map()
    b.measure(40, 20, 0.2, 0.1)
    twin = clone(b)  # type: ignore[operator]
    assert twin.measure(10, 10, 0.2, 0.2) == b.copy().measure(10, 10, 0.2, 0.2) > 0.0
    assert twin.measure(10, 10, 0.2, 0.2) == 0.0  # the same measurement again gains nothing
    assert twin.entropy() == pytest.approx(entropy(twin.confidence), rel=1e-12)
    with pytest.raises(ValueError):
        twin.confidence[0, 0] = 0.9
    assert b.preview(10, 10, 0.2, 0.2) > 0.0  # the original is untouched


@pytest.mark.parametrize("preset", [UAVMESH, THESIS_2022])
def test_raising_to_footprints_is_measuring_one_by_one(preset: Preset) -> None:
    p = preset.replace(map_x=30, map_y=20, start_padding=4.0)
    rng = np.random.default_rng(8)
    prior = rng.uniform(p.confidence_low, p.confidence_high, p.shape)
    wind = rng.normal(0.0, 0.4, (2, *p.shape))
    cells = [(3, 4), (4, 4), (4, 5), (20, 15), (4, 4), (29, 0)]
    one_by_one = BeliefMap.from_preset(p, prior)
    one_by_one.decay()
    at_once = one_by_one.copy()
    for cx, cy in cells:
        one_by_one.measure(cx, cy, float(wind[0, cx, cy]), float(wind[1, cx, cy]))
    at_once.raise_to_footprints(cells, wind)
    np.testing.assert_array_equal(at_once.confidence, one_by_one.confidence)
    np.testing.assert_array_equal(at_once._q, one_by_one._q)
    assert at_once.entropy() == pytest.approx(one_by_one.entropy(), rel=1e-12)
    with pytest.raises(StateError):
        at_once.raise_to_footprints([(30, 0)], wind)
