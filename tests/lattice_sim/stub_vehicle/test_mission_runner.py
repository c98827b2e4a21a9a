"""Mission execution on its own: item starts, arrivals, progress messages."""

import math

import numpy as np
import pytest

from lattice_sim.stub_vehicle.frames import PX4_SITL_HOME, LocalFrame
from lattice_sim.stub_vehicle.kinematics import Kinematics
from lattice_sim.stub_vehicle.mission_runner import MissionRunner, start_item
from lattice_sim.stub_vehicle.missions import MissionItem
from mavlink_bridge.dialect import mav

FRAME = LocalFrame(PX4_SITL_HOME)
REL, AMSL = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_INT


def item(seq, command, n=0.0, e=0.0, z=0.0, frame=REL, p2=0.0, p4=math.nan):
    x = y = 0
    if n or e:
        lat, lon, _ = FRAME.to_geodetic(np.array([n, e, 0.0]))
        x, y = round(lat * 1e7), round(lon * 1e7)
    return MissionItem(seq, frame, command, 0, 1, 0.0, p2, 0.0, p4, x, y, z)


@pytest.mark.parametrize(
    ("it", "target"),
    [
        (item(0, mav.MAV_CMD_NAV_TAKEOFF, z=7.0), [3, 4, -7]),
        (item(0, mav.MAV_CMD_NAV_TAKEOFF, z=7.0, frame=mav.MAV_FRAME_MISSION), [3, 4, -2.5]),
        (item(0, mav.MAV_CMD_NAV_WAYPOINT, 10, -5, 8.0), [10, -5, -8]),
        (item(0, mav.MAV_CMD_NAV_WAYPOINT, 10, -5, 498.0, frame=AMSL), [10, -5, -10]),
        (item(0, mav.MAV_CMD_NAV_WAYPOINT, z=6.0), [3, 4, -6]),  # lat/lon 0: here
        (item(0, mav.MAV_CMD_NAV_LAND, 10, -5, 8.0), [10, -5, 0]),
        (item(0, mav.MAV_CMD_NAV_LOITER_UNLIM, 10, -5, 8.0), [10, -5, -8]),
    ],
)
def test_what_an_item_flies_to(it, target):
    kin = Kinematics(position_ned_m=np.array([3.0, 4.0, -1.0]))
    assert start_item(it, kin, FRAME, takeoff_alt_m=2.5) is False
    np.testing.assert_allclose(kin.target_position, target, atol=0.02)


def test_items_that_are_no_target():
    kin = Kinematics()
    assert start_item(item(0, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH), kin, FRAME, 2.5) is True
    assert start_item(item(0, mav.MAV_CMD_DO_CHANGE_SPEED, p2=3.0), kin, FRAME, 2.5) is False
    assert kin.speed_override_m_s == 3.0 and kin.target_position is None
    start_item(item(0, mav.MAV_CMD_DO_CHANGE_SPEED, p2=-1.0), kin, FRAME, 2.5)
    assert kin.speed_override_m_s == 3.0  # not a speed: ignored


def test_a_waypoint_with_a_heading():
    kin = Kinematics()
    start_item(item(0, mav.MAV_CMD_NAV_WAYPOINT, 5, 0, 5.0, p4=90.0), kin, FRAME, 2.5)
    kin.step(10.0)
    assert kin.yaw_deg == pytest.approx(90.0)


def test_progress_nav_items_on_arrival_others_at_once():
    kin, sent, said = Kinematics(), [], []
    lists = {0: [item(0, mav.MAV_CMD_NAV_WAYPOINT, 5, 0, 5.0),
                 item(1, mav.MAV_CMD_DO_CHANGE_SPEED, p2=2.0),
                 item(2, mav.MAV_CMD_NAV_WAYPOINT, 0, 5, 5.0)]}  # fmt: skip
    runner = MissionRunner(lists, False, kin, FRAME, sent.append, said.append)

    def step(arrived, armed=True):
        return runner.step(arrived, armed, lambda: 2.5)

    assert not step(True, armed=False) and runner.seq == 0 and sent == []
    step(False)  # starts item 0
    assert kin.target_position is not None and sent == []
    step(False)
    assert sent == []  # not there yet
    step(True)
    assert [m.get_type() for m in sent] == ["MISSION_ITEM_REACHED", "MISSION_CURRENT"]
    assert (sent[0].seq, sent[1].seq, runner.seq) == (0, 1, 1)
    step(False)  # starts item 1, a command
    step(False)  # done at once
    assert sent[-2].seq == 1 and runner.seq == 2 and kin.speed_override_m_s == 2.0
    step(False)
    step(True)
    assert sent[-2].seq == 2 and runner.seq == 3 and said == ["Mission finished"]
    assert sent[-1].mission_state == mav.MISSION_STATE_COMPLETE
    assert not step(True) and len(sent) == 6  # done: nothing more


def test_item_0_is_skipped_when_it_is_home():
    kin, sent = Kinematics(), []
    lists = {0: [item(0, mav.MAV_CMD_NAV_WAYPOINT, 0, 0, 0.0),
                 item(1, mav.MAV_CMD_NAV_WAYPOINT, 5, 0, 5.0)]}  # fmt: skip
    runner = MissionRunner(lists, True, kin, FRAME, sent.append, lambda text: None)
    runner.step(False, True, lambda: 2.5)
    assert runner.seq == 1
    np.testing.assert_allclose(kin.target_position, [5, 0, -5], atol=0.02)
    runner.set_current(7)
    assert runner.seq == 2  # clamped: the end of the list
