"""The stub's failsafes: what the vehicle does on its own when things go wrong.

In the air: low battery (return to launch), a geofence breach (return) and
ground-station loss (no GCS heartbeat for the timeout: hold, then return), in that
order of precedence and one at a time. Only the link failsafe ends, when a ground
station is heard again (the vehicle stays in the mode the failsafe chose). On the
ground: disarming a vehicle left idle there (:class:`AutoDisarm`). Times are vehicle
time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

from lattice_sim.stub_vehicle.flavours import Behaviour

__all__ = [
    "PREFLIGHT_DISARM_S",
    "AutoDisarm",
    "Failsafe",
    "FailsafeAction",
    "Failsafes",
    "heartbeats_to_lose",
    "idle_on_ground",
]

PREFLIGHT_DISARM_S = 10.0
"""An armed vehicle that never took off disarms after this long (PX4's COM_DISARM_PRFLT)."""


def heartbeats_to_lose(loss: float) -> int:
    """Heartbeats in a row the data-link failsafe waits for: 3, or enough that losing
    them all to a random ``loss`` has a chance below 1e-6 (a lossy radio is no lost
    ground station)."""
    if loss <= 0.0:
        return 3
    if loss >= 1.0:
        return 3  # nothing gets through: the link is as good as cut
    return max(3, math.ceil(math.log(1e-6) / math.log(loss)))


class Failsafe(Enum):
    LOW_BATTERY = "battery"
    GEOFENCE = "fence"
    LINK_HOLD = "link-hold"
    LINK_RTL = "link-rtl"


@dataclass(frozen=True)
class FailsafeAction:
    """What a failsafe that just triggered does: say ``text``, start ``behaviour``."""

    failsafe: Failsafe
    text: str
    behaviour: Behaviour


_ACTIONS = {
    Failsafe.LOW_BATTERY: FailsafeAction(
        Failsafe.LOW_BATTERY, "Failsafe: low battery, returning", Behaviour.RTL
    ),
    Failsafe.GEOFENCE: FailsafeAction(
        Failsafe.GEOFENCE, "Failsafe: geofence breached, returning", Behaviour.RTL
    ),
    Failsafe.LINK_HOLD: FailsafeAction(
        Failsafe.LINK_HOLD, "Failsafe: ground station lost, holding", Behaviour.HOLD
    ),
    Failsafe.LINK_RTL: FailsafeAction(
        Failsafe.LINK_RTL, "Failsafe: ground station lost, returning", Behaviour.RTL
    ),
}
_LINK = (Failsafe.LINK_HOLD, Failsafe.LINK_RTL)


class Failsafes:
    """The failsafe state of one vehicle.

    Parameters
    ----------
    low_battery : float
        Remaining charge (0–1) below which it returns.
    gcs_timeout_s : float
        Vehicle time without a ground-station heartbeat (once one was seen) after which
        it holds.
    gcs_rtl_after_s : float
        Vehicle time holding for the lost link after which it returns.
    """

    def __init__(self, low_battery: float, gcs_timeout_s: float, gcs_rtl_after_s: float) -> None:
        self.low_battery = low_battery
        self.gcs_timeout_s = gcs_timeout_s
        self.gcs_rtl_after_s = gcs_rtl_after_s
        self.active: Failsafe | None = None
        self._since_s = 0.0
        self._gcs_seen_s: float | None = None

    def gcs_heartbeat(self, time_s: float) -> bool:
        """A ground station was heard at ``time_s``; True when that ends a link failsafe."""
        regained = self.active in _LINK
        if regained:
            self.active = None
        self._gcs_seen_s = time_s
        return regained

    def check(
        self, time_s: float, battery: float, outside_fence: Callable[[], bool]
    ) -> FailsafeAction | None:
        """The failsafe that triggers now, if one does (call only while airborne).

        Parameters
        ----------
        time_s : float
        battery : float
            Remaining charge, 0–1.
        outside_fence : callable
            Whether the vehicle is outside the geofence (asked only when it matters).
        """
        if self.active is None and battery < self.low_battery:
            return self._trigger(Failsafe.LOW_BATTERY, time_s)
        if self.active is None and outside_fence():
            return self._trigger(Failsafe.GEOFENCE, time_s)
        seen = self._gcs_seen_s
        if seen is None or time_s - seen <= self.gcs_timeout_s:
            return None
        if self.active is None:
            return self._trigger(Failsafe.LINK_HOLD, time_s)
        if self.active is Failsafe.LINK_HOLD and time_s - self._since_s > self.gcs_rtl_after_s:
            return self._trigger(Failsafe.LINK_RTL, time_s)
        return None

    def _trigger(self, failsafe: Failsafe, time_s: float) -> FailsafeAction:
        if failsafe is Failsafe.LINK_HOLD:
            self._since_s = time_s
        self.active = failsafe
        return _ACTIONS[failsafe]


# Behaviours in which a vehicle whose target is on the ground is idle there.
_IDLE_ON_GROUND = (Behaviour.HOLD, Behaviour.GUIDED)


def idle_on_ground(
    on_ground: bool, behaviour: Behaviour, target_position: np.ndarray | None
) -> bool:
    """Whether a vehicle is idle on the ground, as :class:`AutoDisarm` needs it: on
    the ground and landing, or holding or guided to a target on the ground (NED,
    ``target_position[2] >= 0``), so not about to take off."""
    return on_ground and (
        behaviour is Behaviour.LAND
        or (
            behaviour in _IDLE_ON_GROUND and target_position is not None and target_position[2] >= 0
        )
    )


class AutoDisarm:
    """Disarms a vehicle idle on the ground: after the landing delay when it landed,
    after :data:`PREFLIGHT_DISARM_S` when it never took off."""

    def __init__(self) -> None:
        self._idle_since_s: float | None = None

    def due(
        self, time_s: float, idle: bool, landed: bool, land_delay_s: Callable[[], float]
    ) -> bool:
        """True when the vehicle must disarm now.

        Parameters
        ----------
        time_s : float
        idle : bool
            Armed, on the ground, and not about to take off.
        landed : bool
            It came down in a landing (not: it never took off).
        land_delay_s : callable
            The flavour's delay after a landing (s), asked only when it matters.
        """
        if not idle:
            self._idle_since_s = None
            return False
        if self._idle_since_s is None:
            self._idle_since_s = time_s
            return False
        delay_s = land_delay_s() if landed else PREFLIGHT_DISARM_S
        return time_s - self._idle_since_s > delay_s
