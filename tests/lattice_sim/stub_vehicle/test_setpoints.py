"""Setpoint messages decoded from their frames, and what their type mask flies."""

import math

import numpy as np
import pytest

from lattice_sim.stub_vehicle.frames import PX4_SITL_HOME, LocalFrame
from lattice_sim.stub_vehicle.kinematics import Kinematics
from lattice_sim.stub_vehicle.setpoints import Setpoint, global_setpoint, local_setpoint
from mavlink_bridge.dialect import mav

POSITION_ONLY = 0b0000_1101_1111_1000
FRAME = LocalFrame(PX4_SITL_HOME)


def local(frame, x, y, z, mask=POSITION_ONLY):
    return mav.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, x, y, z, 0.5, -0.5, 0.25, 0, 0, 0, 1.0, 0
    )


def test_local_and_offset_frames():
    kin = Kinematics(position_ned_m=np.array([1.0, 2.0, -3.0]))
    ned = local_setpoint(local(mav.MAV_FRAME_LOCAL_NED, 5, 6, -7), kin)
    offset = local_setpoint(local(mav.MAV_FRAME_LOCAL_OFFSET_NED, 5, 6, -7), kin)
    assert ned.position_ned_m() == pytest.approx([5, 6, -7])
    assert offset.position_ned_m() == pytest.approx([6, 8, -10])
    assert ned.velocity_ned_m_s == (0.5, -0.5, 0.25) and ned.yaw_rad == 1.0
    assert local_setpoint(local(mav.MAV_FRAME_BODY_NED, 5, 6, -7), kin) is None


@pytest.mark.parametrize(
    ("frame", "alt", "down"),
    [
        (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 7.0, -7.0),
        (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, 7.0, -7.0),  # the superseded number
        (mav.MAV_FRAME_GLOBAL_INT, 497.0, -9.0),
        (mav.MAV_FRAME_GLOBAL, 497.0, -9.0),
    ],
)
def test_global_frames_with_relative_or_amsl_altitudes(frame, alt, down):
    lat, lon, _ = FRAME.to_geodetic(np.array([-6.0, 9.0, 0.0]))
    msg = mav.MAVLink_set_position_target_global_int_message(
        0, 1, 1, frame, POSITION_ONLY, round(lat * 1e7), round(lon * 1e7), alt,
        0, 0, 0, 0, 0, 0, 0, 0,
    )  # fmt: skip
    sp = global_setpoint(msg, FRAME)
    np.testing.assert_allclose(sp.position_ned_m(), [-6.0, 9.0, down], atol=0.02)


def test_a_global_setpoint_in_a_local_frame_is_ignored():
    msg = mav.MAVLink_set_position_target_global_int_message(
        0, 1, 1, mav.MAV_FRAME_LOCAL_NED, POSITION_ONLY, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    assert global_setpoint(msg, FRAME) is None


def test_the_type_mask_chooses_position_velocity_and_yaw():
    kin = Kinematics()
    calls = []

    def where():
        calls.append(1)
        return np.array([1.0, 2.0, -3.0])

    position_and_yaw = 0b0000_1001_1111_1000
    Setpoint(position_and_yaw, math.pi / 2, (9.0, 9.0, 9.0), where).fly(kin)
    assert kin.target_position == pytest.approx([1, 2, -3]) and calls == [1]
    kin.step(1.0)
    assert kin.yaw_deg == pytest.approx(60.0)  # turning to 90° at 60°/s
    velocity_only = 0b0000_0101_1100_0111  # yaw ignored too
    Setpoint(velocity_only, 0.0, (1.0, 0.0, 0.0), where).fly(kin)
    assert kin.target_position is None and calls == [1]  # the position was not needed
    kin.step(2.0)
    assert kin.velocity_ned_m_s[0] == pytest.approx(1.0) and kin.yaw_deg == pytest.approx(90.0)
