"""Fixed-wing kinematics: yaw first, then position; cells by rint."""

from __future__ import annotations

import math

import pytest

from uavmesh.plan import Aircraft, cell_of, on_map, wrap_angle


def test_yaw_first_then_position() -> None:
    a = Aircraft(10.0, 20.0, 0.3)
    roll = math.radians(25)
    psi = 0.3 + 9.81 / 2.0 * math.tan(roll) * 0.2
    a.step(roll, 0.2)
    assert a.psi == pytest.approx(psi, abs=1e-15)
    assert a.x == pytest.approx(10.0 + 2.0 * math.cos(psi) * 0.2, abs=1e-15)
    assert a.y == pytest.approx(20.0 + 2.0 * math.sin(psi) * 0.2, abs=1e-15)


def test_straight_flight_and_turn_helpers() -> None:
    a = Aircraft(0.0, 0.0, math.pi / 2)
    for _ in range(5):
        a.step(0.0, 0.2)
    assert (a.x, a.y) == pytest.approx((0.0, 2.0), abs=1e-12)
    assert a.roll_for_turn_rate(a.turn_rate(0.4)) == pytest.approx(0.4)
    before = a.pose
    pose = a.next_pose(0.3, 0.2)
    assert a.pose == before and pose != before
    b = a.copy()
    assert Aircraft(1.0, 2.0, 0.5, speed=3.0, gravity=5.0).copy() == Aircraft(
        1.0, 2.0, 0.5, speed=3.0, gravity=5.0)
    b.step(0.1, 0.2)
    assert a.pose == before


def test_heading_wraps() -> None:
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    a = Aircraft(0.0, 0.0, 3.0)
    a.step(math.radians(40), 0.2)
    assert -math.pi <= a.psi < math.pi


def test_cells_are_centred_on_integers() -> None:
    assert cell_of(2.49, 3.51) == (2, 4)
    assert cell_of(-0.5, 99.5) == (0, 100)  # round half to even, like np.rint
    assert cell_of(-0.51, 0.0) == (-1, 0)
    assert on_map((0, 0), (100, 50)) and on_map((99, 49), (100, 50))
    assert not on_map((100, 0), (100, 50)) and not on_map((0, -1), (100, 50))
    assert not on_map((0, 50), (100, 50)) and not on_map((-1, 0), (100, 50))
    assert Aircraft(99.4, 49.4, 0.0).on_map((100, 50))
    assert Aircraft(-0.4, -0.4, 0.0).on_map((100, 50))  # cell (0, 0)
    assert not Aircraft(99.6, 10.0, 0.0).on_map((100, 50))
    assert not Aircraft(10.0, 49.6, 0.0).on_map((100, 50))
    assert not Aircraft(-0.6, 10.0, 0.0).on_map((100, 50))
    assert not Aircraft(10.0, -0.6, 0.0).on_map((100, 50))
