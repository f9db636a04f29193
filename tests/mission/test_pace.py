"""The pacer: the clock slows while the pipeline lags and speeds up again, within bounds."""

from __future__ import annotations

import itertools

import pytest

from uavmesh.mission.pace import LagSignals, PaceConfig, Pacer, planner_lag


class FakeClock:
    """A rate clock whose time the test sets."""

    def __init__(self, rate: float) -> None:
        self.rate = rate
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def set_rate(self, rate: float) -> None:
        self.rate = rate


def pacer(lags: list[float], max_rate: float = 10.0) -> tuple[Pacer, FakeClock]:
    """A pacer whose looks are a simulated second apart (past each slow-down's recovery)."""
    clock = FakeClock(max_rate)
    it = iter(lags)
    config = PaceConfig(max_rate=max_rate, min_rate=0.5, period_wall_s=0.0)

    def lag() -> float:
        clock.t += config.recovery_s
        return next(it)

    return Pacer(clock, config, lag), clock


def test_a_lag_cuts_the_rate_and_a_caught_up_pipeline_grows_it_back_to_the_cap() -> None:
    p, _clock = pacer([5.0] * 3 + [0.0] * 40)
    rates = [p.update() for _ in range(43)]
    assert rates[:3] == pytest.approx([6.0, 3.6, 2.16])
    assert all(b > a for a, b in itertools.pairwise(rates[2:11]))
    assert max(rates) == 10.0 and rates[-1] == 10.0  # never above --speed
    assert p.slowed == 3


def test_the_rate_never_drops_below_the_floor_and_holds_in_the_dead_band() -> None:
    p, _clock = pacer([9.0] * 20 + [0.45] * 5)
    rates = [p.update() for _ in range(25)]
    assert min(rates) == 0.5
    assert rates[-5:] == [0.5] * 5  # 0.45 s is between caught-up (0.3) and behind (0.6)


def test_a_fixed_pace_never_changes() -> None:
    clock = FakeClock(1.0)
    p = Pacer(clock, PaceConfig(max_rate=1.0, min_rate=1.0, period_wall_s=0.0), lambda: 99.0)
    assert [p.update() for _ in range(5)] == [1.0] * 5 and p.config.fixed


def test_achieved_speed_is_simulated_over_wall_time() -> None:
    clock = FakeClock(4.0)
    p = Pacer(clock, PaceConfig(max_rate=4.0, period_wall_s=0.0), lambda: 0.0)
    assert p.achieved() is None
    p.update()
    clock.t = 1e6  # a million simulated seconds in the few microseconds since
    achieved = p.achieved()
    assert achieved is not None and achieved > 1e6


@pytest.mark.parametrize("bad", [
    {"max_rate": 1.0, "recovery_s": -1.0}, {"max_rate": 1.0, "min_rate": 2.0},
    {"max_rate": 1.0, "behind_s": 0.1, "caught_up_s": 0.2},
    {"max_rate": 1.0, "slow_factor": 1.5}, {"max_rate": 0.0},
])
def test_bad_pace_settings_are_refused(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="pace needs"):
        PaceConfig(**bad)


def test_a_new_late_round_counts_as_a_round_behind_once() -> None:
    late = [0]
    lag = planner_lag(lambda: late[0], 2.0)
    assert lag() == 0.0
    late[0] = 1
    assert lag() == 2.0 and lag() == 0.0


def test_a_slow_start_begins_at_the_initial_rate_and_grows() -> None:
    clock = FakeClock(5.0)
    config = PaceConfig(max_rate=5.0, min_rate=0.5, initial_rate=1.0, period_wall_s=0.0)
    p = Pacer(clock, config, lambda: 0.0)
    assert clock.rate == 1.0
    rates = [p.update() for _ in range(20)]
    assert rates[0] == pytest.approx(config.start_factor) and rates[-1] == 5.0


def test_each_slow_down_is_put_down_to_the_signal_that_lagged_most() -> None:
    queueing = iter([2.0, 0.0, 0.0, 0.1] + [0.0] * 10)
    backlog = iter([0.5, 3.0, 0.0, 0.9] + [0.0] * 10)
    signals = LagSignals({"ground queueing": lambda: next(queueing),
                          "on-board backlog": lambda: next(backlog)})
    clock = FakeClock(10.0)
    p = Pacer(clock, PaceConfig(max_rate=10.0, period_wall_s=0.0, recovery_s=0.0), signals)
    rates = [p.update() for _ in range(4)]
    assert rates[:2] == pytest.approx([6.0, 3.6])  # the larger signal decides each look
    assert rates[2] > rates[1] and rates[3] < rates[2]
    assert p.slowed == 3 and p.slowed_by == {"ground queueing": 1, "on-board backlog": 2}
    assert [s.lag for s in p.history] == [2.0, 3.0, 0.0, 0.9]


