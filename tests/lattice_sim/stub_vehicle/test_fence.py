"""The geofence check."""

import numpy as np
import pytest

from lattice_sim.stub_vehicle.fence import Geofence, inside_polygon
from lattice_sim.stub_vehicle.frames import PX4_SITL_HOME, LocalFrame
from lattice_sim.stub_vehicle.missions import MissionItem
from mavlink_bridge.dialect import mav

FRAME = LocalFrame(PX4_SITL_HOME)
VERTEX = mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
CIRCLE = mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION


def fence_item(seq, command, n, e, radius_m=0.0):
    lat, lon, _ = FRAME.to_geodetic(np.array([n, e, 0.0]))
    x, y = round(lat * 1e7), round(lon * 1e7)
    return MissionItem(seq, 0, command, 0, 1, radius_m, 0, 0, 0, x, y, 0.0, 1)


def test_inside_a_polygon_by_the_even_odd_rule():
    square = [np.array(p, float) for p in ((0, 0), (10, 0), (10, 10), (0, 10))]
    assert inside_polygon(np.array([5.0, 5.0]), square)
    assert not inside_polygon(np.array([15.0, 5.0]), square)
    notch = [np.array(p, float) for p in ((0, 0), (10, 0), (10, 10), (5, 2), (0, 10))]
    assert not inside_polygon(np.array([5.0, 8.0]), notch)  # in the notch
    assert inside_polygon(np.array([8.0, 3.0]), notch)


@pytest.mark.parametrize(
    ("where", "outside"),
    [((0, 0, -5), False), ((11, 0, -5), False), ((13, 0, -30), True), ((0, -13, 0), True)],
)
def test_a_circle_fence(where, outside):
    fence = Geofence(FRAME)
    items = [fence_item(0, CIRCLE, 0, 0, radius_m=12.0)]
    assert fence.outside(items, np.array(where, float)) is outside


def test_a_polygon_fence_and_a_new_list():
    fence = Geofence(FRAME)
    square = [fence_item(i, VERTEX, n, e) for i, (n, e) in enumerate(
        ((-20, -20), (20, -20), (20, 20), (-20, 20))
    )]  # fmt: skip
    assert not fence.outside(square, np.array([15.0, 15.0, -10.0]))
    assert fence.outside(square, np.array([25.0, 0.0, -10.0]))
    smaller = [fence_item(i, VERTEX, n / 2, e / 2) for i, (n, e) in enumerate(
        ((-20, -20), (20, -20), (20, 20), (-20, 20))
    )]  # fmt: skip
    assert fence.outside(smaller, np.array([15.0, 15.0, -10.0]))  # projected afresh
    assert not fence.outside([], np.array([1e4, 0.0, 0.0]))  # no fence
    assert not fence.outside(square[:2], np.array([1e4, 0.0, 0.0]))  # two vertices: none
