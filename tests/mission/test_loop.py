"""One planning round, synchronously: rows in through the feed callback, plans out."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pytest

from uavmesh.clock import ManualClock
from uavmesh.errors import UavmeshError
from uavmesh.ground.schema import Row
from uavmesh.ground.station import StatusCallback
from uavmesh.mission.config import MissionConfig
from uavmesh.mission.loop import PLAN_TOPIC, LoopSettings, PlannerLoop
from uavmesh.mission.picture import FIX_TYPE, WIND_TYPE, GroundPicture
from uavmesh.mission.planner import RoundPlanner
from uavmesh.mission.tracks import GeoFrame
from uavmesh.mission.world import build_world
from uavmesh.msgs import ROLL_PLAN_TYPE, load_typestore
from uavmesh.plan.presets import get_preset
from uavmesh.plan.wind_estimate import wind_rmse
from uavmesh.radio import DeliveryStatus
from uavmesh.timescale import gps_to_unix
from uavmesh.uav.config import DEFAULT_ORIGIN
from uavmesh.world.sensors import GeoOrigin

GPS0 = 1_400_000_000.0
FRAME = GeoFrame(GeoOrigin(*DEFAULT_ORIGIN))


class Sender:
    """Records what is sent; reports ``status`` to each sender at once (as a loopback
    radio does)."""

    def __init__(self) -> None:
        self.sent: list[tuple[str, str, str, Any]] = []
        self.status: DeliveryStatus | None = DeliveryStatus.SUCCESS
        self.asked_status: list[bool] = []

    def send(self, uav_hostname: str, topic: str, type_name: str, msg: Any, *,
             on_status: StatusCallback | None = None) -> bool:
        if uav_hostname == "uav2":
            raise UavmeshError("uav2 has not registered")
        self.sent.append((uav_hostname, topic, type_name, msg))
        self.asked_status.append(on_status is not None)
        if on_status is not None:
            on_status(self.status)
        return True


def make_loop(tmp_path: Any, **changes: Any) -> tuple[PlannerLoop, Sender, ManualClock]:
    config = MissionConfig(uavs=2, out_dir=tmp_path, **changes)
    preset = get_preset("uavmesh")
    world = build_world(preset, 2, 1)
    picture = GroundPicture(preset, world.prior, FRAME, config.hostnames, GPS0)
    sender, clock = Sender(), ManualClock(gps_to_unix(GPS0))
    loop = PlannerLoop(LoopSettings.of(config), picture, RoundPlanner(preset, 2, "lawnmower"),
                       sender, load_typestore(), clock, truth_wind=world.true_wind(),
                       latency=lambda: 0.3)
    return loop, sender, clock


def feed_straight_flight(loop: PlannerLoop, until: float, uav: str = "uav1",
                         y: float = 25.0) -> None:
    for k in range(int(until / 0.5)):
        t = GPS0 + 0.5 * k
        lat, lon = FRAME.to_geodetic(20.0 + 1.0 * k, y)
        loop.on_row(Row(uav, "gps/fix", FIX_TYPE, t, t + 0.1, 0.1, k,
                        {"latitude": lat, "longitude": lon, "altitude": 500.0}))
        loop.on_row(Row(uav, "wind", WIND_TYPE, t, t + 0.1, 0.1, k,
                        {"u": 0.2, "v": 0.0, "w": 0.0, "airspeed": 20.0}))


def test_a_round_plans_from_the_rows_and_sends_each_plan_once(tmp_path: Any) -> None:
    loop, sender, _clock = make_loop(tmp_path)
    feed_straight_flight(loop, 5.0)
    record = loop.run_round(GPS0 + 5.0, GPS0 + 6.0, 3)
    assert record.sent == ("uav1",) and record.start == pytest.approx(6.0)
    assert len(sender.sent) == 1 and loop.stats.plan_resends == 0  # delivered: no copy
    assert record.poses[1] is None and loop.stats.send_errors == 0  # no fix from uav2
    feed_straight_flight(loop, 8.0, "uav2", 35.0)
    loop.run_round(GPS0 + 7.0, GPS0 + 8.0, 4)
    assert loop.stats.send_errors == 1  # uav2 is unknown to the station: no plan logged
    assert loop.logs["uav2"].plans == [] and loop.stats.plans_sent == {"uav1": 2, "uav2": 0}
    sender.sent = sender.sent[:2]
    assert [s[:3] for s in sender.sent] == [("uav1", PLAN_TOPIC, ROLL_PLAN_TYPE)] * 2
    msg = sender.sent[0][3]
    start = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    assert start == pytest.approx(GPS0 + 6.0, abs=1e-6)
    assert msg.round_id == 3 and msg.dt == pytest.approx(0.2) and len(msg.roll) == 10
    fitted = record.fitted[0]
    assert fitted is not None and fitted.psi == pytest.approx(0.0, abs=0.05)
    pose = record.poses[0]
    # no plan was flying: from its last fix (29, 25) it loiters until the plan starts
    assert pose is not None and math.dist((pose.x, pose.y), (29.0, 25.0)) < 1.6
    assert pose.roll == pytest.approx(math.radians(30.0))
    assert loop.picture.winds and loop.history[-1].entropy_measured > 0
    assert math.isfinite(loop.history[-1].wind_rmse)
    assert loop.logs["uav1"].planned_roll(GPS0 + 6.1) is not None


@pytest.mark.parametrize("copies", [1, 2, 3])
def test_a_plan_reported_undelivered_is_sent_again_up_to_its_copies(tmp_path: Any,
                                                                    copies: int) -> None:
    loop, sender, _clock = make_loop(tmp_path, plan_copies=copies)
    sender.status = DeliveryStatus.NETWORK_ACK_FAILURE
    feed_straight_flight(loop, 5.0)
    loop.run_round(GPS0 + 5.0, GPS0 + 6.0, 0)
    assert [s[0] for s in sender.sent] == ["uav1"] * copies
    assert sender.asked_status == [True] * (copies - 1) + [False]  # no resend after the last
    assert loop.stats.plan_resends == copies - 1 and loop.stats.plans_sent["uav1"] == 1
    assert len({id(s[3]) for s in sender.sent}) == 1  # the same plan each time


@pytest.mark.parametrize("status", [None, DeliveryStatus.ROUTE_NOT_FOUND])
def test_a_plan_is_sent_again_while_its_round_is_young(tmp_path: Any,
                                                       status: DeliveryStatus | None) -> None:
    loop, sender, clock = make_loop(tmp_path, plan_copies=2)
    sender.status = status
    feed_straight_flight(loop, 5.0)
    clock.set(gps_to_unix(GPS0 + 6.0 + 0.49 * loop.config.round_s))  # the status comes late
    loop.run_round(GPS0 + 5.0, GPS0 + 6.0, 0)
    assert len(sender.sent) == 2 and loop.stats.plan_resends == 1
    clock.set(gps_to_unix(GPS0 + 8.0 + 0.51 * loop.config.round_s))  # too late to be worth it
    loop.run_round(GPS0 + 7.0, GPS0 + 8.0, 1)
    assert len(sender.sent) == 3 and loop.stats.plan_resends == 1


def test_no_plan_is_sent_again_after_the_uplink_is_cut(tmp_path: Any) -> None:
    loop, sender, clock = make_loop(tmp_path, plan_copies=3, cut_uplink_at_s=5.5)
    sender.status = DeliveryStatus.NETWORK_ACK_FAILURE
    feed_straight_flight(loop, 5.0)
    clock.set(gps_to_unix(GPS0 + 5.6))  # the failure is reported after the cut
    loop.run_round(GPS0 + 5.0, GPS0 + 6.0, 0)
    assert len(sender.sent) == 1 and loop.stats.plan_resends == 0


def test_the_planner_fits_the_rounds_wind_estimate_as_the_picture_would(tmp_path: Any) -> None:
    loop, _sender, _clock = make_loop(tmp_path)
    feed_straight_flight(loop, 5.0)
    loop.run_round(GPS0 + 5.0, GPS0 + 6.0, 0)
    estimate = loop.picture.estimate
    assert estimate is loop.planner.wind and np.abs(estimate).max() > 0.05
    assert loop.picture.estimate_points == len(loop.picture.winds) > 0
    config = loop.config
    refit = loop.picture.refit_wind(config.wind_points, config.wind_noise)
    np.testing.assert_array_equal(refit, estimate)  # the same bits as fitting it here
    assert loop.history[-1].wind_rmse == wind_rmse(estimate, loop.truth_wind)


def test_no_plans_after_the_uplink_is_cut(tmp_path: Any) -> None:
    loop, sender, _clock = make_loop(tmp_path, cut_uplink_at_s=4.0)
    feed_straight_flight(loop, 5.0)
    record = loop.run_round(GPS0 + 5.0, GPS0 + 6.0, 0)
    assert record.sent == () and sender.sent == []
    assert loop.logs["uav1"].planned_roll(GPS0 + 6.1) is None  # it predicts the loiter


def test_the_end_folds_in_everything_up_to_the_end(tmp_path: Any) -> None:
    loop, _sender, _clock = make_loop(tmp_path)
    feed_straight_flight(loop, 8.0)
    loop.finish(GPS0 + 6.0)
    assert loop.picture.winds and max(t for t, *_ in loop.picture.winds) <= GPS0 + 6.0
    assert loop.picture.steps == 30


class SlowPlanner:
    """A round planner double whose rounds take ``seconds`` of wall time; it reads the loop's
    overrun from inside its round."""

    def __init__(self, inner: RoundPlanner, seconds: float) -> None:
        self.inner, self.seconds = inner, seconds
        self.loop: PlannerLoop | None = None
        self.overrun_inside: float | None = None

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def plan(self, *args: Any) -> Any:
        time.sleep(self.seconds)
        assert self.loop is not None
        self.overrun_inside = self.loop.overrun()
        return self.inner.plan(*args)


def test_planning_that_outgrows_its_round_at_this_rate_is_an_overrun(tmp_path: Any) -> None:
    loop, _sender, clock = make_loop(tmp_path)
    slow = SlowPlanner(loop.planner, 0.2)  # type: ignore[arg-type]
    slow.loop = loop
    loop.planner = slow  # type: ignore[assignment]
    clock.rate = 1.0  # type: ignore[attr-defined]
    assert loop.overrun() == 0.0
    # At the ceiling the overrun is the lag allowed there; a little faster, more.
    for lag in (0.0, 0.3):
        clock.rate = loop.rate_ceiling(lag)  # type: ignore[attr-defined]
        assert loop.overrun() == pytest.approx(lag)
        clock.rate *= 1.1  # type: ignore[attr-defined]
        assert loop.overrun() > lag  # rounds assumed to take 0.05 s fit a 2-s round
    clock.rate = 100.0  # type: ignore[attr-defined]
    # inside the round: its 0.2 s so far are 20 simulated s of a 2-s round (with headroom)
    loop.run_round(GPS0, GPS0 + 2.0, 0)
    assert slow.overrun_inside is not None and slow.overrun_inside > 1.5 * 20.0 - 2.0
    assert loop.overrun() > 0.0  # and the next round is expected to take as long
    clock.rate = 1.0  # type: ignore[attr-defined]
    assert loop.overrun() == 0.0
