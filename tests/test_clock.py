"""The clocks: real, scaled and manual time, and how a thread waits on each."""

import threading
import time

import pytest

from uavmesh.clock import Clock, ManualClock, MonotonicClock, ScaledClock, SystemClock


@pytest.mark.parametrize(
    "clock", [SystemClock(), MonotonicClock(), ScaledClock(2.0), ManualClock()], ids=repr
)
def test_every_clock_is_a_clock(clock: Clock) -> None:
    assert isinstance(clock, Clock)


def test_real_clocks_read_the_host() -> None:
    assert abs(SystemClock().now() - time.time()) < 1.0
    assert abs(MonotonicClock().now() - time.monotonic()) < 1.0


def test_a_real_clock_sleeps_until_the_deadline_or_the_wake() -> None:
    clock, wake = MonotonicClock(), threading.Event()
    deadline = clock.now() + 0.05
    clock.sleep_until(deadline, wake)
    assert clock.now() >= deadline
    wake.set()
    started = time.monotonic()
    clock.sleep_until(clock.now() + 60.0, wake)
    assert time.monotonic() - started < 1.0


def test_a_scaled_clock_runs_faster_from_its_start() -> None:
    clock = ScaledClock(100.0, start=1000.0)
    first = clock.now()
    assert 1000.0 <= first < 1010.0
    real = time.monotonic()
    clock.sleep_until(first + 5.0, threading.Event())  # 5 simulated seconds: ~50 ms
    assert clock.now() >= first + 5.0
    assert time.monotonic() - real < 2.5


def test_a_scaled_clock_restarts_from_a_new_start() -> None:
    clock = ScaledClock(10.0, start=0.0)
    clock.restart(500.0)
    assert 500.0 <= clock.now() < 510.0
    clock.restart()
    assert abs(clock.now() - time.time()) < 10.0


def test_a_scaled_clock_needs_a_positive_rate() -> None:
    with pytest.raises(ValueError, match="rate"):
        ScaledClock(rate=0)


def test_a_manual_clock_moves_only_forward_when_told() -> None:
    clock = ManualClock(5.0)
    assert clock.now() == 5.0
    assert clock.advance(1.5) == 6.5
    clock.set(10.0)
    assert clock.now() == 10.0
    with pytest.raises(ValueError):
        clock.set(4.0)
    with pytest.raises(ValueError):
        clock.advance(-1)
    assert clock.now() == 10.0
    assert ManualClock().now() == 0.0
    assert repr(clock) == "ManualClock(now=10.0)"


def test_a_manual_clock_can_start_before_any_time() -> None:
    clock = ManualClock(float("-inf"))  # a replay: the first frame's time moves it
    clock.set(-1e9)
    assert clock.now() == -1e9


def test_sleeping_on_a_manual_clock_past_the_deadline_returns_at_once() -> None:
    clock, wake = ManualClock(10.0), threading.Event()
    clock.sleep_until(10.0, wake)
    assert not wake.is_set()


def _sleeper(clock: ManualClock, deadline: float, wake: threading.Event) -> threading.Thread:
    thread = threading.Thread(target=clock.sleep_until, args=(deadline, wake), daemon=True)
    thread.start()
    time.sleep(0.05)  # let it register as a waiter
    return thread


def test_moving_a_manual_clock_wakes_its_sleepers() -> None:
    """A sleeper is woken (its event set) whenever the time moves, deadline reached or not."""
    clock, wake = ManualClock(0.0), threading.Event()
    thread = _sleeper(clock, 100.0, wake)
    assert thread.is_alive()  # the clock has not moved
    clock.advance(1.0)
    thread.join(2.0)
    assert not thread.is_alive() and wake.is_set()

    wake.clear()
    thread = _sleeper(clock, 100.0, wake)
    clock.set(100.0)
    thread.join(2.0)
    assert not thread.is_alive()


def test_the_wake_event_ends_a_manual_sleep() -> None:
    clock, wake = ManualClock(0.0), threading.Event()
    thread = _sleeper(clock, 100.0, wake)
    wake.set()
    thread.join(2.0)
    assert not thread.is_alive() and clock.now() == 0.0


def test_a_scaled_clock_changes_rate_without_a_jump() -> None:
    clock = ScaledClock(rate=1000.0, start=0.0)
    before = clock.now()
    clock.set_rate(1.0)
    after = clock.now()
    assert 0.0 <= after - before < 1.0  # continuous: no jump at the change
    t = clock.now()
    assert clock.monotonic_at(t + 1.0) - clock.monotonic_at(t) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        clock.set_rate(0.0)


def test_a_sleeper_follows_a_rate_change() -> None:
    clock = ScaledClock(rate=1.0, start=0.0)
    wake = threading.Event()
    deadline = clock.now() + 100.0  # 100 s at x1
    done = threading.Event()
    worker = threading.Thread(target=lambda: (clock.sleep_until(deadline, wake), done.set()))
    worker.start()
    clock.set_rate(1000.0)  # now 0.1 s of wall time
    assert done.wait(10.0)
    worker.join()
    assert clock.now() >= deadline
