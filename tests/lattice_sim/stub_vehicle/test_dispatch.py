"""Incoming messages reach their handler, and only when addressed to this vehicle."""

import numpy as np
import pytest

from lattice_sim.stub_vehicle.autopilot import Autopilot
from lattice_sim.stub_vehicle.commands import Commands
from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.dispatch import MISSION_MESSAGES, Dispatcher
from lattice_sim.stub_vehicle.missions import MissionProtocol
from lattice_sim.stub_vehicle.params import ParamProtocol
from lattice_sim.stub_vehicle.telemetry import Telemetry
from mavlink_bridge.dialect import mav


@pytest.fixture
def stack(wire, recorder):
    """``stack(flavour="px4")``: ``(receive, autopilot, sent)``; ``receive(msg, system,
    component)`` hands ``msg`` over as if it came from that sender."""

    def make(flavour="px4"):
        sent = recorder()
        missions = MissionProtocol(mav.MAVLink(None, 1, 1), sent.append)
        ap = Autopilot(StubConfig(flavour=flavour), sent.append, missions.lists)
        tel = Telemetry(ap, sent.append, lambda sigma: np.zeros(3))
        dispatch = Dispatcher(
            ap, Commands(ap, tel, True), missions, ParamProtocol(ap, sent.append), sent.append
        )

        def receive(msg, system=255, component=190):
            dispatch(wire(msg, system, component))

        return receive, ap, sent

    return make


def arm(target: int = 1):
    return mav.MAVLink_command_long_message(target, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                            1, 0, 0, 0, 0, 0, 0)  # fmt: skip


def test_a_command_is_acknowledged_to_its_sender(stack):
    receive, ap, sent = stack()
    ap.advance(0.05)
    receive(arm(), 250, 191)
    ack = sent.of_type("COMMAND_ACK")[-1]
    assert (ack.command, ack.result) == (mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert (ack.target_system, ack.target_component) == (250, 191)
    assert ap.armed


def test_messages_for_another_system_are_ignored_broadcasts_are_not(stack):
    receive, ap, sent = stack()
    receive(arm(target=7))
    assert sent == [] and not ap.armed
    receive(arm(target=0))
    assert ap.armed and sent.of_type("COMMAND_ACK")


@pytest.mark.parametrize(
    ("flavour", "custom", "mode"),
    [("px4", 3 << 16, "POSCTL"), ("px4", 4 << 16 | 6 << 24, "LAND"), ("ardupilot", 17, "BRAKE")],
)
def test_the_set_mode_message(stack, flavour, custom, mode):
    receive, ap, sent = stack(flavour)
    receive(mav.MAVLink_set_mode_message(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom))
    assert ap.mode == mode and sent.texts() == [f"Mode {mode}"]
    assert sent.of_type("COMMAND_ACK") == []  # a message, not a command


def test_a_setpoint_in_guided(stack):
    receive, ap, _ = stack("ardupilot")
    ap.advance(0.05)
    ap.arm()
    ap.request_mode("GUIDED")
    position_only = 0b0000_1101_1111_1000
    target = mav.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mav.MAV_FRAME_LOCAL_NED, position_only, 3.0, 2.0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    receive(target)
    assert ap.kin.target_position == pytest.approx([3.0, 2.0, -5.0])


def test_ground_station_heartbeats_keep_the_link_other_autopilots_do_not(stack):
    receive, ap, _ = stack()
    gcs = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    quad = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, 0, 3)
    receive(quad, 2, 1)  # another vehicle
    assert ap.failsafes._gcs_seen_s is None
    ap.advance(1.0)
    receive(quad, 2, 191)  # a companion computer on another component
    assert ap.failsafes._gcs_seen_s == ap.time_s
    ap.advance(1.0)
    receive(gcs, 255, 1)
    assert ap.failsafes._gcs_seen_s == ap.time_s


def test_timesync_requests_are_answered_with_vehicle_time(stack):
    receive, ap, sent = stack()
    ap.advance(2.5)
    receive(mav.MAVLink_timesync_message(0, 123456))
    receive(mav.MAVLink_timesync_message(99, 123456))  # an answer: not ours to answer
    (reply,) = sent.of_type("TIMESYNC")
    assert (reply.tc1, reply.ts1) == (int(2.5e9), 123456)


def test_mission_and_parameter_messages_reach_their_protocols(stack):
    receive, ap, sent = stack()
    receive(mav.MAVLink_mission_count_message(1, 1, 2, 0))
    assert sent.of_type("MISSION_REQUEST_INT")[-1].seq == 0
    receive(mav.MAVLink_param_request_list_message(1, 1))
    assert len(sent.of_type("PARAM_VALUE")) == len(ap.params)
    receive(mav.MAVLink_mission_set_current_message(1, 1, 0))
    assert sent[-1].get_type() == "MISSION_CURRENT"
    assert {"MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK"} <= MISSION_MESSAGES
    assert "MISSION_SET_CURRENT" not in MISSION_MESSAGES


def test_a_malformed_command_raises_for_the_loop_to_report(stack):
    receive, _, sent = stack()
    request = mav.MAVLink_command_long_message(
        1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, float("nan"), 0, 0, 0, 0, 0, 0
    )
    with pytest.raises(ValueError):
        receive(request)
    assert sent.of_type("COMMAND_ACK") == []
