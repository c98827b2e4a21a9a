"""The position target a vehicle flies through the link, and how it is kept flying.

Both backends use it where they fly plain MAVLink targets: pymavlink always, MAVSDK on
ArduPilot (whose Offboard plugin streams setpoints at 20 Hz, and each one restarts
ArduCopter's path to the target: docs/mavlink.md).

A target is SET_POSITION_TARGET_LOCAL_NED in the vehicle's local frame, position and
yaw only (docs/mavlink.md). The two families keep it differently: PX4 flies it in
OFFBOARD, which needs a stream (:meth:`PositionTarget.stream`, at 20 Hz) or it fails
safe; ArduPilot flies it in GUIDED, where a target holds until replaced and re-sending
the same one restarts the path, so it is re-sent only when the approach stalled
(:meth:`PositionTarget.resend_if_stalled`: a lost packet).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from mavlink_bridge.dialect import mav
from mavlink_bridge.link import Link

NedM = tuple[float, float, float]

__all__ = ["PositionTarget"]

_POSITION_ONLY = (
    mav.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
_STALL_S = 1.0  # without progress for this long, a GUIDED target counts as lost


class PositionTarget:
    """The local-frame position target of one vehicle, and its sending.

    Parameters
    ----------
    link : Link
    system_id : callable
        The vehicle's system id.
    local_position : callable
        The latest local position, ``(north_m, east_m, down_m)`` (None before the first).

    Attributes
    ----------
    setpoint : (north_m, east_m, down_m, yaw_rad) or None
        In the vehicle's local NED frame; yaw NaN to leave the heading alone. None:
        nothing to fly (stops the stream).
    """

    def __init__(
        self,
        link: Link,
        *,
        system_id: Callable[[], int],
        local_position: Callable[[], NedM | None],
    ) -> None:
        self.setpoint: tuple[float, float, float, float] | None = None
        self._link = link
        self._system_id = system_id
        self._local_position = local_position
        self._boot_s = time.monotonic()
        self._sent_s = -math.inf  # last send, or last progress check
        self._sent_distance_m = math.inf

    def send(self) -> None:
        """Send the setpoint now (nothing if there is none)."""
        if self.setpoint is None:
            return
        n, e, d, yaw = self.setpoint
        self._sent_s, self._sent_distance_m = time.monotonic(), self.distance_m()
        mask = _POSITION_ONLY | (mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE if math.isnan(yaw) else 0)
        self._link.mav.set_position_target_local_ned_send(
            int((time.monotonic() - self._boot_s) * 1e3) & 0xFFFFFFFF,
            self._system_id(), mav.MAV_COMP_ID_AUTOPILOT1, mav.MAV_FRAME_LOCAL_NED, mask,
            n, e, d, 0, 0, 0, 0, 0, 0, 0.0 if math.isnan(yaw) else yaw, 0,
        )  # fmt: skip

    def distance_m(self) -> float:
        """From the latest local position to the setpoint (inf without either)."""
        local = self._local_position()
        if local is None or self.setpoint is None:
            return math.inf
        return math.dist(self.setpoint[:3], local)

    def stream(self) -> None:
        """PX4: called at the stream's rate, whatever the mode — a gap while a mode
        switch is confirmed would trip PX4's offboard-loss failsafe."""
        self.send()

    def keep(self, stream: bool) -> None:
        """Called at the keeping period: :meth:`stream` (PX4) or
        :meth:`resend_if_stalled` (ArduPilot)."""
        if self.setpoint is None:
            return
        if stream:
            self.stream()
        else:
            self.resend_if_stalled()

    def resend_if_stalled(self) -> None:
        """ArduPilot: re-send only if the approach made no progress for a second and
        the vehicle is not there yet (a lost packet)."""
        if time.monotonic() - self._sent_s <= _STALL_S:
            return
        d = self.distance_m()
        if d > 0.3 and d > self._sent_distance_m - 0.05:
            self.send()
        else:
            self._sent_s, self._sent_distance_m = time.monotonic(), d
