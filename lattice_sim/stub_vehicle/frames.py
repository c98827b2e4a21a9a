"""Where the stub vehicle is: home, and its local NED frame.

Home is the origin of the vehicle's local frame (LOCAL_POSITION_NED, position targets
in MAV_FRAME_LOCAL_NED) and the datum of its relative altitudes, as on PX4 and
ArduPilot (``docs/mavlink.md``). Conversions between that frame and geodetic
coordinates go through pymap3d on the WGS-84 ellipsoid.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pymap3d

__all__ = ["PX4_SITL_HOME", "GeoPoint", "LocalFrame"]


class GeoPoint(NamedTuple):
    """A geodetic point: WGS-84 latitude and longitude, altitude above mean sea level."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


PX4_SITL_HOME = GeoPoint(47.397742, 8.545594, 488.0)
"""PX4 SITL's default home (Zürich Irchel park); the stub's default too."""


class LocalFrame:
    """The local north-east-down frame whose origin is ``home``.

    Parameters
    ----------
    home : GeoPoint
    """

    def __init__(self, home: GeoPoint) -> None:
        self.home = home

    def to_geodetic(self, ned_m: np.ndarray) -> GeoPoint:
        """Geodetic point of a local position.

        Parameters
        ----------
        ned_m : ndarray, shape (3,)
            North, east, down from home (m).
        """
        h = self.home
        lat, lon, alt = pymap3d.ned2geodetic(
            float(ned_m[0]), float(ned_m[1]), float(ned_m[2]),
            h.lat_deg, h.lon_deg, h.alt_amsl_m,
        )  # fmt: skip
        return GeoPoint(float(lat), float(lon), float(alt))

    def to_ned(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> np.ndarray:
        """Local position of a geodetic point: ndarray, shape (3,), north, east, down (m)."""
        h = self.home
        return np.array(
            pymap3d.geodetic2ned(lat_deg, lon_deg, alt_amsl_m, h.lat_deg, h.lon_deg, h.alt_amsl_m),
            dtype=float,
        )
