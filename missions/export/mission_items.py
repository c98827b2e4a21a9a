"""One UAV's photos as a MAVLink mission: take off, a waypoint per photo, return.

The mission an autopilot flies in AUTO to take the run's photos again: a NAV_TAKEOFF
(22) above home to the first photo's altitude, a NAV_WAYPOINT (16) at every photo
position in step order, and NAV_RETURN_TO_LAUNCH (20). Positions and altitudes are in
MAV_FRAME_GLOBAL_RELATIVE_ALT (3): latitude and longitude in degrees, altitude above
**home**. The field frame's altitudes are above the field's ground
(``field.origin_alt_amsl_m``), so the relative altitude is ``altitude_m +
(origin_alt_amsl_m - home_alt_amsl_m)``: with home on the field's ground (the
default, as the stubs of ``uavsense fly`` have it) it is ``altitude_m`` itself. Home
is planned on the ground under the UAV's first photo, where ``fly`` puts a stub's
home.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from missions.config import MissionError
from missions.export.geodesy import GeoPoint, to_geodetic
from missions.export.run import ExportRun, Photo

__all__ = [
    "MAV_CMD_NAV_RETURN_TO_LAUNCH",
    "MAV_CMD_NAV_TAKEOFF",
    "MAV_CMD_NAV_WAYPOINT",
    "MAV_FRAME_GLOBAL",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "MAV_FRAME_MISSION",
    "MissionFile",
    "PlanItem",
    "UavMission",
    "uav_missions",
]

# MAVLink's common numbers (MAV_CMD, MAV_FRAME): fixed by the standard.
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_TAKEOFF = 22
MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3


@dataclass(frozen=True)
class PlanItem:
    """One mission item, as MISSION_ITEM_INT carries it (but degrees, not 1e-7).

    Attributes
    ----------
    command, frame : int
        MAV_CMD and MAV_FRAME numbers.
    param1, param2, param3, param4 : float
        The command's parameters (NAV_WAYPOINT: hold s, acceptance radius m, pass
        radius m, yaw deg; NaN: the autopilot's default).
    lat_deg, lon_deg : float
        WGS-84; 0 for an item without a position (RTL).
    alt_m : float
        In the item's frame: above home for frame 3.
    autocontinue : bool
    """

    command: int
    frame: int
    param1: float
    param2: float
    param3: float
    param4: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    autocontinue: bool = True

    @classmethod
    def from_params(
        cls, command: int, frame: int, params: Sequence[float], autocontinue: bool = True
    ) -> PlanItem:
        """The item of MAVLink's seven parameters (5, 6, 7: latitude, longitude,
        altitude)."""
        p1, p2, p3, p4, lat, lon, alt = (float(v) for v in params)
        return cls(command, frame, p1, p2, p3, p4, lat, lon, alt, autocontinue)

    @property
    def params(self) -> tuple[float, float, float, float, float, float, float]:
        """The seven parameters in MAVLink order (5, 6, 7: latitude, longitude,
        altitude)."""
        return (self.param1, self.param2, self.param3, self.param4,
                self.lat_deg, self.lon_deg, self.alt_m)  # fmt: skip


@dataclass(frozen=True)
class UavMission:
    """The mission of one UAV.

    Attributes
    ----------
    uav : int
    home : GeoPoint
        The planned home: relative altitudes are above it.
    items : tuple of PlanItem
        Take-off, one waypoint per photo, RTL (home is not an item).
    steps : tuple of int
        The step of each waypoint item, in order.
    """

    uav: int
    home: GeoPoint
    items: tuple[PlanItem, ...]
    steps: tuple[int, ...]


@dataclass(frozen=True)
class MissionFile:
    """What a ``.plan`` or ``.waypoints`` file holds, read back: the planned home and
    the items."""

    home: GeoPoint
    items: tuple[PlanItem, ...]


def _mission(
    run: ExportRun,
    uav: int,
    photos: Sequence[Photo],
    hold_s: float,
    acceptance_radius_m: float,
    home_alt_amsl_m: float,
) -> UavMission:
    a = run.anchor
    first = photos[0]
    ground = to_geodetic(a, first.north_m, first.east_m, 0.0)
    home = GeoPoint(ground.lat_deg, ground.lon_deg, home_alt_amsl_m)
    above_home_m = a.alt_amsl_m - home_alt_amsl_m  # the field's ground above home
    rel = MAV_FRAME_GLOBAL_RELATIVE_ALT
    takeoff_alt_m = first.altitude_m + above_home_m
    items = [
        PlanItem.from_params(
            MAV_CMD_NAV_TAKEOFF, rel, (0, 0, 0, math.nan, home.lat_deg, home.lon_deg, takeoff_alt_m)
        )
    ]
    for p in photos:
        g = to_geodetic(a, p.north_m, p.east_m, p.altitude_m)
        wp = (hold_s, acceptance_radius_m, 0, math.nan, g.lat_deg, g.lon_deg,
              p.altitude_m + above_home_m)  # fmt: skip
        items.append(PlanItem.from_params(MAV_CMD_NAV_WAYPOINT, rel, wp))
    items.append(PlanItem.from_params(MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_FRAME_MISSION, [0] * 7))
    return UavMission(uav, home, tuple(items), tuple(p.step for p in photos))


def uav_missions(
    run: ExportRun,
    photos: Sequence[Photo],
    *,
    hold_s: float = 0.0,
    acceptance_radius_m: float | None = None,
    home_alt_amsl_m: float | None = None,
) -> list[UavMission]:
    """The mission of every UAV that took a photo, in UAV order.

    Parameters
    ----------
    run : ExportRun
    photos : sequence of Photo
        From :func:`~missions.export.run.read_trajectory`.
    hold_s : float
        Hover time at each waypoint (param 1), e.g. for a camera that needs a still
        vehicle.
    acceptance_radius_m : float, optional
        Param 2 of each waypoint; by default the mission's
        ``vehicle.arrival_tolerance_m``, the distance ``fly`` counts as arrived.
    home_alt_amsl_m : float, optional
        Where home will be, above mean sea level; by default the field's ground
        (``field.origin_alt_amsl_m``).

    Raises
    ------
    MissionError
        A negative ``hold_s`` or ``acceptance_radius_m``, a ``home_alt_amsl_m`` that is
        not finite.
    """
    radius = acceptance_radius_m
    if radius is None:
        radius = run.config.vehicle.arrival_tolerance_m
    for name, value in (("hold_s", hold_s), ("acceptance_radius_m", radius)):
        if not (math.isfinite(value) and value >= 0):
            raise MissionError(f"{name} = {value!r}: must be a number >= 0")
    home_alt = run.anchor.alt_amsl_m if home_alt_amsl_m is None else home_alt_amsl_m
    if not math.isfinite(home_alt):
        raise MissionError(f"home_alt_amsl_m = {home_alt!r}: must be a finite number")
    by_uav: dict[int, list[Photo]] = {}
    for p in photos:
        by_uav.setdefault(p.uav, []).append(p)
    return [
        _mission(run, uav, sorted(mine, key=lambda p: p.step), hold_s, radius, home_alt)
        for uav, mine in sorted(by_uav.items())
    ]
