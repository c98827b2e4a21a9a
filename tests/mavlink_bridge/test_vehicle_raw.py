"""The plain-MAVLink jobs both backends share: the fence fallbacks, modes by message."""

import asyncio

import pytest

from mavlink_bridge.capabilities import firmware_from
from mavlink_bridge.dialect import mav
from mavlink_bridge.errors import MissionUploadError
from mavlink_bridge.modes import custom_mode
from mavlink_bridge.pymavlink_backend import PymavlinkVehicle

SQUARE = [(47.3977, 8.5455), (47.3983, 8.5455), (47.3983, 8.5463), (47.3977, 8.5463)]
ARDUPILOT, PX4 = mav.MAV_AUTOPILOT_ARDUPILOTMEGA, mav.MAV_AUTOPILOT_PX4


def vehicle(received, autopilot=ARDUPILOT, *, mission_fence=None):
    v = PymavlinkVehicle("udpin://127.0.0.1:14540")
    hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, autopilot, 1, 0, 3, 3)
    v._on_link_message(received(hb))
    if mission_fence is not None:
        caps = mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE if mission_fence else 0
        msg = mav.MAVLink_autopilot_version_message(
            caps, 0x030507FF, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0, [0] * 18
        )
        v.protocols.firmware = firmware_from(msg, autopilot, mav.MAV_TYPE_QUADROTOR)
    return v


class Uploads:
    """Records which protocol was tried; each fails if told to."""

    def __init__(self, v, *, mission_fails=False, legacy_fails=False):
        self.tried = []

        async def mission(vertices):
            self.tried.append("mission")
            if mission_fails:
                raise MissionUploadError(v.url, "geofence", "no answer")

        async def legacy(vertices):
            self.tried.append("legacy")
            if legacy_fails:
                raise MissionUploadError(v.url, "legacy geofence", "no FENCE_POINT 0 read back")

        self.mission = mission
        v.legacy_fence.upload = legacy


def fence(v, uploads):
    return asyncio.run(v._fence_with_fallbacks(SQUARE, uploads.mission))


def test_the_mission_protocol_where_it_works(received):
    v = vehicle(received, mission_fence=True)
    uploads = Uploads(v)
    assert fence(v, uploads) == "mission" and uploads.tried == ["mission"]
    assert v.protocols.fence == "mission" and v.protocols.notes == []


def test_ardupilot_without_the_capability_goes_straight_to_the_legacy_protocol(received):
    v = vehicle(received, mission_fence=False)
    uploads = Uploads(v)
    assert fence(v, uploads) == "legacy" and uploads.tried == ["legacy"]
    assert v.protocols.notes == [
        "no MISSION_FENCE capability → fence uploaded as FENCE_POINTs and FENCE_TOTAL"
    ]


def test_an_unknown_ardupilot_whose_mission_fence_fails_falls_back(received):
    v = vehicle(received)
    uploads = Uploads(v, mission_fails=True)
    assert fence(v, uploads) == "legacy" and uploads.tried == ["mission", "legacy"]
    assert v.protocols.notes[0].startswith("mission-protocol fence failed (no answer)")


def test_no_protocol_that_works_is_no_fence_and_says_why_never_silently(received):
    v = vehicle(received)
    uploads = Uploads(v, mission_fails=True, legacy_fails=True)
    assert fence(v, uploads) == "none"
    (note,) = v.protocols.notes
    assert note.startswith("NO GEOFENCE: mission-protocol fence failed (no answer); legacy")
    assert v.protocols.as_dict()["fence"] == "none"


def test_px4_has_no_legacy_protocol(received):
    v = vehicle(received, PX4, mission_fence=False)
    uploads = Uploads(v, mission_fails=True)
    assert fence(v, uploads) == "none" and uploads.tried == ["mission"]


def test_once_do_set_mode_is_known_unsupported_modes_go_by_message(received):
    v = vehicle(received)
    asked, sent = [], []

    async def result(command, params, effect=None):
        asked.append(command)
        return mav.MAV_RESULT_UNSUPPORTED

    v.commands.result = result

    class Mav:
        def set_mode_send(self, system, base, custom):
            sent.append(custom)
            hb = mav.MAVLink_heartbeat_message(
                mav.MAV_TYPE_QUADROTOR, ARDUPILOT, base, custom, 3, 3
            )
            asyncio.get_running_loop().call_soon(v._on_link_message, received(hb))

    v.link._conn = type("Conn", (), {"mav": Mav()})()

    async def both() -> None:  # one loop: the vehicle's update signal belongs to it
        await v.set_mode("GUIDED", timeout_s=1.0)
        await v.set_mode("LOITER", timeout_s=1.0)

    asyncio.run(both())
    assert asked == [mav.MAV_CMD_DO_SET_MODE]  # asked once, then known
    assert sent == [custom_mode("ardupilot", "GUIDED"), custom_mode("ardupilot", "LOITER")]
    assert v.protocols.set_mode_command is False
    assert v.mode == "LOITER"
    assert any("SET_MODE message" in n for n in v.protocols.notes)


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_the_streams_asked_for_each_family(received, flavour):
    v = vehicle(received, ARDUPILOT if flavour == "ardupilot" else PX4)
    rates = v._stream_rates()
    assert next(iter(rates)) == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT  # decides the protocol
    assert (mav.MAVLINK_MSG_ID_EKF_STATUS_REPORT in rates) == (flavour == "ardupilot")


@pytest.mark.parametrize(
    ("autopilot", "mode", "expected"),
    [
        (PX4, "OFFBOARD", "HOLD"),  # after an RTL landing PX4 shows OFFBOARD: refuses to arm
        (PX4, "RTL", "HOLD"),
        (PX4, "HOLD", None),
        (ARDUPILOT, "RTL", "GUIDED"),  # MAVSDK would pick BRAKE, where ArduCopter refuses
        (ARDUPILOT, "GUIDED", None),
    ],
)
def test_before_arming_the_vehicle_is_put_in_a_mode_it_arms_in(received, autopilot, mode, expected):
    v = vehicle(received, autopilot)
    flavour = "px4" if autopilot == PX4 else "ardupilot"
    hb = mav.MAVLink_heartbeat_message(
        mav.MAV_TYPE_QUADROTOR, autopilot, 1, custom_mode(flavour, mode), 3, 3
    )
    v._on_link_message(received(hb))
    asked = []

    async def set_mode(name, **_):
        asked.append(name)

    v.set_mode = set_mode
    asyncio.run(v._prepare_arm())
    assert asked == ([] if expected is None else [expected])
