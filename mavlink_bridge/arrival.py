"""The arrival rule: within a tolerance of the target and slow, for a settle time.

Fed the telemetry one sample at a time by :meth:`mavlink_bridge.vehicle.Vehicle.wait_arrived`,
the same for both backends.
"""

from __future__ import annotations

import math

from mavlink_bridge.field_frame import VehiclePose

__all__ = ["Arrival"]


class Arrival:
    """The arrival rule, fed the telemetry one sample at a time: within the tolerance
    of the target and slow enough, for ``settle_s`` seconds of samples in a row."""

    def __init__(
        self,
        target: tuple[float, float, float],
        tolerance_m: float,
        speed_tolerance_m_s: float,
        settle_s: float,
    ) -> None:
        self.target, self.tolerance_m = target, tolerance_m
        self.speed_tolerance_m_s, self.settle_s = speed_tolerance_m_s, settle_s
        self.distance_m = math.inf
        self.pose: VehiclePose | None = None
        self._inside_since: float | None = None
        self._last_time = -math.inf

    def seen(self, pose: VehiclePose | None) -> bool:
        """Whether the vehicle counts as arrived, given the latest pose."""
        if pose is None or pose.time_s == self._last_time:
            return False  # no new sample since the last look
        self._last_time = pose.time_s
        self.distance_m = math.dist((pose.north_m, pose.east_m, pose.up_m), self.target)
        if self.distance_m > self.tolerance_m or pose.speed_m_s > self.speed_tolerance_m_s:
            self._inside_since = None
            return False
        if self._inside_since is None:
            self._inside_since = pose.time_s
        if pose.time_s - self._inside_since >= self.settle_s:
            self.pose = pose
            return True
        return False
