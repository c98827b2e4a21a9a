"""Where a vehicle's targets may be: the flight area, checked before a target is sent.

The autopilot's own geofence catches a vehicle that has left the area; this check
keeps the bridge from sending it there at all, whatever the planner proposed (a bug, a
lattice larger than the field, a hand-edited trajectory).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mavlink_bridge.errors import TargetRefused

__all__ = ["TargetLimits"]


@dataclass(frozen=True)
class TargetLimits:
    """A box in field metres that every target must be in (bounds included).

    Attributes
    ----------
    north_min_m, north_max_m, east_min_m, east_max_m : float
        From the field's anchor (its south-west corner).
    max_up_m : float
        Highest target above the anchor's altitude (the field's ground).
    """

    north_min_m: float
    north_max_m: float
    east_min_m: float
    east_max_m: float
    max_up_m: float

    @classmethod
    def field(cls, size_m: float, margin_m: float, max_up_m: float) -> TargetLimits:
        """The square field ``size_m`` on a side from the anchor, ± ``margin_m``, up to
        ``max_up_m``."""
        lo, hi = -margin_m, size_m + margin_m
        return cls(lo, hi, lo, hi, max_up_m)

    def check(self, url: str, north_m: float, east_m: float, up_m: float) -> None:
        """Raise :class:`TargetRefused` unless the target is inside.

        Raises
        ------
        TargetRefused
            Naming the coordinate out of bounds and the bounds.
        """
        outside = [
            f"{name} {v:.2f} m not in [{lo:g}, {hi:g}]"
            for name, v, lo, hi in (
                ("north", north_m, self.north_min_m, self.north_max_m),
                ("east", east_m, self.east_min_m, self.east_max_m),
                ("up", up_m, -math.inf, self.max_up_m),
            )
            if not lo <= v <= hi
        ]
        if outside:
            raise TargetRefused(url, (north_m, east_m, up_m), "; ".join(outside))
