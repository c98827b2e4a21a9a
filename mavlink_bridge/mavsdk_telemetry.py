"""What the MAVSDK backend keeps of MAVSDK's telemetry streams: the latest local and
global position, home, GPS and heading, and GPS_GLOBAL_ORIGIN as the link heard it;
what readiness still lacks of them; and a :class:`~mavlink_bridge.field_frame.Sample`
of them.

MAVSDK hands positions over as floats already converted from the wire's integers;
home and positions are rounded back to the wire's resolution here
(:func:`wire_anchor`), so the field frame is the one the pymavlink backend makes.
"""

from __future__ import annotations

import math
import time
from typing import TypedDict

from mavsdk.asyncio.plugins.telemetry import (
    FixType,
    GpsInfo,
    Heading,
    HomePosition,
    Position,
    PositionVelocityNed,
)

from mavlink_bridge.field_frame import NedM, Sample
from mavlink_bridge.frames import Anchor

__all__ = ["FrameReports", "MavsdkTelemetry", "wire_anchor"]


class FrameReports(TypedDict):
    """The reports :meth:`FieldFrame.update` takes home and the origin from."""

    home: Anchor | None
    home_local_ned_m: NedM | None
    origin: Anchor | None
    position: Anchor | None
    local_ned_m: NedM | None


def wire_anchor(lat_deg: float, lon_deg: float, alt_m: float) -> Anchor | None:
    """Back to the values on the wire (1e-7 degrees, millimetres): MAVSDK hands
    altitudes over as float32, 30 µm off at 500 m. None for values that name no
    point (rounding keeps NaN and infinities for :meth:`Anchor.received` to see)."""
    return Anchor.received(round(lat_deg, 7), round(lon_deg, 7), round(alt_m, 3))


class MavsdkTelemetry:
    """The latest of each stream (None, or NaN for the heading, until heard).

    Attributes
    ----------
    local : ((float, float, float), float, float) or None
        Local NED position (m), speed (m/s), monotonic time of arrival (s).
    position : Position or None
    home : HomePosition or None
    gps : GpsInfo or None
    heading_deg : float
    origin : Anchor or None
        GPS_GLOBAL_ORIGIN, from the link (MAVSDK has no stream of it).
    """

    def __init__(self) -> None:
        self.local: tuple[NedM, float, float] | None = None
        self.position: Position | None = None
        self.home: HomePosition | None = None
        self.gps: GpsInfo | None = None
        self.heading_deg = math.nan
        self.origin: Anchor | None = None

    # ---- the streams --------------------------------------------------------------------

    def take_local(self, item: PositionVelocityNed) -> None:
        p, v = item.position, item.velocity
        speed = math.sqrt(v.north_m_s**2 + v.east_m_s**2 + v.down_m_s**2)
        self.local = ((p.north_m, p.east_m, p.down_m), speed, time.monotonic())

    def take_position(self, item: Position) -> None:
        self.position = item

    def take_home(self, item: HomePosition) -> None:
        self.home = item

    def take_gps(self, item: GpsInfo) -> None:
        self.gps = item

    def take_heading(self, item: Heading) -> None:
        self.heading_deg = item.heading_deg

    def take_origin(self, lat_e7: int, lon_e7: int, alt_mm: int) -> None:
        """GPS_GLOBAL_ORIGIN's integers; a message that names no point is ignored."""
        self.origin = Anchor.received(lat_e7 / 1e7, lon_e7 / 1e7, alt_mm / 1e3) or self.origin

    # ---- what they say ------------------------------------------------------------------

    def missing(self) -> list[str]:
        """What readiness lacks of these streams, as a readiness report lists it."""
        missing = []
        if self.gps is not None and int(self.gps.fix_type) < FixType.FIX_3D:
            missing.append(
                f"a 3-D GPS fix (fix type {int(self.gps.fix_type)}, "
                f"{self.gps.num_satellites} satellites)"
            )
        if self.position is None:
            missing.append("position (MAVSDK publishes it only with a GPS fix)")
        if self.local is None:
            missing.append("local position (LOCAL_POSITION_NED)")
        return missing

    def frame_reports(self) -> FrameReports:
        """Home, its local position, the origin and the positions, as last reported."""
        h, p = self.home, self.position
        return {
            "home": None
            if h is None
            else wire_anchor(h.latitude_deg, h.longitude_deg, h.absolute_altitude_m),
            "home_local_ned_m": None
            if h is None
            else (h.local_north_m, h.local_east_m, h.local_down_m),
            "origin": self.origin,
            "position": None
            if p is None
            else wire_anchor(p.latitude_deg, p.longitude_deg, p.absolute_altitude_m),
            "local_ned_m": None if self.local is None else self.local[0],
        }

    def sample(self) -> Sample | None:
        """The latest position as a sample (None before any position)."""
        if self.local is None and self.position is None:
            return None
        p = self.position
        lat, lon, amsl = (
            (math.nan,) * 3
            if p is None
            else (p.latitude_deg, p.longitude_deg, p.absolute_altitude_m)
        )
        if self.local is None:
            return Sample(time.monotonic(), None, lat, lon, amsl, self.heading_deg, math.nan)
        ned, speed, t = self.local
        return Sample(t, ned, lat, lon, amsl, self.heading_deg, speed)
