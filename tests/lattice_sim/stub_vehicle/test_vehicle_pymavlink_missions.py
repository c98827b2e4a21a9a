"""Missions and geofences over loopback UDP, with a plain pymavlink ground station."""

import math

from mavlink_bridge.dialect import mav
from mavlink_bridge.modes import PX4_MODES


def test_mission_upload_download_fly_and_clear(stub_and_gcs, deg_e7):
    _, gcs = stub_and_gcs
    gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
    rel, rel_int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    wps = [(10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]
    # Both the current frame number (3) and the superseded one (6) are flown the same.
    items = [(rel, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 8.0)] + [
        (rel if i % 2 else rel_int, mav.MAV_CMD_NAV_WAYPOINT, *deg_e7(n, e), 8.0)
        for i, (n, e) in enumerate(wps)
    ]
    assert gcs.upload(items) == mav.MAV_MISSION_ACCEPTED
    back = gcs.download()
    assert [(it.command, it.x, it.y, it.z) for it in back] == [
        (c, x, y, z) for _, c, x, y, z in items
    ]
    main, sub = PX4_MODES["MISSION"]
    gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert gcs.command(mav.MAV_CMD_DO_SET_MODE, 1 | 128, main, sub) == 0
    reached = []

    def watch():
        msg = gcs.get("MISSION_ITEM_REACHED")
        if msg is not None and (not reached or reached[-1] != msg.seq):
            reached.append(msg.seq)
            if msg.seq >= 1:
                n, e = wps[msg.seq - 1]
                p = gcs.local()
                assert math.dist(p, (n, e, -8.0)) < 1.0
        return reached[-1:] == [3]

    assert gcs.pump(60, watch)
    assert reached == [0, 1, 2, 3]
    assert gcs.pump(
        3,
        lambda: (
            gcs.get("MISSION_CURRENT")
            and gcs.get("MISSION_CURRENT").mission_state == mav.MISSION_STATE_COMPLETE
        ),
    )
    gcs.link.mav.mission_clear_all_send(1, 1, 0)
    assert gcs.pump(3, lambda: gcs.get("MISSION_ACK"))
    assert gcs.download() == []
    assert gcs.command(mav.MAV_CMD_DO_SET_MODE, 1 | 128, main, sub) == mav.MAV_RESULT_DENIED


def test_geofence_is_a_separate_list(stub_and_gcs, deg_e7):
    _, gcs = stub_and_gcs
    gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
    fence = [
        (mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, *deg_e7(n, e), 0.0)
        for n, e in ((-50, -50), (50, -50), (50, 50), (-50, 50))
    ]
    assert gcs.upload(fence, mission_type=mav.MAV_MISSION_TYPE_FENCE) == 0
    assert len(gcs.download(mav.MAV_MISSION_TYPE_FENCE)) == 4
    assert gcs.download(mav.MAV_MISSION_TYPE_MISSION) == []


def test_leaving_the_geofence_returns_to_launch(stub_and_gcs, deg_e7):
    _, gcs = stub_and_gcs
    gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
    circle = [(mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, *deg_e7(0, 0), 0.0)]
    gcs.link.mav.mission_count_send(1, 1, 1, mav.MAV_MISSION_TYPE_FENCE)
    assert gcs.pump(3, lambda: gcs.get("MISSION_REQUEST_INT"))
    gcs.link.mav.mission_item_int_send(
        1,
        1,
        0,
        mav.MAV_FRAME_GLOBAL,
        circle[0][1],
        0,
        1,
        12.0,
        0,
        0,
        0,
        circle[0][2],
        circle[0][3],
        0.0,
        mav.MAV_MISSION_TYPE_FENCE,
    )
    assert gcs.pump(3, lambda: gcs.get("MISSION_ACK"))
    gcs.take_off(5.0)
    lat, lon = deg_e7(25.0, 0.0)
    gcs.link.mav.command_int_send(
        1,
        1,
        mav.MAV_FRAME_GLOBAL,
        mav.MAV_CMD_DO_REPOSITION,
        0,
        0,
        -1,
        1,
        0,
        math.nan,
        lat,
        lon,
        493.0,
    )
    assert gcs.pump(30, lambda: gcs.mode() == "RTL")
    assert any("geofence" in t for t in gcs.texts)
    north = gcs.local()[0]
    assert 11.0 < north < 16.0  # turned back just past the 12 m fence
