"""The field on the globe: UTM zones (with their exceptions) and field corners."""

import math

import pymap3d
import pytest

from mavlink_bridge.frames import Anchor
from missions.config import MissionError
from missions.export.geodesy import field_corners, to_geodetic, utm_zone


@pytest.mark.parametrize(
    ("lat_deg", "lon_deg", "number", "north", "epsg"),
    [
        (47.397742, 8.545594, 32, True, 32632),  # PX4 SITL's home, Zurich
        (-33.9, 18.4, 34, False, 32734),  # Cape Town
        (-0.000001, -78.5, 17, False, 32717),  # just south of the equator: 327xx
        (0.0, -78.5, 17, True, 32617),  # on it: north
        (40.0, -180.0, 1, True, 32601),
        (40.0, 179.999, 60, True, 32660),
        (40.0, 180.0, 1, True, 32601),  # 180° E is 180° W
        (60.0, 5.0, 32, True, 32632),  # south-western Norway: 32V, not 31V
        (60.0, 2.9, 31, True, 32631),  # west of it: the regular zone
        (78.0, 8.0, 31, True, 32631),  # Svalbard: 31X, 33X, 35X, 37X only
        (78.0, 10.0, 33, True, 32633),
        (78.0, 25.0, 35, True, 32635),
        (78.0, 40.0, 37, True, 32637),
        (78.0, 45.0, 38, True, 32638),  # east of Svalbard: regular again
    ],
)
def test_utm_zone_and_epsg(lat_deg, lon_deg, number, north, epsg):
    zone = utm_zone(lat_deg, lon_deg)
    assert (zone.number, zone.north, zone.epsg) == (number, north, epsg)
    assert zone.name == f"WGS 84 / UTM zone {number}{'N' if north else 'S'}"


@pytest.mark.parametrize("lat_deg", [84.0, 89.0, -80.1])
def test_polar_fields_are_refused_with_the_key(lat_deg):
    with pytest.raises(MissionError, match=r"field\.origin_lat_deg.*UPS"):
        utm_zone(lat_deg, 10.0)


def test_field_positions_are_the_anchors_ned():
    a = Anchor(-33.9, 18.4, 12.0)
    g = to_geodetic(a, 30.0, -20.0, 7.5)
    lat, lon, h = pymap3d.ned2geodetic(30.0, -20.0, -7.5, -33.9, 18.4, 12.0)
    assert (g.lat_deg, g.lon_deg, g.alt_amsl_m) == (lat, lon, h)


def test_field_corners_span_the_field():
    a = Anchor(47.397742, 8.545594, 488.0)
    c = field_corners(a, 50.0)
    assert (c["sw"].lat_deg, c["sw"].lon_deg) == (pytest.approx(47.397742, abs=1e-12),
                                                  pytest.approx(8.545594, abs=1e-12))  # fmt: skip
    for name, (n, e) in {"se": (0, 50), "ne": (50, 50), "nw": (50, 0)}.items():
        back = pymap3d.geodetic2ned(c[name].lat_deg, c[name].lon_deg, 488.0, 47.397742,
                                    8.545594, 488.0)  # fmt: skip
        assert math.dist(back[:2], (n, e)) < 1e-6
        assert abs(c[name].alt_amsl_m - 488.0) < 1e-3  # on the ground (the tangent plane)
