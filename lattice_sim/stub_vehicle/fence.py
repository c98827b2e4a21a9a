"""The geofence check: is the vehicle outside the uploaded inclusion fence?

The fence is the protocol's list of mission type 1 (``docs/mavlink.md``): inclusion
polygon vertices (MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, one polygon) and
inclusion circles (MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, radius in param 1). Points are
compared in the local north/east plane, all projected to mean sea level.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lattice_sim.stub_vehicle.frames import LocalFrame
from lattice_sim.stub_vehicle.missions import MissionItem
from mavlink_bridge.dialect import mav

__all__ = ["Geofence", "inside_polygon"]


def inside_polygon(point: np.ndarray, polygon: Sequence[np.ndarray]) -> bool:
    """Even-odd rule for a point in a polygon.

    Parameters
    ----------
    point : ndarray, shape (2,)
        North, east (m).
    polygon : sequence of ndarray, shape (2,)
        Its vertices in order.
    """
    x, y = point
    inside = False
    for (x1, y1), (x2, y2) in zip(polygon, [*polygon[1:], *polygon[:1]], strict=True):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


class Geofence:
    """The inclusion fence of one vehicle, in its local frame.

    The fence's geometry is projected when the list changes, not on every check.

    Parameters
    ----------
    frame : LocalFrame
    """

    def __init__(self, frame: LocalFrame) -> None:
        self._frame = frame
        self._items: list[MissionItem] | None = None
        self._circles: list[tuple[np.ndarray, float]] = []  # (centre north/east, radius)
        self._polygon: list[np.ndarray] = []

    def outside(self, items: list[MissionItem], position_ned_m: np.ndarray) -> bool:
        """True when ``position_ned_m`` (shape (3,)) is outside an inclusion circle, or
        outside the inclusion polygon of ``items``; False without a fence."""
        if not items:
            return False
        if items != self._items:  # the same items: compared by identity, quickly
            self._project(items)
        f = self._frame
        here = f.to_ned(*f.to_geodetic(position_ned_m)[:2], 0.0)[:2]
        for centre, radius_m in self._circles:
            if np.linalg.norm(here - centre) > radius_m:
                return True
        return len(self._polygon) >= 3 and not inside_polygon(here, self._polygon)

    def _project(self, items: list[MissionItem]) -> None:
        def north_east(it: MissionItem) -> np.ndarray:
            return self._frame.to_ned(it.x / 1e7, it.y / 1e7, 0.0)[:2]

        self._items = list(items)
        self._polygon = [
            north_east(it)
            for it in items
            if it.command == mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
        ]
        self._circles = [
            (north_east(it), it.param1)
            for it in items
            if it.command == mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
        ]
