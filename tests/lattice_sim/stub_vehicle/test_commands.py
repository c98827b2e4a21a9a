"""The command table: decoding, dispatch by MAV_CMD id, MAV_RESULTs."""

import math

import numpy as np
import pytest

from lattice_sim.stub_vehicle.commands import COMMANDS, Command, Commands
from lattice_sim.stub_vehicle.frames import PX4_SITL_HOME
from lattice_sim.stub_vehicle.telemetry import Telemetry
from mavlink_bridge.dialect import mav

nan = math.nan
ACCEPTED, DENIED = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_DENIED
UNSUPPORTED = mav.MAV_RESULT_UNSUPPORTED


def command(cmd: int, *params: float) -> Command:
    return Command(cmd, *params, *([0.0] * (7 - len(params))))


@pytest.fixture
def commands(make_autopilot):
    """``commands(flavour="px4", set_mode_command=True, **config)``: ``(commands,
    autopilot, sent)``."""

    def make(flavour="px4", set_mode_command=True, **config):
        ap, sent, _ = make_autopilot(flavour, **config)
        tel = Telemetry(ap, sent.append, lambda sigma: np.zeros(3))
        return Commands(ap, tel, set_mode_command), ap, sent

    return make


def test_command_long_and_command_int_decode_to_the_same_command():
    long = mav.MAVLink_command_long_message(1, 1, 192, 0, -1, 1, 0, nan, 47.5, 8.5, 500.0)
    lat, lon = round(47.5 * 1e7), round(8.5 * 1e7)
    as_int = mav.MAVLink_command_int_message(1, 1, 0, 192, 0, 0, -1, 1, 0, nan, lat, lon, 500.0)
    a, b = Command.from_message(long), Command.from_message(as_int)
    assert (a.command, a.param1, a.param2, a.param7) == (192, -1, 1, 500.0)
    assert (b.param5, b.param6, b.param7) == pytest.approx((47.5, 8.5, 500.0))
    assert math.isnan(a.param4) and math.isnan(b.param4)


def test_the_table_is_keyed_by_mav_cmd_id():
    assert set(COMMANDS) == {
        mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_NAV_LAND,
        mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, mav.MAV_CMD_DO_SET_MODE, mav.MAV_CMD_DO_REPOSITION,
        mav.MAV_CMD_MISSION_START, mav.MAV_CMD_DO_SET_MISSION_CURRENT,
        mav.MAV_CMD_DO_CHANGE_SPEED, mav.MAV_CMD_REQUEST_MESSAGE,
        mav.MAV_CMD_GET_HOME_POSITION, mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
        mav.MAV_CMD_SET_MESSAGE_INTERVAL,
    }  # fmt: skip


def test_other_commands_are_unsupported(commands):
    run, _, _ = commands()
    assert run(command(60000)) == UNSUPPORTED
    assert run(command(mav.MAV_CMD_DO_FLIGHTTERMINATION, 1)) == UNSUPPORTED


def test_arm_take_off_land(commands):
    run, ap, _ = commands()
    ap.advance(0.05)
    assert run(command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)) == ACCEPTED and ap.armed
    assert run(command(mav.MAV_CMD_NAV_TAKEOFF, *[nan] * 6, 498.0)) == ACCEPTED
    assert ap.mode == "TAKEOFF" and ap.kin.target_position[2] == pytest.approx(-10.0)
    ap.advance(1.0)
    assert run(command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)) == DENIED
    assert run(command(mav.MAV_CMD_NAV_LAND)) == ACCEPTED and ap.mode == "LAND"
    assert run(command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)) == ACCEPTED  # forced
    assert not ap.armed


def test_a_nan_force_flag_is_malformed_only_in_the_air(commands):
    run, ap, _ = commands()
    ap.advance(0.05)
    run(command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    assert run(command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, nan)) == ACCEPTED
    run(command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    run(command(mav.MAV_CMD_NAV_TAKEOFF, *[nan] * 7))
    ap.advance(1.0)
    with pytest.raises(ValueError):
        run(command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, nan))


@pytest.mark.parametrize(
    ("flavour", "p2", "p3", "mode"),
    [("px4", 4, 3, "HOLD"), ("px4", 3, 0, "POSCTL"), ("ardupilot", 17, 0, "BRAKE")],
)
def test_do_set_mode_in_the_flavours_numbers(commands, flavour, p2, p3, mode):
    run, ap, _ = commands(flavour)
    assert run(command(mav.MAV_CMD_DO_SET_MODE, 1, p2, p3)) == ACCEPTED and ap.mode == mode
    assert run(command(mav.MAV_CMD_DO_SET_MODE, 1, nan, 0)) == UNSUPPORTED
    assert run(command(mav.MAV_CMD_DO_SET_MODE, 1, 99, 0)) == UNSUPPORTED


def test_without_do_set_mode_it_is_unsupported(commands):
    run, ap, sent = commands("ardupilot", set_mode_command=False)
    assert run(command(mav.MAV_CMD_DO_SET_MODE, 1, 4)) == UNSUPPORTED
    assert ap.mode == "STABILIZE" and sent == []


def test_reposition_mission_and_speed(commands):
    run, ap, sent = commands()
    assert run(command(mav.MAV_CMD_DO_REPOSITION, -1, 1, 0, nan, 47.4, 8.5, 500)) == DENIED
    assert run(command(mav.MAV_CMD_MISSION_START, 0, 0)) == DENIED  # no mission
    assert run(command(mav.MAV_CMD_DO_SET_MISSION_CURRENT, 0)) == ACCEPTED
    assert sent[-1].get_type() == "MISSION_CURRENT"
    assert run(command(mav.MAV_CMD_DO_CHANGE_SPEED, 1, 2.5)) == ACCEPTED
    assert ap.kin.speed_override_m_s == 2.5


def test_message_requests_and_intervals(commands):
    run, _, sent = commands()
    home = mav.MAVLINK_MSG_ID_HOME_POSITION
    assert run(command(mav.MAV_CMD_REQUEST_MESSAGE, home)) == ACCEPTED
    assert run(command(mav.MAV_CMD_GET_HOME_POSITION)) == ACCEPTED
    assert run(command(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES)) == ACCEPTED
    assert [m.get_type() for m in sent] == ["HOME_POSITION", "HOME_POSITION", "AUTOPILOT_VERSION"]
    assert sent[0].latitude == round(PX4_SITL_HOME.lat_deg * 1e7)
    assert run(command(mav.MAV_CMD_REQUEST_MESSAGE, 9999)) == UNSUPPORTED
    assert run(command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 1e6)) == ACCEPTED
    assert run(command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1e6)) == UNSUPPORTED
