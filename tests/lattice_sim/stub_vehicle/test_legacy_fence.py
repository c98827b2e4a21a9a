"""The legacy firmware's FENCE_POINT geofence: the store, its checks, and enforcement,
directly and over loopback UDP with a plain pymavlink client doing what MAVProxy's
``fence`` module does."""

import math

import numpy as np
import pytest

from lattice_sim.stub_vehicle.legacy_fence import LegacyFence, polygon_vertices
from mavlink_bridge.dialect import mav

GUIDED, RTL = 4, 6  # ArduCopter custom modes
SQUARE_M = [(-12.0, -12.0), (12.0, -12.0), (12.0, 12.0), (-12.0, 12.0)]


def fence_points(deg_e7, corners=SQUARE_M) -> list[tuple[float, float]]:
    """Return point (the centre), the corners, the closing point: float degrees."""
    vertices = [tuple(v / 1e7 for v in deg_e7(n, e)) for n, e in corners]
    return [tuple(v / 1e7 for v in deg_e7(0.0, 0.0)), *vertices, vertices[0]]


@pytest.fixture
def store(make_autopilot, wire):
    """``store(**params)``: ``(fence, autopilot, sent, lists)``, a legacy autopilot's
    FENCE_POINT store with those ``FENCE_*`` parameter values; ``fence.point(idx,
    count, lat, lng)`` and ``fence.fetch_point(idx)`` feed it messages."""

    def make(**params):
        ap, sent, lists = make_autopilot("ardupilot", firmware="legacy")
        for name, value in params.items():
            ap.set_param(name, value)
        fence = LegacyFence(ap, sent.append, lists)

        def point(idx, count, lat, lng):
            fence.store(wire(mav.MAVLink_fence_point_message(1, 1, idx, count, lat, lng)))

        def fetch_point(idx):
            fence.fetch(wire(mav.MAVLink_fence_fetch_point_message(1, 1, idx)))

        fence.point, fence.fetch_point = point, fetch_point
        return fence, ap, sent, lists

    return make


def test_points_are_checked_stored_as_3_5_does_and_read_back(store, deg_e7):
    fence, _ap, sent, _lists = store(FENCE_TOTAL=6)
    points = fence_points(deg_e7)
    fence.point(1, 5, *points[1])  # count is not FENCE_TOTAL
    fence.point(6, 6, *points[1])  # past the total
    fence.point(2, 6, 91.0, 8.5)
    assert sent.texts() == [
        "Invalid fence point, bad count (5 vs 6)",
        "Invalid fence point, index past total (6 >= 6)",
        "Invalid fence point, bad lat or lng",
    ]
    assert fence.stored == {}
    fence.point(1, 6, *points[1])
    lat, lng = np.float32(points[1][0]), np.float32(points[1][1])
    assert fence.stored[1] == (int(lat * np.float32(1e7)), int(lng * np.float32(1e7)))
    sent.clear()
    fence.fetch_point(1)
    fence.fetch_point(2)  # never written: zeros, as blank storage
    fence.fetch_point(6)
    answers = sent.of_type("FENCE_POINT")
    assert [(a.idx, a.count, a.target_system, a.target_component) for a in answers] == [
        (1, 6, 255, 190),
        (2, 6, 255, 190),
    ]
    assert answers[0].lat == pytest.approx(points[1][0], abs=1e-5)
    assert (answers[1].lat, answers[1].lng) == (0.0, 0.0)
    assert sent.texts() == ["Invalid fence point, index past total(6 >= 6)"]


def test_a_complete_valid_polygon_goes_to_the_fence_list(store, deg_e7):
    fence, ap, _sent, lists = store(FENCE_TOTAL=6)
    points = fence_points(deg_e7)
    for idx, (lat, lng) in enumerate(points[:-1]):
        fence.point(idx, 6, lat, lng)
    assert lists[mav.MAV_MISSION_TYPE_FENCE] == []  # not closed yet
    fence.point(5, 6, *points[5])
    polygon = lists[mav.MAV_MISSION_TYPE_FENCE]
    assert [it.command for it in polygon] == [mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION] * 4
    assert [(it.x, it.y) for it in polygon] == [fence.stored[i] for i in range(1, 5)]
    for off in ({"FENCE_ENABLE": 0.0}, {"FENCE_ACTION": 0.0}, {"FENCE_TYPE": 3.0}):
        name, value = next(iter(off.items()))
        before = ap.params[name]
        ap.set_param(name, value)
        fence.poll()
        assert lists[mav.MAV_MISSION_TYPE_FENCE] == [], off  # switched off
        ap.set_param(name, before)
        fence.poll()
        assert len(lists[mav.MAV_MISSION_TYPE_FENCE]) == 4
    ap.set_param("FENCE_TOTAL", 0.0)  # MAVProxy's "fence clear"
    fence.poll()
    assert lists[mav.MAV_MISSION_TYPE_FENCE] == []
    assert len(fence.stored) == 6  # kept, as in storage


