"""The terminal value beyond the horizon, the fleet's territory claims and the alone mode."""

from __future__ import annotations

import numpy as np
import pytest

from uavmesh.plan.lookahead import LookaheadConfig, LookaheadPolicy
from uavmesh.plan.lookahead.terminal import TerminalValue, potential_gain
from uavmesh.plan.presets import get_preset
from uavmesh.plan.registry import make_policy

PRESET = get_preset("uavmesh")


@pytest.mark.parametrize("name", ["uavmesh", "thesis-2022"])
def test_potential_gain_is_what_a_peak_measurement_gains(name: str) -> None:
    preset = get_preset(name)
    peak = preset.footprint_base + preset.footprint_amp
    low = preset.confidence_low
    c = np.full(preset.shape, low)
    c[3, 4] = peak + 0.01 if peak < 1 else peak
    g = potential_gain(preset, c)
    assert g[3, 4] == 0.0 and g[0, 0] > 0.0
    if preset.gain == "confidence":
        assert g[0, 0] == pytest.approx(peak - low)
    else:
        def neg_entropy(p: float) -> float:
            return float(p * np.log(p) + (1 - p) * np.log(1 - p))
        assert g[0, 0] == pytest.approx(neg_entropy(peak) - neg_entropy(low))


def test_terminal_value_prefers_unmapped_ground_and_respects_claims() -> None:
    c = np.full(PRESET.shape, 0.5)
    c[:50] = 0.95  # the west half is mapped
    value = TerminalValue(PRESET, c, weight=2.0, radius=3)
    x = np.array([20.0, 80.0, 52.0])
    y = np.array([25.0, 25.0, 25.0])
    west, east, edge = value(x, y)
    assert west == 0.0 and edge < east
    assert east == pytest.approx(2.0)  # unmapped: the most a cell can gain
    claimed = TerminalValue(PRESET, c, weight=2.0, radius=3, claims=[(80, 25)], sigma=5.0)
    near, far = claimed(np.array([80.0, 80.0]), np.array([25.0, 45.0]))
    assert near < 0.2 * east and far > 0.9 * east
    assert np.all(value(np.array([-3.0, 200.0]), np.array([-1.0, 99.0])) >= 0)  # clipped


def test_the_alone_mode_is_a_registered_policy() -> None:
    alone = make_policy("lookahead-alone")
    turns = make_policy("lookahead")
    assert isinstance(alone, LookaheadPolicy) and isinstance(turns, LookaheadPolicy)
    assert not alone.config.shared_belief and turns.config.shared_belief


def test_terminal_settings_are_validated() -> None:
    from uavmesh.plan.errors import PolicyError

    for bad in ({"terminal_weight": -1.0}, {"terminal_radius": -1}, {"territory_sigma": -2.0}):
        with pytest.raises(PolicyError):
            LookaheadConfig(**bad)  # type: ignore[arg-type]


def test_a_mission_round_plans_once_with_the_rounds_budget() -> None:
    from uavmesh.plan.registry import PolicySpec, build_policy

    policy = build_policy("lookahead", PolicySpec(PRESET, round_steps=10), mission=True)
    assert isinstance(policy, LookaheadPolicy)
    default = LookaheadConfig()
    assert policy.config.replan_every == 10
    assert policy.config.candidates == default.round_candidates < default.candidates
    assert LookaheadConfig(horizon=8).for_rounds(10).replan_every == 8
