import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from uavmesh.uav import GpsTime, NoGpsFixError, gps_to_unix, unix_to_gps
from uavmesh.uav.gpstime import GPS_EPOCH_UNIX

T0 = 1_700_000_000.0


def test_gps_epoch_and_leap_seconds() -> None:
    assert unix_to_gps(GPS_EPOCH_UNIX, leap_seconds=0) == 0.0
    assert unix_to_gps(GPS_EPOCH_UNIX) == 18.0
    assert gps_to_unix(unix_to_gps(T0)) == T0


def test_no_fix_raises_and_nominal_falls_back() -> None:
    gps = GpsTime()
    assert not gps.has_fix
    with pytest.raises(NoGpsFixError):
        gps.to_gps(T0)
    assert gps.to_gps_or_nominal(T0) == unix_to_gps(T0)


def test_one_reference_is_an_offset() -> None:
    gps = GpsTime()
    assert gps.add_reference(T0, 1000.0)
    assert gps.to_gps(T0 + 0.25) == pytest.approx(1000.25, abs=1e-9)
    assert gps.to_gps(T0 - 0.5) == pytest.approx(999.5, abs=1e-9)


def test_interpolates_between_the_two_references_around() -> None:
    gps = GpsTime()
    gps.add_reference(T0, 100.0)
    gps.add_reference(T0 + 1.0, 101.001)  # a clock slow by 1000 ppm between these pulses
    gps.add_reference(T0 + 2.0, 102.0)
    assert gps.to_gps(T0 + 0.5) == pytest.approx(100.5005, abs=1e-9)
    assert gps.to_gps(T0 + 1.5) == pytest.approx(101.5005, abs=1e-9)
    assert gps.to_gps(T0 + 1.0) == pytest.approx(101.001, abs=1e-9)


def test_extrapolates_with_the_fitted_rate() -> None:
    gps = GpsTime(window=4)
    rate = 1.0 + 50e-6
    for k in range(10):
        gps.add_reference(T0 + k, 500.0 + k * rate)
    assert gps.rate == pytest.approx(rate, rel=1e-12)
    assert gps.to_gps(T0 + 19.0) == pytest.approx(500.0 + 19 * rate, abs=1e-7)
    assert gps.to_gps(T0 - 5.0) == pytest.approx(500.0 - 5 * rate, abs=1e-7)


def test_before_the_oldest_pulse_extrapolates_the_oldest_rate() -> None:
    # The clock runs +50 ppm for 100 s, then -50 ppm: a time before the first pulse follows
    # the rate of the first pulses; the newest pulses' rate would be 10 ms off here.
    gps = GpsTime()
    system = T0
    for second in range(201):
        assert gps.add_reference(system, 1000.0 + second)
        system += 1.0 / (1.0 + 50e-6) if second < 100 else 1.0 / (1.0 - 50e-6)
    assert gps.to_gps(T0 - 10.0) == pytest.approx(1000.0 - 10.0 * (1.0 + 50e-6), abs=1e-4)


def test_duplicate_and_non_monotonic_pulses_are_ignored() -> None:
    gps = GpsTime()
    assert gps.add_reference(T0, 10.0)
    assert not gps.add_reference(T0, 10.0)  # duplicate: never divided by
    assert not gps.add_reference(T0, 11.0)  # same system time
    assert not gps.add_reference(T0 + 1.0, 10.0)  # same GPS time
    assert not gps.add_reference(T0 - 1.0, 9.0)  # backwards
    assert gps.add_reference(T0 + 1.0, 11.0)
    assert gps.rejected == 4
    assert gps.to_gps(T0 + 0.5) == pytest.approx(10.5)


def test_outlier_pulse_rejected() -> None:
    gps = GpsTime()
    gps.add_reference(T0, 10.0)
    assert not gps.add_reference(T0 + 1.0, 12.0)  # implies a clock rate of 2
    assert gps.references()[-1].gps == 10.0


