"""Where a vehicle's targets may be: the flight area, checked before a target is sent.

The autopilot's own geofence catches a vehicle that has left the area; this check
keeps the bridge from sending it there at all, whatever the caller proposed (a planner
bug, a lattice larger than the field, a hand-edited trajectory).
"""

from __future__ import annotations

from dataclasses import dataclass

from mavlink_bridge.errors import TargetRefused

__all__ = ["TargetLimits"]

# Slack on every bound: a lattice's edge (``index * size / (n - 1)``) may come out a
# rounding error beyond the field's side.
_SLACK_M = 1e-6


@dataclass(frozen=True)
class TargetLimits:
    """A box in field metres that every target must be in (bounds included).

    Attributes
    ----------
    north_min_m, north_max_m, east_min_m, east_max_m : float
        From the field's anchor (its south-west corner).
    min_up_m, max_up_m : float
        Lowest and highest target above the anchor's altitude (the field's ground).
    source : str
        What set the area, for the error message (e.g. the settings it comes from).
    """

    north_min_m: float
    north_max_m: float
    east_min_m: float
    east_max_m: float
    min_up_m: float
    max_up_m: float
    source: str = "the flight area"

    @classmethod
    def field(
        cls, size_m: float, margin_m: float, max_up_m: float, source: str = "the field"
    ) -> TargetLimits:
        """The square field ``size_m`` on a side from the anchor, ± ``margin_m``, from
        its ground up to ``max_up_m``."""
        lo, hi = -margin_m, size_m + margin_m
        return cls(lo, hi, lo, hi, 0.0, max_up_m, source)

    def check(self, url: str, north_m: float, east_m: float, up_m: float) -> None:
        """Raise :class:`TargetRefused` unless the target is inside.

        Parameters
        ----------
        url : str
            The vehicle's, for the message.
        north_m, east_m, up_m : float
            The target in field metres.

        Raises
        ------
        TargetRefused
            Naming each coordinate out of bounds, the bounds and :attr:`source`.
        """
        outside = [
            f"{name} {v:.2f} m not in [{lo:g}, {hi:g}]"
            for name, v, lo, hi in (
                ("north", north_m, self.north_min_m, self.north_max_m),
                ("east", east_m, self.east_min_m, self.east_max_m),
                ("up", up_m, self.min_up_m, self.max_up_m),
            )
            if not lo - _SLACK_M <= v <= hi + _SLACK_M
        ]
        if outside:
            raise TargetRefused(url, (north_m, east_m, up_m), "; ".join(outside), self.source)
