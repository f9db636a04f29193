"""The ground's picture: rows in, located measurements on the belief, wind estimate."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmesh.ground.schema import Row
from uavmesh.mission.picture import FIX_TYPE, GAS_TYPE, WIND_TYPE, GroundPicture
from uavmesh.mission.tracks import GeoFrame
from uavmesh.plan.presets import get_preset
from uavmesh.uav.config import DEFAULT_ORIGIN
from uavmesh.world.sensors import GeoOrigin

FRAME = GeoFrame(GeoOrigin(*DEFAULT_ORIGIN))
PRESET = get_preset("uavmesh")
GPS0 = 1_000_000.0


def row(type_name: str, t: float, uav: str = "uav1", **fields: Any) -> Row:
    topic = {FIX_TYPE: "gps/fix", WIND_TYPE: "wind", GAS_TYPE: "gas"}.get(type_name, "pth")
    return Row(uav, topic, type_name, t, t + 0.1, 0.1, 0, fields)


def fix(t: float, x: float, y: float, uav: str = "uav1") -> Row:
    lat, lon = FRAME.to_geodetic(x, y)
    return row(FIX_TYPE, t, uav, latitude=lat, longitude=lon, altitude=500.0)


def picture() -> GroundPicture:
    prior = np.full(PRESET.shape, 0.6)
    return GroundPicture(PRESET, prior, FRAME, ["uav1", "uav2"], GPS0)


def test_winds_are_located_between_fixes_and_measured_on_the_belief() -> None:
    p = picture()
    p.add_row(fix(GPS0 + 1.0, 10.0, 20.0))
    p.add_row(row(WIND_TYPE, GPS0 + 1.5, u=0.2, v=-0.1, w=0.0, airspeed=20.0))
    assert p.update(GPS0 + 1.6) == 0  # no fix after the sample yet: it waits
    p.add_row(fix(GPS0 + 2.0, 12.0, 20.0))
    assert p.update(GPS0 + 2.1) == 1
    ((t, x, y, u, v),) = p.winds
    assert (t, x, y, u, v) == pytest.approx((GPS0 + 1.5, 11.0, 20.0, 0.2, -0.1), abs=1e-6)
    assert (x, y, u, v) == pytest.approx((11.0, 20.0, 0.2, -0.1), abs=1e-6)
    assert p.belief.confidence[11, 20] == pytest.approx(0.95)
    assert p.entropy_measured() > 0
    assert p.last_wind_time("uav1") == pytest.approx(GPS0 + 1.5)


def test_a_sample_without_a_later_fix_is_extrapolated_after_the_hold() -> None:
    p = picture()
    p.add_row(fix(GPS0 + 1.0, 10.0, 20.0))
    p.add_row(fix(GPS0 + 1.5, 11.0, 20.0))
    p.add_row(row(WIND_TYPE, GPS0 + 1.8, u=0.1, v=0.1, w=0.0, airspeed=20.0))
    p.add_row(row(WIND_TYPE, GPS0 + 9.0, u=0.1, v=0.1, w=0.0, airspeed=20.0))
    p.update(GPS0 + 1.9)
    assert not p.winds
    p.update(GPS0 + 12.0)  # both held past the hold time: the near one is extrapolated
    assert len(p.winds) == 1 and p.winds[0][1] == pytest.approx(11.6)
    assert p.counters.unlocated == 1


def test_off_map_samples_unknown_uavs_and_other_types_are_counted() -> None:
    p = picture()
    p.add_row(fix(GPS0 + 1.0, -5.0, 20.0))
    p.add_row(fix(GPS0 + 2.0, -4.0, 20.0))
    p.add_row(row(WIND_TYPE, GPS0 + 1.5, u=0.1, v=0.1, w=0.0, airspeed=20.0))
    p.add_row(row(GAS_TYPE, GPS0 + 1.5, uav="stranger", sensor_id=1, ppm=3.0))
    p.add_row(row("environ_msgs/msg/Pth", GPS0 + 1.5, serial=1, pressure=950.0,
                  temperature=10.0, humidity=50.0))
    p.update(GPS0 + 2.5)
    assert p.counters.off_map == 1 and p.counters.ignored == 2 and not p.winds


def test_gas_samples_are_kept_with_their_positions() -> None:
    p = picture()
    p.add_row(fix(GPS0 + 1.0, 30.0, 20.0, "uav2"))
    p.add_row(fix(GPS0 + 2.0, 30.0, 22.0, "uav2"))
    p.add_row(row(GAS_TYPE, GPS0 + 1.5, uav="uav2", sensor_id=1, ppm=4.5))
    p.update(GPS0 + 2.5)
    assert p.gas_array() == pytest.approx(np.array([[30.0, 21.0, 4.5]]))


def test_the_belief_decays_with_mission_time() -> None:
    p = picture()
    before = p.belief.entropy()
    p.update(GPS0 + 10.0)
    assert p.steps == 50
    assert p.belief.entropy() > before and p.entropy_removed() < 0


def test_the_wind_estimate_fits_the_received_winds() -> None:
    p = picture()
    for k in range(40):
        t = GPS0 + k * 0.5
        p.add_row(fix(t, 5.0 + 2.0 * k, 25.0))
        p.add_row(row(WIND_TYPE, t, u=0.3, v=-0.2, w=0.0, airspeed=20.0))
    p.update(GPS0 + 30.0)
    est = p.refit_wind(150, 0.02)
    assert est.shape == (2, *PRESET.shape) and p.estimate_points == 40
    assert est[:, 40, 25] == pytest.approx([0.3, -0.2], abs=0.02)
    assert abs(est[0, 40, 0]) < 0.3  # far from the track it falls back towards 0


def test_information_gain_is_zero_without_measurements_though_the_map_decays() -> None:
    p = picture()
    p.update(GPS0 + 10.0)
    assert p.entropy_removed() < 0 and p.information_gain() == 0.0


def test_information_gain_is_what_measured_beats_unmeasured_by() -> None:
    from uavmesh.plan.belief import BeliefMap

    p = picture()
    for k in range(20):
        t = GPS0 + k * 0.5
        p.add_row(fix(t, 10.0 + 2.0 * k, 25.0))
        p.add_row(row(WIND_TYPE, t, u=0.3, v=-0.2, w=0.0, airspeed=20.0))
    p.update(GPS0 + 30.0)
    assert p.counters.winds > 0
    unmeasured = BeliefMap.from_preset(PRESET, np.full(PRESET.shape, 0.6))
    for _ in range(p.steps):
        unmeasured.decay()
    expected = (unmeasured.entropy() - p.belief.entropy()) / p.initial_entropy
    assert expected > 0 and p.information_gain() == pytest.approx(expected)
    assert p.information_gain() > p.entropy_removed()  # net of decay is the harsher number


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([1.0, 2.0, 2.5, 3.0]), st.sampled_from([3.0, 4.4]),
                          st.floats(0, 49), st.floats(-1, 1), st.floats(-1, 1)),
                min_size=1, max_size=40),
       st.lists(st.integers(1, 8), min_size=1, max_size=10))
def test_wind_measurements_keep_time_order_as_winds_arrive_in_batches(
        winds: list[tuple[float, float, float, float, float]], batches: list[int]) -> None:
    p = picture()
    at = 0
    for size in [*batches, len(winds)]:  # out of order across batches, ties in time
        p.winds.extend(winds[at:at + size])
        at += size
        if not p.winds:
            continue
        expected = np.array(sorted(p.winds))[:, 1:]
        expected[:, :2] = np.rint(expected[:, :2])
        np.testing.assert_array_equal(p.wind_measurements(), expected)
