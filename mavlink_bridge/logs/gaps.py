"""Dropouts in a stream of samples, reported (never interpolated over).

A gap is a silence between two samples longer than ``max(min_gap_s, factor × the
log's usual period)``; the usual period is the median interval of the first samples.
"""

from __future__ import annotations

import statistics

from mavlink_bridge.logs.records import Gap, VehicleSample

__all__ = ["GapFinder"]

_LEARN = 50  # intervals that set the usual period


class GapFinder:
    """Feed samples in time order; :meth:`feed` returns the gap a sample ends, if any.

    Parameters
    ----------
    min_gap_s : float
        No silence shorter than this is a gap, however fast the log's rate.
    factor : float
        A gap is this many usual periods at least.
    """

    def __init__(self, min_gap_s: float = 1.0, factor: float = 5.0) -> None:
        self.min_gap_s, self.factor = min_gap_s, factor
        self._last: float | None = None
        self._intervals: list[float] = []
        self._period_s: float | None = None

    def threshold_s(self) -> float:
        period = self._period_s
        if period is None and self._intervals:
            period = statistics.median(self._intervals)
        return self.min_gap_s if period is None else max(self.min_gap_s, self.factor * period)

    def feed(self, sample: VehicleSample) -> Gap | None:
        last, self._last = self._last, sample.time_s
        if last is None:
            return None
        dt = sample.time_s - last
        if self._period_s is None and dt >= 0:
            self._intervals.append(dt)
            if len(self._intervals) == _LEARN:
                self._period_s = statistics.median(self._intervals)
        return Gap(last, sample.time_s) if dt > self.threshold_s() else None
