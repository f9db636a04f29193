"""Preset numbers (docs/planning.md)."""

from __future__ import annotations

import math

import pytest

from uavmesh.plan import PRESETS, THESIS_2022, UAVMESH, Preset, PresetError, get_preset


def test_uavmesh_preset_numbers() -> None:
    p = UAVMESH
    assert p.shape == (100, 50)
    assert (p.speed, p.gravity, p.dt, p.episode_s, p.n_steps) == (2.0, 9.81, 0.2, 100.0, 500)
    assert p.max_roll == pytest.approx(math.radians(40))
    assert (p.footprint_base, p.footprint_amp, p.cov_scale, p.var_floor) == (0.5, 0.45, 20.0, 0.5)
    assert (p.confidence_low, p.confidence_high, p.confidence_mode) == (0.5, 0.95, "scale")
    assert p.gain == "entropy" and p.decays
    assert p.decay_factor == pytest.approx(1 - 0.003 * 0.2)
    assert (p.crash_reward, p.expiry_reward) == (-20.0, 20.0)
    assert p.window_radius == 23 and p.window_size == 46
    assert Preset.window_radius_for(0.95, 0.05, p.speed, p.dt) == 23
    assert p.start_padding == 10.0


def test_thesis_preset_numbers() -> None:
    p = THESIS_2022
    assert p.shape == (50, 100)
    assert (p.confidence_low, p.confidence_high, p.confidence_mode) == (0.0, 1.0, "clip")
    assert (p.footprint_base, p.footprint_amp) == (0.0, 0.95)
    assert p.gain == "confidence" and not p.decays and p.decay_factor == 1.0
    assert (p.crash_reward, p.expiry_reward) == (-20.0, 0.0)
    assert p.n_steps == 500 and p.window_radius == 23


def test_lookup_and_replace() -> None:
    assert get_preset("uavmesh") is UAVMESH and get_preset(THESIS_2022) is THESIS_2022
    assert set(PRESETS) == {"uavmesh", "thesis-2022"}
    with pytest.raises(PresetError):
        get_preset("nope")
    small = UAVMESH.replace(map_x=40, map_y=30, episode_s=10.0)
    assert small.shape == (40, 30) and small.n_steps == 50 and small.name == "uavmesh"
    with pytest.raises(PresetError):
        UAVMESH.replace(map_x=15)  # no room for the start padding
    with pytest.raises(PresetError):
        UAVMESH.replace(max_roll_deg=95.0)
    with pytest.raises(AttributeError):
        UAVMESH.map_x = 3  # type: ignore[misc]