@pytest.mark.parametrize(
    ("change", "valid"),
    [
        (None, True),
        ("short", False),  # a return point and a closed segment: no polygon
        ("open", False),  # the last point is not point 1
        ("return outside", False),
    ],
)
def test_polygon_validity(change, valid):
    square = [(100, 100), (100, -100), (-100, -100), (-100, 100)]
    points = [(0, 0), *square, square[0]]
    if change == "short":
        points = [(0, 0), square[0], square[1], square[0]]
    elif change == "open":
        points[-1] = square[2]
    elif change == "return outside":
        points[0] = (500, 0)
    assert (polygon_vertices(points) == square) if valid else polygon_vertices(points) is None


def _send_fence(gcs, points) -> None:
    """MAVProxy's fence upload: FENCE_ACTION 0, FENCE_TOTAL, each point sent and read
    back, FENCE_ACTION restored."""

    def param_set(name: str, value: float) -> None:
        gcs.latest.pop((1, "PARAM_VALUE"), None)
        gcs.link.mav.param_set_send(1, 1, name.encode(), value, mav.MAV_PARAM_TYPE_REAL32)
        assert gcs.pump(3, lambda: gcs.get("PARAM_VALUE"))

    param_set("FENCE_ACTION", 0)
    param_set("FENCE_TOTAL", len(points))
    for idx, (lat, lng) in enumerate(points):
        gcs.link.mav.fence_point_send(1, 1, idx, len(points), lat, lng)
        gcs.latest.pop((1, "FENCE_POINT"), None)
        gcs.link.mav.fence_fetch_point_send(1, 1, idx)
        assert gcs.pump(3, lambda: gcs.get("FENCE_POINT"))
        back = gcs.get("FENCE_POINT")
        assert (back.idx, back.count) == (idx, len(points))
        assert math.dist((back.lat, back.lng), (lat, lng)) < 3e-5  # MAVProxy's tolerance
    param_set("FENCE_ACTION", 1)


def test_upload_read_back_refusal_and_breach_over_udp(
    free_udp_port, ground_station, stub_with, deg_e7
):
    port = free_udp_port()
    gcs = ground_station(port)
    vehicle = stub_with(port, speedup=10.0, flavour="ardupilot", firmware="legacy")
    try:
        assert gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
        points = fence_points(deg_e7)
        _send_fence(gcs, points)
        enforced = vehicle.missions.lists  # on the vehicle's next tick after the echo
        assert gcs.pump(3, lambda: len(enforced[mav.MAV_MISSION_TYPE_FENCE]) == 4)
        # A point with the wrong count is refused, with a STATUSTEXT, and not stored.
        gcs.link.mav.fence_point_send(1, 1, 1, 5, 0.0, 0.0)
        assert gcs.pump(3, lambda: "Invalid fence point, bad count (5 vs 6)" in gcs.texts)
        gcs.latest.pop((1, "FENCE_POINT"), None)
        gcs.link.mav.fence_fetch_point_send(1, 1, 1)
        assert gcs.pump(3, lambda: gcs.get("FENCE_POINT"))
        assert gcs.get("FENCE_POINT").lat == pytest.approx(points[1][0], abs=1e-5)
        # Fly out of the 12 m square: the same failsafe as the mission fence.
        gcs.link.mav.request_data_stream_send(1, 1, mav.MAV_DATA_STREAM_ALL, 10, 1)
        gcs.link.mav.set_mode_send(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
        assert gcs.pump(3, lambda: gcs.get("HEARTBEAT").custom_mode == GUIDED)
        assert gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
        assert gcs.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0) == 0
        assert gcs.pump(30, lambda: abs(gcs.rel_alt_m() - 5) < 0.2)
        gcs.link.mav.set_position_target_local_ned_send(
            0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b0000_1101_1111_1000,
            25.0, 0.0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0,
        )  # fmt: skip
        assert gcs.pump(30, lambda: gcs.get("HEARTBEAT").custom_mode == RTL)
        assert "Failsafe: geofence breached, returning" in gcs.texts
        assert 11.0 < gcs.local()[0] < 16.0  # turned back just past the fence
    finally:
        vehicle.stop()
        gcs.close()


def test_fence_enable_command_switches_it(free_udp_port, ground_station, stub_with):
    port = free_udp_port()
    gcs = ground_station(port)
    vehicle = stub_with(port, flavour="ardupilot", firmware="legacy")
    try:
        assert gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
        assert gcs.command(mav.MAV_CMD_DO_FENCE_ENABLE, 0) == 0
        assert vehicle.autopilot.params["FENCE_ENABLE"] == 0.0
        assert gcs.command(mav.MAV_CMD_DO_FENCE_ENABLE, 2) == mav.MAV_RESULT_FAILED
        assert gcs.command(mav.MAV_CMD_DO_FENCE_ENABLE, 1) == 0
        assert vehicle.autopilot.params["FENCE_ENABLE"] == 1.0
    finally:
        vehicle.stop()
        gcs.close()
