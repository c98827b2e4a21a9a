"""What any flight log says, normalised: vehicle samples and the events between them.

Every reader (``.tlog``, PX4 ``.ulg``, ArduPilot DataFlash ``.bin``) yields the same
records in time order, so that replay, hover detection and live re-publication know
nothing of the format. A field a log does not have is NaN (numbers) or None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "CameraTrigger",
    "Gap",
    "Home",
    "LogRecord",
    "PhotoMarker",
    "VehicleSample",
]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class VehicleSample:
    """Where one vehicle was, and what it was doing, at one moment.

    Attributes
    ----------
    time_s : float
        Unix time in seconds (or seconds since boot when the log has no clock; see
        the reader's ``time_base``).
    system : int
        The vehicle (MAVLink system id; 1 for on-board logs).
    lat_deg, lon_deg : float
        WGS-84 position (NaN before a global position).
    alt_amsl_m, alt_rel_m : float
        Altitude above mean sea level and above home (NaN when unknown).
    local_ned_m : (float, float, float) or None
        Position in the vehicle's local NED frame, metres.
    velocity_ned_m_s : (float, float, float) or None
        Velocity, north-east-down.
    roll_deg, pitch_deg, yaw_deg : float
        Attitude (NaN when unknown).
    armed : bool or None
    mode : str or None
        The flight mode as the autopilot family names it.
    source : str
        Which message or topic the position came from.
    """

    time_s: float
    system: int
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    alt_rel_m: float
    local_ned_m: Vec3 | None
    velocity_ned_m_s: Vec3 | None
    roll_deg: float
    pitch_deg: float
    yaw_deg: float
    armed: bool | None
    mode: str | None
    source: str

    @property
    def has_global(self) -> bool:
        return math.isfinite(self.lat_deg) and math.isfinite(self.lon_deg)

    @property
    def speed_m_s(self) -> float:
        """3-D ground speed (NaN without a velocity)."""
        v = self.velocity_ned_m_s
        return math.nan if v is None else math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)


@dataclass(frozen=True)
class Home:
    """The vehicle's home (and the origin of its local frame when ``origin``)."""

    time_s: float
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    origin: bool = False


@dataclass(frozen=True)
class PhotoMarker:
    """A photo ``uavsense fly`` took: the pose its camera photographed from.

    Attributes
    ----------
    time_s : float
    step, uav : int
        Mission step and UAV.
    photo : int
        This UAV's photo count before this one (where its camera noise stream was).
    north_m, east_m, up_m : float
        The field pose of the photo, exactly as used (metres from the field anchor).
    lattice : (int, int, int) or None
        The lattice pose the UAV was at (north, east, level indices).
    """

    time_s: float
    step: int
    uav: int
    photo: int
    north_m: float
    east_m: float
    up_m: float
    lattice: tuple[int, int, int] | None


@dataclass(frozen=True)
class CameraTrigger:
    """The autopilot's own camera trigger (CAMERA_FEEDBACK, CAM, camera_capture)."""

    time_s: float
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    index: int


@dataclass(frozen=True)
class Gap:
    """No position for longer than the log's usual period: a dropout, reported."""

    start_s: float
    end_s: float

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


LogRecord = VehicleSample | Home | PhotoMarker | CameraTrigger | Gap
