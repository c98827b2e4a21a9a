"""The field frame on the globe: field metres to degrees, and the field's UTM zone.

Field positions are metres north and east of the field's south-west corner and
``altitude_m`` above its ground (docs/run-folder.md §1.3); the anchor
(:class:`~mavlink_bridge.frames.Anchor`, through pymap3d on WGS-84) turns them into
latitude, longitude and altitude above mean sea level, exactly as ``uavsense fly``
does for the targets it sends.
"""

from __future__ import annotations

from dataclasses import dataclass

from mavlink_bridge.frames import Anchor
from missions.config import MissionError

__all__ = ["GeoPoint", "UtmZone", "field_corners", "to_geodetic", "utm_zone"]


@dataclass(frozen=True)
class GeoPoint:
    """A point in WGS-84 degrees, with its altitude above mean sea level."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


@dataclass(frozen=True)
class UtmZone:
    """A UTM zone of the WGS-84 datum.

    Attributes
    ----------
    number : int
        1 … 60.
    north : bool
        Northern hemisphere (false easting 500 km, northing from the equator); the
        southern zones add a false northing of 10 000 km.
    """

    number: int
    north: bool

    @property
    def epsg(self) -> int:
        """EPSG code of the zone's CRS: 326zz (WGS 84 / UTM zone zzN) or 327zz (zzS)."""
        return (32600 if self.north else 32700) + self.number

    @property
    def name(self) -> str:
        return f"WGS 84 / UTM zone {self.number}{'N' if self.north else 'S'}"


def utm_zone(lat_deg: float, lon_deg: float) -> UtmZone:
    """The UTM zone a point lies in, with the exceptions of south-western Norway (32V)
    and Svalbard (31X, 33X, 35X, 37X) that the grid and every GIS use.

    Raises
    ------
    MissionError
        Latitudes outside UTM's 80° S … 84° N (the polar regions use UPS).
    """
    if not -80.0 <= lat_deg < 84.0:
        raise MissionError(
            f"field.origin_lat_deg = {lat_deg!r}: UTM covers 80° S to 84° N only (a "
            "polar field needs UPS, which export does not write)"
        )
    lon = (lon_deg + 180.0) % 360.0 - 180.0
    number = min(int((lon + 180.0) // 6.0) + 1, 60)
    if 56.0 <= lat_deg < 64.0 and 3.0 <= lon < 12.0:
        number = 32
    elif 72.0 <= lat_deg < 84.0 and 0.0 <= lon < 42.0:
        number = 31 if lon < 9.0 else 33 if lon < 21.0 else 35 if lon < 33.0 else 37
    return UtmZone(number, lat_deg >= 0.0)


def to_geodetic(anchor: Anchor, north_m: float, east_m: float, altitude_m: float) -> GeoPoint:
    """A field position (``altitude_m`` above the field's ground) in degrees and metres
    above mean sea level."""
    lat, lon, alt = anchor.to_geodetic(north_m, east_m, altitude_m)
    return GeoPoint(lat, lon, alt)


def field_corners(anchor: Anchor, size_m: float) -> dict[str, GeoPoint]:
    """The field's corners on its ground: ``"sw"`` (the anchor), ``"se"``, ``"ne"``,
    ``"nw"``."""
    return {
        "sw": to_geodetic(anchor, 0.0, 0.0, 0.0),
        "se": to_geodetic(anchor, 0.0, size_m, 0.0),
        "ne": to_geodetic(anchor, size_m, size_m, 0.0),
        "nw": to_geodetic(anchor, size_m, 0.0, 0.0),
    }
