"""The legacy firmware's parts without sockets: stream groups, the untyped mission
protocol, the command table."""

import math

import numpy as np
import pytest

from lattice_sim.stub_vehicle import missions as protocol
from lattice_sim.stub_vehicle.commands import COMMANDS, LEGACY_MISSING, Commands
from lattice_sim.stub_vehicle.firmware import LEGACY_ARDUCOPTER, STREAM_RATE_PARAMS
from lattice_sim.stub_vehicle.missions import MissionProtocol
from lattice_sim.stub_vehicle.streams import GROUPS, LegacyStreams, rate_hz
from lattice_sim.stub_vehicle.telemetry import DEFAULT_PERIODS_S, Telemetry
from mavlink_bridge.dialect import mav

GPI, LPN = mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED


@pytest.fixture
def streams(make_autopilot, wire):
    """``(streams, telemetry, autopilot, request)``: a legacy vehicle's stream groups;
    ``request(stream_id, rate_hz, start_stop=1)`` sends them a REQUEST_DATA_STREAM."""
    ap, sent, _ = make_autopilot("ardupilot", firmware="legacy")
    tel = Telemetry(ap, sent.append, lambda sigma: np.zeros(3))
    groups = LegacyStreams(ap, tel)

    def request(stream_id, rate, start_stop=1):
        msg = mav.MAVLink_request_data_stream_message(1, 1, stream_id, rate, start_stop)
        groups.request(wire(msg))

    return groups, tel, ap, request


def test_every_stream_starts_off_and_a_group_sets_its_messages(streams):
    _groups, tel, ap, request = streams
    assert set(tel.periods_s) == set(DEFAULT_PERIODS_S)
    assert all(math.isinf(p) for p in tel.periods_s.values())
    request(mav.MAV_DATA_STREAM_POSITION, 5)
    assert (tel.periods_s[GPI], tel.periods_s[LPN]) == (0.2, 0.2)
    assert ap.params["SR0_POSITION"] == 5.0
    assert math.isinf(tel.periods_s[mav.MAVLINK_MSG_ID_ATTITUDE])
    request(mav.MAV_DATA_STREAM_POSITION, 5, start_stop=2)  # neither start nor stop
    request(mav.MAV_DATA_STREAM_POSITION, 5, start_stop=0)
    assert math.isinf(tel.periods_s[GPI])


def test_all_groups_capped_at_50_hz_never_home(streams):
    groups, tel, _ap, request = streams
    request(mav.MAV_DATA_STREAM_ALL, 200)
    assert groups.rates_hz() == dict.fromkeys(STREAM_RATE_PARAMS, 50)
    grouped = {m for ids in GROUPS.values() for m in ids}
    assert {m: p for m, p in tel.periods_s.items() if m in grouped} == dict.fromkeys(grouped, 0.02)
    for never in ("HOME_POSITION", "EXTENDED_SYS_STATE"):
        assert math.isinf(tel.periods_s[getattr(mav, f"MAVLINK_MSG_ID_{never}")])
    request(5, 3)  # no such group: nothing changes
    assert groups.rates_hz() == dict.fromkeys(STREAM_RATE_PARAMS, 50)


def test_a_parameter_set_any_way_applies_on_the_next_poll(streams):
    groups, tel, ap, _ = streams
    ap.set_param("SR0_EXT_STAT", 2.5)  # an integer parameter: 2 Hz
    groups.poll()
    assert tel.periods_s[mav.MAVLINK_MSG_ID_SYS_STATUS] == 0.5
    assert [rate_hz(v) for v in (-1.0, 0.0, 1.995, 3.0, 80.0, math.nan)] == [0, 0, 2, 3, 50, 0]


def test_the_legacy_command_table():
    ap_names = [p.name for p in LEGACY_ARDUCOPTER.params]
    assert {"SR0_POSITION", "FENCE_TOTAL", "FENCE_ENABLE", "FENCE_ACTION"} <= set(ap_names)
    assert LEGACY_MISSING <= COMMANDS.keys()


def test_a_legacy_vehicle_has_none_of_the_missing_commands(make_autopilot):
    ap, sent, _ = make_autopilot("ardupilot", firmware="legacy")
    tel = Telemetry(ap, sent.append, lambda sigma: np.zeros(3))
    table = Commands(ap, tel, set_mode_command=True, legacy=True).table
    assert not LEGACY_MISSING & table.keys()
    assert mav.MAV_CMD_DO_FENCE_ENABLE in table
    assert mav.MAV_CMD_DO_FENCE_ENABLE not in Commands(ap, tel, True).table


@pytest.fixture
def untyped(wire, monkeypatch):
    """``(protocol, sent)``: an untyped (legacy) mission protocol of system 1."""
    monkeypatch.setattr(protocol.time, "monotonic", lambda: 100.0)
    sent: list = []
    proto = MissionProtocol(mav.MAVLink(None, 1, 1), sent.append, typed=False)
    original = proto.handle
    proto.handle = lambda msg: original(wire(msg))
    return proto, sent


def _item(seq, x, mtype=0):
    return mav.MAVLink_mission_item_int_message(
        1, 1, seq, 3, 16, 0, 1, 0, 0.5, 0, math.nan, x, 85455940, 10.0, mtype
    )


def test_an_interrupted_upload_leaves_new_items_before_old_ones(untyped):
    proto, sent = untyped
    proto.handle(mav.MAVLink_mission_count_message(1, 1, 3, 0))
    for seq in range(3):
        proto.handle(_item(seq, 100 + seq))
    proto.handle(mav.MAVLink_mission_count_message(1, 1, 2, mav.MAV_MISSION_TYPE_RALLY))
    assert [it.x for it in proto.lists[0]] == [100, 101]  # truncated at once
    assert (sent[-1].get_type(), sent[-1].mission_type) == ("MISSION_REQUEST", 0)
    proto.handle(_item(0, 200, mav.MAV_MISSION_TYPE_RALLY))  # then the client gives up
    assert [it.x for it in proto.lists[0]] == [200, 101]
    assert proto.lists[0][0].mission_type == 0
    assert proto.lists[mav.MAV_MISSION_TYPE_RALLY] == []
    proto.handle(mav.MAVLink_mission_clear_all_message(1, 1, mav.MAV_MISSION_TYPE_FENCE))
    assert proto.lists[0] == []  # a fence clear clears the mission, as 3.5 does
