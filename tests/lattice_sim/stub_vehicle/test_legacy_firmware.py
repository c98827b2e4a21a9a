"""The legacy firmware (ArduCopter 3.5) over loopback UDP, with a plain pymavlink client:
its commands, its stream groups and its untyped mission protocol."""

import math
import time

import pytest

from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.vehicle import StubVehicle
from mavlink_bridge.dialect import mav

SPEEDUP = 5.0
UNSUPPORTED, FAILED = mav.MAV_RESULT_UNSUPPORTED, mav.MAV_RESULT_FAILED
GUIDED, RTL = 4, 6  # ArduCopter custom modes


@pytest.fixture
def legacy(free_udp_port, ground_station, stub_with):
    """A started legacy stub at 5x and its ground station, heartbeat seen."""
    port = free_udp_port()
    gcs = ground_station(port)
    vehicle = stub_with(port, speedup=SPEEDUP, flavour="ardupilot", firmware="legacy")
    try:
        assert gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
        yield vehicle, gcs
    finally:
        vehicle.stop()
        gcs.close()


def received(gcs, seconds: float) -> list:
    """Every message that arrives within ``seconds`` (answering heartbeats)."""
    out = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        msg = gcs.link.recv_match(blocking=True, timeout=0.05)
        if msg is None or msg.get_type() == "BAD_DATA":
            continue
        out.append(msg)
        gcs.latest[(msg.get_srcSystem(), msg.get_type())] = msg
        if msg.get_type() == "HEARTBEAT":
            gcs.link.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return out


def rate_hz(messages: list) -> float:
    """Vehicle-time rate of GLOBAL_POSITION_INTs, from their ``time_boot_ms``."""
    times = [m.time_boot_ms / 1000 for m in messages if m.get_type() == "GLOBAL_POSITION_INT"]
    assert len(times) >= 5, f"only {len(times)} GLOBAL_POSITION_INT"
    return (len(times) - 1) / (times[-1] - times[0])


def request_streams(gcs, stream_id: int, rate_hz: int, start_stop: int = 1) -> None:
    gcs.link.mav.request_data_stream_send(1, 1, stream_id, rate_hz, start_stop)


def test_legacy_needs_the_ardupilot_flavour():
    with pytest.raises(ValueError, match=r"firmware 'legacy' .* needs flavour 'ardupilot'"):
        StubConfig(firmware="legacy")
    with pytest.raises(ValueError, match="firmware 'ancient' is not one of current, legacy"):
        StubConfig(flavour="ardupilot", firmware="ancient")
    c = StubConfig(flavour="ardupilot", firmware="legacy")
    assert c.legacy and not c.do_set_mode  # legacy implies no DO_SET_MODE
    assert StubConfig().firmware == "current" and StubConfig().do_set_mode


def test_commands_3_5_lacks_and_those_it_answers_its_own_way(legacy):
    vehicle, gcs = legacy
    for command in (
        mav.MAV_CMD_SET_MESSAGE_INTERVAL,
        mav.MAV_CMD_REQUEST_MESSAGE,
        mav.MAV_CMD_DO_SET_MODE,
    ):
        assert gcs.command(command, 1, 4) == UNSUPPORTED, command
    assert vehicle.mode == "STABILIZE"  # DO_SET_MODE did not switch to GUIDED
    # Capabilities only with param 1 = 1, as Copter 3.5 checks.
    assert gcs.command(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0) == FAILED
    assert gcs.command(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) == 0
    assert gcs.command(mav.MAV_CMD_GET_HOME_POSITION) == 0
    assert gcs.pump(3, lambda: gcs.get("AUTOPILOT_VERSION") and gcs.get("HOME_POSITION"))
    version = gcs.get("AUTOPILOT_VERSION")
    assert version.flight_sw_version == 0x030507FF
    assert not version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    assert not version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    assert version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert gcs.get("HOME_POSITION").latitude == round(47.397742 * 1e7)


def test_home_is_refused_before_the_gps_fix(free_udp_port, ground_station, stub_with):
    port = free_udp_port()
    gcs = ground_station(port)
    vehicle = stub_with(port, flavour="ardupilot", firmware="legacy", gps_fix_after_s=600.0)
    try:
        assert gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
        assert gcs.command(mav.MAV_CMD_GET_HOME_POSITION) == FAILED
        assert gcs.get("HOME_POSITION") is None
    finally:
        vehicle.stop()
        gcs.close()


