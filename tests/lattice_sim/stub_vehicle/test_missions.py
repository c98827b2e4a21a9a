"""The mission transfer protocol, without sockets."""

import math

import pytest

from lattice_sim.stub_vehicle import missions as protocol
from lattice_sim.stub_vehicle.missions import MissionItem, MissionProtocol
from mavlink_bridge.dialect import mav


@pytest.fixture
def transfer(wire, monkeypatch):
    """``(protocol, sent, changed, clock)``: the protocol of system 1, what it sent,
    the mission types it reported changed, and its wall clock (a list to move on)."""
    clock = [100.0]
    monkeypatch.setattr(protocol.time, "monotonic", lambda: clock[0])
    sent, changed = [], []
    proto = MissionProtocol(mav.MAVLink(None, 1, 1), sent.append, changed.append)
    original = proto.handle
    proto.handle = lambda msg: original(wire(msg))
    return proto, sent, changed, clock


def item_msg(seq, mtype=0, x=473977420):
    return mav.MAVLink_mission_item_int_message(
        1, 1, seq, 3, 16, 0, 1, 0, 0.5, 0, math.nan, x, 85455940, 10.0, mtype
    )


def test_upload_download_and_clear(transfer):
    proto, sent, changed, _ = transfer
    proto.handle(mav.MAVLink_mission_count_message(1, 1, 2, 0))
    assert (sent[-1].get_type(), sent[-1].seq) == ("MISSION_REQUEST_INT", 0)
    assert (sent[-1].target_system, sent[-1].target_component) == (255, 190)
    proto.handle(item_msg(0))
    proto.handle(item_msg(1))
    assert (sent[-1].get_type(), sent[-1].type) == ("MISSION_ACK", mav.MAV_MISSION_ACCEPTED)
    assert [it.seq for it in proto.lists[0]] == [0, 1] and changed == [0]
    assert isinstance(proto.lists[0][0], MissionItem) and proto.lists[0][0].x == 473977420
    proto.handle(mav.MAVLink_mission_request_list_message(1, 1, 0))
    assert (sent[-1].get_type(), sent[-1].count) == ("MISSION_COUNT", 2)
    proto.handle(mav.MAVLink_mission_request_int_message(1, 1, 1, 0))
    assert (sent[-1].get_type(), sent[-1].seq, sent[-1].z) == ("MISSION_ITEM_INT", 1, 10.0)
    proto.handle(mav.MAVLink_mission_request_int_message(1, 1, 5, 0))
    assert sent[-1].type == mav.MAV_MISSION_INVALID_SEQUENCE
    proto.handle(mav.MAVLink_mission_clear_all_message(1, 1, 0))
    assert proto.lists[0] == [] and changed == [0, 0]


def test_the_lists_are_separate_and_unknown_types_unsupported(transfer):
    proto, sent, changed, _ = transfer
    proto.handle(mav.MAVLink_mission_count_message(1, 1, 1, 1))
    proto.handle(item_msg(0, mtype=1))
    assert len(proto.lists[1]) == 1 and proto.lists[0] == [] and changed == [1]
    proto.handle(mav.MAVLink_mission_count_message(1, 1, 1, 7))
    assert sent[-1].type == mav.MAV_MISSION_UNSUPPORTED
    assert proto.handle(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)) is False


def test_unanswered_requests_are_repeated_then_given_up(transfer):
    proto, sent, _, clock = transfer
    proto.handle(mav.MAVLink_mission_count_message(1, 1, 3, 0))
    proto.handle(item_msg(0))
    sent.clear()
    proto.poll()
    assert sent == []  # not yet: 0.1 s
    for _ in range(30):
        clock[0] += 0.11
        proto.poll()
    assert [m.seq for m in sent] == [1] * 30
    clock[0] += 0.11
    proto.poll()
    assert (sent[-1].get_type(), sent[-1].type) == (
        "MISSION_ACK",
        mav.MAV_MISSION_OPERATION_CANCELLED,
    )
    assert proto.lists[0] == []


def test_the_completing_ack_is_repeated_until_the_client_moves_on(transfer):
    proto, sent, _, clock = transfer
    proto.handle(mav.MAVLink_mission_count_message(1, 1, 1, 0))
    proto.handle(item_msg(0))
    for _ in range(20):
        clock[0] += 0.11
        proto.poll()
    acks = [m for m in sent if m.get_type() == "MISSION_ACK"]
    assert len(acks) == 8
    proto.handle(item_msg(0))  # the client repeats its last item: the ACK was lost
    assert sent[-1].get_type() == "MISSION_ACK"
    sent.clear()
    proto.handle(mav.MAVLink_mission_count_message(1, 1, 1, 0))
    proto.handle(mav.MAVLink_mission_request_list_message(1, 1, 0))
    clock[0] += 0.11
    proto.poll()
    assert "MISSION_ACK" not in [m.get_type() for m in sent]  # moved on: no more ACKs


@pytest.mark.parametrize("x", [1e30, -1e30, float("inf"), float("nan")])
def test_a_float_item_no_int_item_could_carry_is_refused(x):
    """Found by fuzzing: such an item was stored and its download then failed to pack."""
    msg = mav.MAVLink_mission_item_message(
        1, 1, 0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, 16, 0, 1, 0, 0, 0, 0, x, 8.5, 10.0
    )
    with pytest.raises((ValueError, OverflowError)):
        MissionItem.from_message(msg)