def test_no_signals_no_lag() -> None:
    signals = LagSignals({})
    assert signals() == 0.0 and signals.worst is None


def test_a_ceiling_holds_the_rate_without_counting_a_slow_down() -> None:
    clock = FakeClock(2.0)
    tops = iter([4.0] * 12 + [3.0] * 3 + [0.1])
    asked: list[float] = []

    def ceiling(lag: float) -> float:
        asked.append(lag)
        return next(tops)

    config = PaceConfig(max_rate=10.0, min_rate=0.5, period_wall_s=0.0, initial_rate=2.0)
    p = Pacer(clock, config, lambda: 0.0, ceilings={"planning time": ceiling})
    rates = [p.update() for _ in range(16)]
    assert rates[0] == pytest.approx(3.0) and max(rates) == 4.0  # grows, then held there
    assert rates[12:15] == [3.0] * 3 and rates[-1] == 0.5  # follows it down, to the floor
    assert p.slowed == 0 and not p.slowed_by  # a lag cuts; a ceiling only holds
    assert asked == [config.caught_up_s] * 16


def test_a_lag_still_cuts_below_a_ceiling() -> None:
    clock = FakeClock(8.0)
    config = PaceConfig(max_rate=10.0, min_rate=0.5, period_wall_s=0.0, initial_rate=8.0)
    p = Pacer(clock, config, iter([5.0, 0.0]).__next__, ceilings={"c": lambda _lag: 9.0})
    assert p.update() == pytest.approx(4.8) and p.slowed == 1
    assert p.update() == pytest.approx(4.8 * 1.15)


def test_the_slow_start_grows_fast_until_the_first_slow_down_then_gently() -> None:
    clock = FakeClock(1.0)
    config = PaceConfig(max_rate=100.0, min_rate=0.5, period_wall_s=0.0, initial_rate=1.0)
    p = Pacer(clock, config, iter([0.0] * 4 + [5.0] + [0.0] * 3).__next__)
    rates = [p.update() for _ in range(8)]
    assert rates[:4] == pytest.approx([1.5, 2.25, 3.375, 5.0625])
    assert rates[4] == pytest.approx(5.0625 * 0.6)
    assert rates[5:] == pytest.approx([rates[4] * 1.15**k for k in (1, 2, 3)])


def test_growth_is_gentle_near_the_rate_that_fell_behind_and_fast_away_from_it() -> None:
    clock = FakeClock(1.0)
    config = PaceConfig(max_rate=100.0, min_rate=0.5, period_wall_s=0.0, initial_rate=1.0)
    p = Pacer(clock, config, iter([0.0, 5.0] + [0.0] * 12).__next__)
    rates = [p.update() for _ in range(14)]
    assert rates[:2] == pytest.approx([1.5, 0.9])  # a start-up that fell behind at x1.5
    gentle = [r for r in rates[2:] if r < 1.5 * 1.5]
    assert gentle == pytest.approx([0.9 * 1.15**k for k in range(1, len(gentle) + 1)])
    fast = rates[2 + len(gentle):]
    assert fast[0] == pytest.approx(gentle[-1] * 1.15)  # the step that leaves the band
    assert fast[1:] == pytest.approx([fast[0] * 1.5**k for k in range(1, len(fast))])
    assert fast[-1] > 15.0  # x1.5 a look again, well past the start-up's trouble


def test_a_lag_cuts_once_then_holds_the_rate_while_its_backlog_drains() -> None:
    clock = FakeClock(8.0)
    config = PaceConfig(max_rate=10.0, min_rate=0.5, period_wall_s=0.0, initial_rate=8.0)
    lags = iter([2.0, 1.5, 1.2, 0.9, 0.8, 0.0])

    def lag() -> float:
        clock.t += 0.3  # simulated seconds between looks
        return next(lags)

    p = Pacer(clock, config, lag)
    rates = [p.update() for _ in range(6)]
    # one cut; the same backlog, still draining in the next simulated second, holds the rate;
    # a lag still there a second after the cut cuts again
    assert rates[:5] == pytest.approx([4.8, 4.8, 4.8, 4.8, 4.8 * 0.6]) and p.slowed == 2
    assert rates[5] > rates[4]
