"""Missions flown by the autopilot: item order, progress messages, ArduPilot's item 0."""

import math

from lattice_sim.stub_vehicle.flavours import Behaviour
from lattice_sim.stub_vehicle.missions import MissionItem
from mavlink_bridge.dialect import mav

ACCEPTED, DENIED = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_DENIED


def _reached(sent) -> list[int]:
    return [m.seq for m in sent.of_type("MISSION_ITEM_REACHED")]


def test_px4_flies_every_item_in_order_and_reports_progress(make_autopilot, fly, item):
    ap, sent, lists = make_autopilot()
    lists[0] = [item(0, 0, 0, 8, command=mav.MAV_CMD_NAV_TAKEOFF)] + [
        item(i, n, e, 8) for i, (n, e) in enumerate([(10, 0), (10, 10), (0, 10)], start=1)
    ]
    ap.mission_changed(0)
    assert sent.of_type("MISSION_CURRENT")[-1].mission_state == mav.MISSION_STATE_NOT_STARTED
    ap.arm()
    assert ap.request_mode("MISSION") == ACCEPTED
    positions = {}

    def watch():
        for seq in _reached(sent):
            positions.setdefault(seq, ap.kin.position_ned_m.copy())
        return ap.mission.seq == 4

    assert fly(ap, 120, until=watch)
    assert _reached(sent) == [0, 1, 2, 3]
    for seq, (n, e) in zip((1, 2, 3), [(10, 0), (10, 10), (0, 10)], strict=True):
        assert math.dist(positions[seq], (n, e, -8)) < 0.2
    assert "Mission finished" in sent.texts()
    last = sent.of_type("MISSION_CURRENT")[-1]
    assert (last.seq, last.total, last.mission_state) == (3, 4, mav.MISSION_STATE_COMPLETE)
    fly(ap, 5)
    assert math.dist(ap.kin.position_ned_m, (0, 10, -8)) < 0.01  # holds the last waypoint


def test_ardupilot_never_flies_item_0_home(airborne, fly, item):
    ap, sent, lists = airborne("ardupilot")
    lists[0] = [item(0, 0, 0, 0), item(1, 12, 4, 10), item(2, 12, -6, 10)]
    ap.mission_changed(0)
    assert ap.request_mode("AUTO") == ACCEPTED and ap.behaviour is Behaviour.MISSION
    assert fly(ap, 60, until=lambda: ap.mission.seq == 3)
    assert _reached(sent) == [1, 2]
    assert math.dist(ap.kin.position_ned_m, (12, -6, -10)) < 0.2


def test_a_mission_starts_where_it_is_told(airborne, fly, item):
    ap, sent, lists = airborne()
    assert ap.start_mission(0) == DENIED  # nothing to fly
    lists[0] = [item(i, 5 * i, 0, 10) for i in range(4)]
    ap.mission_changed(0)
    assert ap.start_mission(2) == ACCEPTED and ap.mode == "MISSION"
    assert fly(ap, 60, until=lambda: ap.mission.seq == 4)
    assert _reached(sent) == [2, 3]
    ap.set_mission_current(1)
    assert sent.of_type("MISSION_CURRENT")[-1].seq == 1
    assert fly(ap, 60, until=lambda: ap.mission.seq == 4)
    assert _reached(sent) == [2, 3, 1, 2, 3]


def test_mission_items_that_return_or_change_speed(airborne, fly, item):
    ap, _, lists = airborne()
    speed = MissionItem(0, 2, mav.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 1.0, 2.0, -1, 0, 0, 0, 0.0)
    home = MissionItem(2, 2, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 1, 0, 0, 0, 0, 0, 0, 0.0)
    lists[0] = [speed, item(1, 10, 0, 10), home]
    ap.mission_changed(0)
    ap.request_mode("MISSION")
    fly(ap, 2)
    assert ap.kin.speed_override_m_s == 2.0
    assert max(abs(ap.kin.velocity_ned_m_s)) <= 2.0 + 1e-9
    assert fly(ap, 60, until=lambda: ap.mode == "RTL")
    assert fly(ap, 120, until=lambda: not ap.armed)


def test_a_new_mission_starts_at_item_0(make_autopilot, item):
    ap, sent, lists = make_autopilot()
    lists[0] = [item(i, i, 0, 5) for i in range(3)]
    ap.set_mission_current(2)
    ap.mission_changed(1)  # the fence changed: the mission did not
    assert ap.mission.seq == 2
    ap.mission_changed(0)
    assert ap.mission.seq == 0 and sent.of_type("MISSION_CURRENT")[-1].seq == 0


def test_change_speed_and_back_to_the_limit(make_autopilot):
    ap, _, _ = make_autopilot()
    ap.change_speed(3.0)
    assert ap.kin.speed_override_m_s == 3.0
    ap.change_speed(-1.0)
    assert ap.kin.speed_override_m_s is None
