"""Positions from received fixes: lat/lon back to cells, interpolation, pose from commands."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmesh.mission.predict import CommandLog, Pose, estimate_pose, extrapolate
from uavmesh.mission.tracks import Fix, GeoFrame, UavTrack
from uavmesh.plan.aircraft import Aircraft
from uavmesh.sim import Plan
from uavmesh.sim.failsafe import SafeLoiter
from uavmesh.uav.config import DEFAULT_ORIGIN
from uavmesh.world.sensors import GeoOrigin

FRAME = GeoFrame(GeoOrigin(*DEFAULT_ORIGIN))


def test_cells_round_trip_through_latitude_and_longitude() -> None:
    for x, y in [(0.0, 0.0), (12.3, 45.6), (99.0, 49.0), (-5.0, 60.0)]:
        lat, lon = FRAME.to_geodetic(x, y)
        assert FRAME.to_cells(lat, lon) == pytest.approx((x, y), abs=1e-6)


def test_positions_are_interpolated_and_briefly_extrapolated() -> None:
    track = UavTrack(max_extrapolation_s=1.0)
    assert track.position_at(1.0) is None and track.heading() is None
    for t, x in [(2.0, 4.0), (1.0, 2.0), (3.0, 6.0), (2.0, 99.0)]:  # out of order, a repeat
        track.add(t, x, 10.0)
    assert [f.t for f in track.fixes] == [1.0, 2.0, 3.0]
    assert track.position_at(1.5) == pytest.approx((3.0, 10.0))
    assert track.position_at(3.5) == pytest.approx((7.0, 10.0))
    assert track.position_at(0.5) == pytest.approx((1.0, 10.0))
    assert track.position_at(5.0) is None
    assert track.covers(2.5) and not track.covers(3.5)
    assert track.heading() == pytest.approx(0.0)


def _fixes(rolls: list[float], pose: tuple[float, float, float], t0: float, dt: float,
           every: int, noise: float, rng: np.random.Generator) -> list[Fix]:
    a = Aircraft(*pose)
    out = [Fix(t0, a.x, a.y)]
    for k, roll in enumerate(rolls, start=1):
        a.step(roll, dt)
        if k % every == 0:
            out.append(Fix(t0 + k * dt, a.x + rng.normal(0, noise), a.y + rng.normal(0, noise)))
    return out


def test_the_pose_of_a_turning_aircraft_is_fitted_from_fixes_and_commands() -> None:
    rng = np.random.default_rng(1)
    dt = 0.2
    loiter = SafeLoiter((100, 50))
    log = CommandLog(loiter, dt)
    rolls = [0.6] * 10 + [-0.3] * 10
    log.add(Plan(100.0, dt, tuple(rolls[:10]), 0))
    log.add(Plan(102.0, dt, tuple(rolls[10:]), 1))
    fixes = _fixes(rolls, (30.0, 20.0, 1.0), 100.0, dt, every=2, noise=0.05, rng=rng)
    truth = Aircraft(30.0, 20.0, 1.0)
    for roll in rolls:
        truth.step(roll, dt)
    pose = estimate_pose(fixes, log)
    assert pose is not None and pose.t == pytest.approx(104.0)
    assert (pose.x, pose.y) == pytest.approx((truth.x, truth.y), abs=0.1)
    assert math.remainder(pose.psi - truth.psi, 2 * math.pi) == pytest.approx(0.0, abs=0.06)
    # the chord between the last two fixes alone is far off while the aircraft turns hard
    chord = math.atan2(fixes[-1].y - fixes[-2].y, fixes[-1].x - fixes[-2].x)
    assert abs(math.remainder(chord - truth.psi, 2 * math.pi)) > 0.1


def test_extrapolation_flies_the_sent_plan_then_the_loiter() -> None:
    dt = 0.2
    loiter = SafeLoiter((100, 50))
    log = CommandLog(loiter, dt)
    log.add(Plan(10.0, dt, (0.2,) * 10, 0))
    at, steps = extrapolate(Pose(10.0, 50.0, 25.0, 0.0, 0.2), 13.0, log)
    assert at.t == pytest.approx(13.0) and len(steps) == 15
    assert [s.roll for s in steps[:10]] == [0.2] * 10
    assert all(s.roll == pytest.approx(loiter.loiter_roll) for s in steps[10:])
    a = Aircraft(50.0, 25.0, 0.0)
    for s in steps:
        a.step(s.roll, dt)
    assert (at.x, at.y, at.psi) == pytest.approx((a.x, a.y, a.psi))


def test_estimates_with_too_few_fixes() -> None:
    log = CommandLog(SafeLoiter((100, 50)), 0.2)
    assert estimate_pose([], log) is None
    pose = estimate_pose([Fix(1.0, 5.0, 6.0)], log)
    assert pose is not None and (pose.x, pose.y) == (5.0, 6.0)


def test_a_lost_plan_is_recognised_from_the_fixes() -> None:
    """The aircraft never got round 1 and loitered: the fixes show it, the estimate follows."""
    rng = np.random.default_rng(4)
    dt = 0.2
    loiter = SafeLoiter((100, 50))
    log = CommandLog(loiter, dt, phase=100.0)
    first, lost = (0.0,) * 10, (-0.6,) * 10
    log.add(Plan(100.0, dt, first, 0))
    log.add(Plan(102.0, dt, lost, 1))
    flown = [*first] + [loiter.loiter_roll] * 8  # round 1 lost: the loiter (a left turn)
    fixes = _fixes(flown, (40.0, 25.0, 0.5), 100.0, dt, every=2, noise=0.03, rng=rng)
    truth = Aircraft(40.0, 25.0, 0.5)
    for roll in flown:
        truth.step(roll, dt)
    pose = estimate_pose(fixes, log)
    assert pose is not None
    assert log.lost == {Plan(102.0, dt, lost, 1)}
    assert (pose.x, pose.y) == pytest.approx((truth.x, truth.y), abs=0.1)
    assert math.remainder(pose.psi - truth.psi, 2 * math.pi) == pytest.approx(0.0, abs=0.1)
    assert log.planned_roll(102.5) is None  # it now predicts the loiter there