def test_modes_change_by_the_set_mode_message_which_is_acknowledged(legacy):
    vehicle, gcs = legacy
    gcs.link.mav.set_mode_send(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
    assert gcs.pump(3, lambda: gcs.get("COMMAND_ACK"))
    ack = gcs.get("COMMAND_ACK")
    assert (ack.command, ack.result) == (mav.MAVLINK_MSG_ID_SET_MODE, 0)
    assert (ack.target_system, ack.target_component) == (255, 190)
    assert vehicle.mode == "GUIDED"
    gcs.latest.pop((1, "COMMAND_ACK"))
    gcs.link.mav.set_mode_send(1, 0, 9)  # no custom-mode flag: ArduPilot refuses
    assert gcs.pump(3, lambda: gcs.get("COMMAND_ACK"))
    assert gcs.get("COMMAND_ACK").result == FAILED and vehicle.mode == "GUIDED"


def test_nothing_streams_until_asked_then_at_the_rate_asked_until_stopped(legacy):
    _vehicle, gcs = legacy
    before = received(gcs, 2.0)  # 10 s of vehicle time
    assert {m.get_type() for m in before} == {"HEARTBEAT"}
    assert 5 <= len(before) <= 15  # 1 Hz of vehicle time
    request_streams(gcs, mav.MAV_DATA_STREAM_POSITION, 2)
    during = received(gcs, 2.5)
    assert {m.get_type() for m in during} == {
        "HEARTBEAT", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED",
    }  # fmt: skip
    assert rate_hz(during) == pytest.approx(2.0, rel=0.2)
    gcs.link.mav.param_request_read_send(1, 1, b"SR0_POSITION", -1)
    assert gcs.pump(3, lambda: gcs.get("PARAM_VALUE"))
    assert gcs.get("PARAM_VALUE").param_value == 2.0  # the request set the parameter
    request_streams(gcs, mav.MAV_DATA_STREAM_POSITION, 2, start_stop=0)
    received(gcs, 0.3)  # what was on its way
    after = received(gcs, 1.5)
    assert "GLOBAL_POSITION_INT" not in {m.get_type() for m in after}


def test_all_groups_at_once_and_rate_zero_stops_one(legacy):
    vehicle, gcs = legacy
    request_streams(gcs, mav.MAV_DATA_STREAM_ALL, 4)
    kinds = {m.get_type() for m in received(gcs, 1.5)}
    assert kinds == {
        "HEARTBEAT", "SYS_STATUS", "MISSION_CURRENT", "GPS_RAW_INT", "GLOBAL_POSITION_INT",
        "LOCAL_POSITION_NED", "ATTITUDE", "SYSTEM_TIME", "BATTERY_STATUS",
    }  # fmt: skip
    assert vehicle.streams.rates_hz()[mav.MAV_DATA_STREAM_EXTRA2] == 4  # nothing in it here
    request_streams(gcs, mav.MAV_DATA_STREAM_EXTRA1, 0)  # rate 0 stops it too
    received(gcs, 0.3)
    assert "ATTITUDE" not in {m.get_type() for m in received(gcs, 1.0)}


def test_a_stream_rate_parameter_starts_its_group(legacy):
    _, gcs = legacy
    gcs.link.mav.param_set_send(1, 1, b"SR0_POSITION", 4.0, mav.MAV_PARAM_TYPE_REAL32)
    messages = received(gcs, 2.5)
    echo = [m for m in messages if m.get_type() == "PARAM_VALUE"]
    assert echo and echo[0].param_id == "SR0_POSITION" and echo[0].param_value == 4.0
    assert rate_hz(messages) == pytest.approx(4.0, rel=0.25)
    assert "SYS_STATUS" not in {m.get_type() for m in messages}  # another group


@pytest.mark.parametrize(
    ("flavour", "firmware", "version", "capabilities"),
    [
        ("px4", "current", 0x011000FF, None),
        ("ardupilot", "current", 0x040007FF, 64495),
        ("ardupilot", "legacy", 0x030507FF, 0x3BCF),
    ],
)
def test_autopilot_version_of_each_flavour_and_firmware(
    free_udp_port, ground_station, stub_with, flavour, firmware, version, capabilities
):
    port = free_udp_port()
    gcs = ground_station(port)
    vehicle = stub_with(port, flavour=flavour, firmware=firmware)
    try:
        assert gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
        assert gcs.command(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) == 0
        assert gcs.pump(3, lambda: gcs.get("AUTOPILOT_VERSION"))
        v = gcs.get("AUTOPILOT_VERSION")
        assert v.flight_sw_version == version
        fence = bool(v.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE)
        assert fence is (firmware == "current")
        assert v.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        if capabilities is not None:
            assert v.capabilities == capabilities
    finally:
        vehicle.stop()
        gcs.close()


def _waypoint(gcs, seq: int, north_m: float, mission_type: int = 0) -> None:
    lat, lon = gcs.deg_e7(north_m, 0.0)
    gcs.link.mav.mission_item_int_send(
        1, 1, seq, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_NAV_WAYPOINT, 0, 1,
        0, 0, 0, math.nan, lat, lon, 10.0, mission_type,
    )  # fmt: skip


def _upload(gcs, norths: list[float], mission_type: int, on_request=None) -> list:
    """Send a MISSION_COUNT of ``mission_type`` and answer its requests (calling
    ``on_request(request)`` before each answer); the requests, repeats included."""
    requests = []
    gcs.latest.pop((1, "MISSION_ACK"), None)
    gcs.link.mav.mission_count_send(1, 1, len(norths), mission_type)
    while gcs.get("MISSION_ACK") is None:
        gcs.latest.pop((1, "MISSION_REQUEST"), None)
        assert gcs.pump(3, lambda: gcs.get("MISSION_REQUEST") or gcs.get("MISSION_ACK"))
        req = gcs.get("MISSION_REQUEST")
        if req is not None:
            assert gcs.get("MISSION_REQUEST_INT") is None  # only the float request
            requests.append(req)
            if on_request is not None:
                on_request(req)
            _waypoint(gcs, req.seq, norths[req.seq], mission_type)
    return requests


def test_a_fence_typed_upload_replaces_the_ordinary_mission(legacy):
    vehicle, gcs = legacy
    first = _upload(gcs, [0.0, 10.0, 20.0, 30.0], 0)
    assert {(r.seq, r.mission_type) for r in first} == {(0, 0), (1, 0), (2, 0), (3, 0)}
    old_items = list(vehicle.missions.lists[0])
    assert len(old_items) == 4
    seen = []  # the mission when item 0 is asked for: truncated at once, as 3.5 does
    requests = _upload(
        gcs, [0.0, 5.0], mav.MAV_MISSION_TYPE_FENCE,
        on_request=lambda r: seen.append(list(vehicle.missions.lists[0])),
    )  # fmt: skip
    assert {(r.seq, r.mission_type) for r in requests} == {(0, 0), (1, 0)}
    assert seen[0] == old_items[:2]
    assert gcs.get("MISSION_ACK").mission_type == 0
    mission = vehicle.missions.lists[0]
    assert [it.x for it in mission] == [gcs.deg_e7(n, 0.0)[0] for n in (0.0, 5.0)]
    assert vehicle.missions.lists[mav.MAV_MISSION_TYPE_FENCE] == []  # no mission fence
    # A FENCE-typed download lists the ordinary mission, as float items for MISSION_REQUEST.
    gcs.latest.pop((1, "MISSION_COUNT"), None)
    gcs.link.mav.mission_request_list_send(1, 1, mav.MAV_MISSION_TYPE_FENCE)
    assert gcs.pump(3, lambda: gcs.get("MISSION_COUNT"))
    assert (gcs.get("MISSION_COUNT").count, gcs.get("MISSION_COUNT").mission_type) == (2, 0)
    gcs.link.mav.mission_request_send(1, 1, 1, mav.MAV_MISSION_TYPE_FENCE)
    assert gcs.pump(3, lambda: gcs.get("MISSION_ITEM"))
    item = gcs.get("MISSION_ITEM")
    assert item.seq == 1 and item.mission_type == 0
    assert item.x == pytest.approx(gcs.deg_e7(5.0, 0.0)[0] / 1e7, abs=5e-6)  # float32


def test_the_current_firmware_keeps_its_typed_lists_and_ignores_data_stream_requests(
    free_udp_port, ground_station
):
    port = free_udp_port()
    gcs = ground_station(port)
    cfg = StubConfig(flavour="ardupilot", speedup=SPEEDUP, connect=(f"udpout:127.0.0.1:{port}",))
    with StubVehicle(cfg) as vehicle:
        try:
            assert vehicle.streams is None and vehicle.legacy_fence is None
            kinds = {m.get_type() for m in received(gcs, 1.0)}
            assert {"GLOBAL_POSITION_INT", "HOME_POSITION", "EXTENDED_SYS_STATE"} <= kinds
            request_streams(gcs, mav.MAV_DATA_STREAM_POSITION, 1)
            assert rate_hz(received(gcs, 1.0)) == pytest.approx(10.0, rel=0.2)  # unchanged
            gcs.link.mav.mission_count_send(1, 1, 1, mav.MAV_MISSION_TYPE_FENCE)
            assert gcs.pump(3, lambda: gcs.get("MISSION_REQUEST_INT"))
            assert gcs.get("MISSION_REQUEST_INT").mission_type == mav.MAV_MISSION_TYPE_FENCE
        finally:
            gcs.close()
