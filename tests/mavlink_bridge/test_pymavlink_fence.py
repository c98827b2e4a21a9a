"""The geofence upload protocol against a scripted vehicle: count, requests, items, ACK."""

import asyncio

import pytest

from mavlink_bridge import pymavlink_fence
from mavlink_bridge.dialect import mav
from mavlink_bridge.errors import LinkLost, MissionUploadError
from mavlink_bridge.pymavlink_fence import FenceUpload

URL = "udpin://127.0.0.1:14540"
FENCE = mav.MAV_MISSION_TYPE_FENCE
SQUARE = [(47.3977, 8.5455), (47.3983, 8.5455), (47.3983, 8.5463), (47.3977, 8.5463)]


def request(seq, mission_type=FENCE):
    return mav.MAVLink_mission_request_int_message(255, 190, seq, mission_type)


def ack(result=mav.MAV_MISSION_ACCEPTED):
    return mav.MAVLink_mission_ack_message(255, 190, result, FENCE)


class Vehicle:
    """A link's ``mav`` whose vehicle answers with ``script(sent_message)``."""

    def __init__(self, script):
        self.script, self.sent, self.mav = script, [], self
        self._encoder = mav.MAVLink(None, srcSystem=255, srcComponent=190)
        self.fence: FenceUpload | None = None

    def __getattr__(self, name):  # the encoders: mission_count_encode, …
        return getattr(self._encoder, name)

    def send(self, msg):
        self.sent.append(msg)
        for answer in self.script(msg):
            asyncio.get_running_loop().call_soon(self.fence.on_message, answer)


def make(script, *, check_link=lambda: None):
    vehicle = Vehicle(script)
    vehicle.fence = FenceUpload(vehicle, URL, system_id=lambda: 2, check_link=check_link)
    return vehicle, vehicle.fence


def upload(script, vertices=SQUARE, *, before=()):
    vehicle, fence = make(script)
    for msg in before:
        fence.on_message(msg)
    asyncio.run(fence.upload(vertices))
    return vehicle.sent


def obliging(msg):
    """A vehicle that asks for every item in turn, then accepts."""
    if msg.get_type() == "MISSION_COUNT":
        return [request(0)]
    if msg.seq + 1 < len(SQUARE):
        return [request(msg.seq + 1)]
    return [ack()]


def test_the_polygon_goes_up_item_by_item_until_accepted():
    sent = upload(obliging)
    count, *items = sent
    assert count.get_type() == "MISSION_COUNT"
    assert (count.target_system, count.count, count.mission_type) == (2, 4, FENCE)
    assert [it.seq for it in items] == [0, 1, 2, 3]
    assert [(it.x, it.y) for it in items] == [
        (round(lat * 1e7), round(lon * 1e7)) for lat, lon in SQUARE
    ]
    for it in items:
        assert it.command == mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
        assert (it.frame, it.mission_type, it.param1, it.target_system) == (
            mav.MAV_FRAME_GLOBAL, FENCE, 4.0, 2,
        )  # fmt: skip


def test_answers_of_other_mission_types_and_of_an_earlier_upload_are_not_ours():
    def with_noise(msg):
        return [request(0, mav.MAV_MISSION_TYPE_MISSION), *obliging(msg)]

    sent = upload(with_noise, before=[ack(), request(3)])
    assert [m.get_type() for m in sent] == ["MISSION_COUNT"] + ["MISSION_ITEM_INT"] * 4
    assert [m.seq for m in sent[1:]] == [0, 1, 2, 3]


def test_firmware_that_ignores_the_mission_type_is_told_apart_and_cancelled(monkeypatch):
    monkeypatch.setattr(pymavlink_fence, "_ANSWER_TIMEOUT_S", 0.05)
    mission = mav.MAV_MISSION_TYPE_MISSION

    def ardupilot_35(msg):  # answers a FENCE count as an ordinary mission upload
        return [request(0, mission)] if msg.get_type() == "MISSION_COUNT" else []

    vehicle, fence = make(ardupilot_35)
    with pytest.raises(MissionUploadError, match="ignores mission_type"):
        asyncio.run(fence.upload(SQUARE))
    count, cancel = vehicle.sent  # no vertex went up as a mission item
    assert count.get_type() == "MISSION_COUNT" and cancel.get_type() == "MISSION_ACK"
    assert (cancel.type, cancel.mission_type) == (mav.MAV_MISSION_OPERATION_CANCELLED, mission)


def test_a_refusal_names_the_mission_result_and_the_url():
    with pytest.raises(MissionUploadError) as info:
        upload(lambda msg: [ack(mav.MAV_MISSION_NO_SPACE)])
    assert info.value.reason == "MAV_MISSION_NO_SPACE" and URL in str(info.value)
    assert info.value.what == "geofence"


def test_a_request_for_an_item_that_does_not_exist_is_an_error():
    with pytest.raises(MissionUploadError, match="asked for item 9"):
        upload(lambda msg: [request(9)])


def test_silence_resends_the_last_message_five_times_then_gives_up(monkeypatch):
    monkeypatch.setattr(pymavlink_fence, "_ANSWER_TIMEOUT_S", 0.01)
    answered = []

    def first_request_only(msg):
        if answered:
            return []
        answered.append(msg)
        return [request(0)]

    vehicle, fence = make(first_request_only)
    with pytest.raises(MissionUploadError, match="no answer"):
        asyncio.run(fence.upload(SQUARE))
    sent = [(m.get_type(), getattr(m, "seq", None)) for m in vehicle.sent]
    assert sent == [("MISSION_COUNT", None)] + [("MISSION_ITEM_INT", 0)] * 6


def test_silence_from_a_lost_vehicle_is_a_lost_link(monkeypatch):
    monkeypatch.setattr(pymavlink_fence, "_ANSWER_TIMEOUT_S", 0.01)

    def lost():
        raise LinkLost(URL, 4.0)

    _, fence = make(lambda msg: [], check_link=lost)
    with pytest.raises(LinkLost):
        asyncio.run(fence.upload(SQUARE))
