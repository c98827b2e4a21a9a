"""Dropouts are found against the log's own rate, with a floor."""

from mavlink_bridge.logs.gaps import GapFinder
from mavlink_bridge.logs.records import Gap, VehicleSample

NAN = float("nan")


def _at(t: float) -> VehicleSample:
    return VehicleSample(t, 1, NAN, NAN, NAN, NAN, None, None, NAN, NAN, NAN, None, None, "x")


def _gaps(times, **kw):
    finder = GapFinder(**kw)
    return [g for g in (finder.feed(_at(t)) for t in times) if g is not None]


def test_a_silence_of_several_periods_is_a_gap_a_late_sample_is_not():
    times = (
        [k * 0.25 for k in range(60)] + [14.75 + 1.0] + [15.75 + 2.5 + k * 0.25 for k in range(5)]
    )
    assert _gaps(times) == [Gap(15.75, 18.25)]  # 1 s is late, 2.5 s is a dropout
    assert _gaps(times)[0].duration_s == 2.5


def test_a_fast_log_has_a_floor_a_slow_one_its_own_threshold():
    fast = [k * 0.02 for k in range(100)] + [1.98 + 0.5]  # 25 periods, but only 0.5 s
    assert _gaps(fast) == []
    slow = [k * 1.0 for k in range(60)] + [59 + 4.0, 63 + 6.0]  # 1 Hz: 4 s late, 6 s a gap
    assert _gaps(slow) == [Gap(63.0, 69.0)]
