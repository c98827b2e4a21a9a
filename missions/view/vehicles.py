"""What the view's vehicle panel shows of a flying fleet, read at push time."""

from __future__ import annotations

import math
from typing import Any

from missions.fleet import Fleet
from missions.link_loss import Status
from missions.view.server import VehicleSource

__all__ = ["fleet_source"]


def _link(fleet: Fleet, uav: int) -> str:
    status = fleet.links.status[uav]
    if status is Status.FLYING:
        silent_s = fleet.vehicles[uav].silent_s()
        if not math.isfinite(silent_s):
            return "not heard yet"
        # Still flying its turns, but quiet for longer than telemetry ever is.
        return "ok" if silent_s < 1.0 else f"silent {silent_s:.0f} s"
    return status.value


def _finite(value: float | None) -> float | None:
    """JSON has no NaN: a position not known yet is null."""
    return value if value is not None and math.isfinite(value) else None


def fleet_source(fleet: Fleet) -> VehicleSource:
    """The vehicles' state now, one JSON-ready dict per UAV (mode, armed state,
    battery, link, field-frame position and altitude above home)."""

    def rows() -> list[dict[str, Any]]:
        out = []
        for uav, vehicle in enumerate(fleet.vehicles):
            pose = vehicle.pose()
            out.append(
                {
                    "uav": uav,
                    "mode": vehicle.mode,
                    "armed": vehicle.armed,
                    "battery_percent": vehicle.state.battery_percent,
                    "link": _link(fleet, uav),
                    "north_m": None if pose is None else _finite(pose.north_m),
                    "east_m": None if pose is None else _finite(pose.east_m),
                    "up_m": None if pose is None else _finite(pose.up_m),
                    "alt_rel_m": None if pose is None else _finite(pose.alt_rel_m),
                }
            )
        return out

    return rows