def test_clock_step_resets_after_consecutive_rejections() -> None:
    gps = GpsTime(reset_after=3)
    for k in range(5):
        gps.add_reference(T0 + k, 100.0 + k)
    # The system clock is stepped back by an hour: every pulse now looks non-monotonic.
    accepted = [gps.add_reference(T0 - 3600 + 5 + k, 105.0 + k) for k in range(4)]
    assert accepted == [False, False, True, True]
    assert gps.resets == 1
    assert gps.to_gps(T0 - 3600 + 7.5) == pytest.approx(107.5, abs=1e-9)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_jitter_and_drift_convert_within_a_millisecond(seed: int) -> None:
    """100 µs PPS jitter, 50 ppm drift: interpolated and extrapolated error under 1 ms."""
    rng = np.random.default_rng(seed)
    drift = 50e-6
    offset = 12.345  # system clock is off by this much at the start
    gps0 = 1_400_000_000.0

    def system_at(true_gps: float) -> float:
        """The drifting system clock's reading at a GPS instant."""
        return T0 + offset + (true_gps - gps0) * (1 + drift)

    gps = GpsTime(window=16)
    for k in range(120):
        edge = gps0 + k
        gps.add_reference(system_at(edge) + rng.normal(0.0, 100e-6), edge)
    inside = gps0 + rng.uniform(0, 119, 500)
    ahead = gps0 + 119 + rng.uniform(0, 10, 200)  # up to 10 s past the last pulse
    errors = [abs(gps.to_gps(system_at(t)) - t) for t in np.concatenate([inside, ahead])]
    assert max(errors) < 1e-3
    assert gps.rate == pytest.approx(1 / (1 + drift), abs=3e-5)  # slope sd ~5e-6 for N=16


@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), max_size=40))
def test_never_raises_on_any_pulse_sequence(pulses: list[tuple[float, float]]) -> None:
    gps = GpsTime(window=3)
    for system, gps_time in pulses:
        gps.add_reference(T0 + system, 1000.0 + gps_time)
    if gps.has_fix:
        value = gps.to_gps(T0 + 0.123)
        assert math.isfinite(value)


def test_two_pulse_window_fits_the_line_through_them() -> None:
    gps = GpsTime(window=2)
    assert gps.rate is None
    gps.add_reference(T0, 100.0)
    gps.add_reference(T0 + 1.0, 101.001)
    assert gps.rate == pytest.approx(1.001, rel=1e-12)
    assert gps.to_gps(T0 + 3.0) == pytest.approx(103.003, abs=1e-9)
    with pytest.raises(ValueError,
                       match=r"^the clock-rate fit needs a window of at least 2 pulses$"):
        GpsTime(window=1)


def test_a_missed_pulse_is_no_outlier_and_interpolates() -> None:
    gps = GpsTime()
    assert gps.add_reference(T0, 100.0)
    assert gps.add_reference(T0 + 2.0, 102.002)  # one pulse missed: 2 s later
    assert gps.to_gps(T0 + 1.0) == pytest.approx(101.001, abs=1e-9)
    assert gps.to_gps_or_nominal(T0 + 1.0) == pytest.approx(101.001, abs=1e-9)
    assert gps.accepted == 2


def test_rate_bound_is_inclusive_and_gps_must_advance() -> None:
    gps = GpsTime(max_rate_error=0.5)
    gps.add_reference(T0, 100.0)
    assert gps.add_reference(T0 + 1.0, 101.5)  # rate exactly 1 + max_rate_error
    lax = GpsTime(max_rate_error=2.0)  # where the rate bound would let it through
    lax.add_reference(T0, 100.0)
    assert not lax.add_reference(T0 + 1.0, 100.0)  # GPS time did not advance
    with pytest.raises(NoGpsFixError, match=r"^no GPS time reference yet$"):
        GpsTime().to_gps(T0)


def test_history_is_bounded_and_interpolation_stays_right() -> None:
    gps = GpsTime(window=4, history=20)
    for k in range(30):
        gps.add_reference(T0 + k, 500.0 + k)
    refs = gps.references()
    assert len(refs) == 20 and refs[0].system == T0 + 10
    assert gps.to_gps(T0 + 25.5) == pytest.approx(525.5, abs=1e-9)


def test_defaults() -> None:
    gps = GpsTime()
    assert (gps.window, gps.reset_after, gps.accepted, gps.rejected, gps.resets) == (16, 5, 0, 0, 0)
    for k in range(3700):
        gps.add_reference(T0 + k, float(k))
    assert len(gps.references()) == 3600 and gps.accepted == 3700


def test_every_clock_step_is_counted() -> None:
    gps = GpsTime(reset_after=2)
    gps.add_reference(T0, 100.0)
    for step in (1, 2):
        for k in range(2):  # pulses 1000 s off the history: a stepped clock
            gps.add_reference(T0 + 1000.0 * step + k, 100.0 + step + k)
    assert gps.resets == 2
