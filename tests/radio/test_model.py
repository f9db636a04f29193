"""The link model and its calibration against the thesis measurements."""

from __future__ import annotations

import pytest

from uavmesh.radio.emulator import LinkModel


def test_calibration_point_to_point_and_relay() -> None:
    model = LinkModel()
    assert model.unicast_loss([3000.0]) == pytest.approx(0.073, abs=0.0005)
    assert model.unicast_loss([1500.0, 1500.0]) == pytest.approx(0.008, abs=0.0003)


def test_near_certain_within_1km_and_nothing_beyond_range() -> None:
    model = LinkModel()
    assert model.unicast_loss([1000.0]) < 1e-3
    assert model.unicast_loss([4000.0]) < 1.0
    assert model.unicast_loss([4000.1]) == 1.0
    assert model.hop_delivery(5000.0, 10) == 0.0


def test_loss_grows_with_distance() -> None:
    model = LinkModel()
    losses = [model.unicast_loss([d]) for d in range(100, 4001, 100)]
    assert losses == sorted(losses)


def test_range_scales_the_curve() -> None:
    assert LinkModel(max_range_m=2000.0).unicast_loss([1500.0]) == pytest.approx(
        LinkModel().unicast_loss([3000.0])
    )


def test_retries_help() -> None:
    model = LinkModel()
    assert model.unicast_loss([3000.0], mesh_retries=0) > model.unicast_loss([3000.0])


def test_airtime_and_rssi() -> None:
    model = LinkModel()
    assert model.airtime(256) == pytest.approx((256 + 30) * 8 / 200_000)
    assert LinkModel(data_rate_bps=10_000).airtime(10) > model.airtime(10)
    assert model.rssi_dbm(4000.0) == pytest.approx(-101.0)
    assert model.rssi_dbm(100.0) > model.rssi_dbm(1000.0)


def test_link_cost_prefers_relay_for_long_links() -> None:
    model = LinkModel()
    direct = model.link_cost(3000.0, 10)
    relay = 2 * model.link_cost(1500.0, 10)
    assert relay < direct


@pytest.mark.parametrize(
    "kwargs", [{"max_range_m": 0}, {"attempt_error_at_max": 1.0}, {"hop_delay_s": -1}]
)
def test_validation(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        LinkModel(**kwargs)  # type: ignore[arg-type]
