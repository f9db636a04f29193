import itertools
import threading
import time

from uavmesh.clock import ManualClock, ScaledClock
from uavmesh.uav.executor import Executor


def test_timers_fire_in_due_order_on_a_manual_clock() -> None:
    clock = ManualClock(100.0)
    executor = Executor(clock)
    fired: list[tuple[str, float]] = []
    executor.create_timer(1.0, lambda: fired.append(("a", clock.now())))
    executor.create_timer(0.4, lambda: fired.append(("b", clock.now())))
    clock.set(101.0)
    assert executor.run_due() == 3  # b at 100.4 and 100.8, a at 101.0 (run at 101 here)
    assert [name for name, _ in fired] == ["b", "b", "a"]


def test_first_defaults_to_one_period_and_can_be_set() -> None:
    clock = ManualClock(0.0)
    executor = Executor(clock)
    calls: list[str] = []
    executor.create_timer(2.0, lambda: calls.append("late"))
    executor.create_timer(2.0, lambda: calls.append("now"), first=0.0)
    executor.run_due()
    assert calls == ["now"]
    assert executor.next_due() == 2.0


def test_cancel_and_one_shot() -> None:
    clock = ManualClock(0.0)
    executor = Executor(clock)
    calls: list[int] = []
    timer = executor.create_timer(1.0, lambda: calls.append(1))
    executor.call_later(0.5, lambda: calls.append(2))
    clock.set(1.0)
    executor.run_due()
    timer.cancel()
    clock.set(5.0)
    executor.run_due()
    assert calls == [2, 1]
    assert executor.next_due() is None


def test_a_late_executor_catches_up_a_little_and_skips_a_lot() -> None:
    clock = ManualClock(0.0)
    executor = Executor(clock)
    calls: list[float] = []
    timer = executor.create_timer(1.0, lambda: calls.append(clock.now()))
    clock.set(5.5)
    executor.run_due()
    assert len(calls) == 5  # every period up to 5.0 fires
    clock.set(1000.5)
    executor.run_due()
    assert len(calls) == 6  # 995 periods behind: one call, then the schedule jumps ahead
    assert timer.due == 1001.0


def test_callback_errors_go_to_the_handler_and_the_timer_keeps_running() -> None:
    clock = ManualClock(0.0)
    executor = Executor(clock)
    errors: list[BaseException] = []

    def boom() -> None:
        raise RuntimeError("sensor bug")

    executor.create_timer(1.0, boom, on_error=errors.append)
    clock.set(3.0)
    for t in (1.0, 2.0, 3.0):
        executor.run_due(t)
    assert [str(e) for e in errors] == ["sensor bug"] * 3


def test_threaded_executor_follows_a_manual_clock() -> None:
    clock = ManualClock(0.0)
    executor = Executor(clock)
    fired = threading.Event()
    count: list[int] = []

    def tick() -> None:
        count.append(1)
        if len(count) == 3:
            fired.set()

    executor.create_timer(1.0, tick)
    executor.start()
    try:
        time.sleep(0.05)
        assert count == []  # the clock has not moved
        clock.advance(3.0)
        assert fired.wait(5.0)
    finally:
        executor.stop()
    assert not executor.running


def test_threaded_executor_on_a_scaled_clock() -> None:
    clock = ScaledClock(rate=50.0)
    executor = Executor(clock)
    done = threading.Event()
    ticks: list[float] = []

    def tick() -> None:
        ticks.append(clock.now())
        if len(ticks) == 5:
            done.set()

    executor.create_timer(1.0, tick)  # 1 simulated second = 20 ms of real time
    executor.start()
    try:
        assert done.wait(10.0)
    finally:
        executor.stop()
    assert all(b > a for a, b in itertools.pairwise(ticks))

