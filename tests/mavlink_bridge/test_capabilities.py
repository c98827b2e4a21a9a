"""What the firmware answers, and the protocol picked: against scripted answers."""

import asyncio

import pytest

from mavlink_bridge.capabilities import DATA_STREAM_OF, Negotiation, Protocols, firmware_from
from mavlink_bridge.dialect import mav

ACCEPTED, UNSUPPORTED = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_UNSUPPORTED
REQUEST_MESSAGE = mav.MAV_CMD_REQUEST_MESSAGE
SET_INTERVAL = mav.MAV_CMD_SET_MESSAGE_INTERVAL
CAPABILITIES = mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
ARDUPILOT, QUAD = mav.MAV_AUTOPILOT_ARDUPILOTMEGA, mav.MAV_TYPE_QUADROTOR


def version(sw=0x040007FF, caps=64495, git=b"83158ed"):
    custom = list(git.ljust(8, b"\0"))
    return mav.MAVLink_autopilot_version_message(
        caps, sw, 0, 0, 0, custom, [0] * 8, [0] * 8, 0, 0, 0, [0] * 18
    )


class Link:
    """The link's encoder: records what was sent without an ACK."""

    def __init__(self):
        self.mav, self.streams = self, []

    def request_data_stream_send(self, system, component, stream, rate_hz, start):
        self.streams.append((system, component, stream, rate_hz, start))


class Commands:
    """Answers each command with ``results[command]`` (None: no ACK); a version
    request makes ``on_version`` fire, as the vehicle would answer."""

    def __init__(self, results, on_version=None):
        self.results, self.asked, self.sent, self.on_version = results, [], [], on_version

    async def result(self, command, params):
        self.asked.append((command, params[:2]))
        answer = self.results.get(command, ACCEPTED)
        if command in (REQUEST_MESSAGE, CAPABILITIES) and self.on_version and answer == ACCEPTED:
            asyncio.get_running_loop().call_soon(self.on_version)
        if answer is None:
            from mavlink_bridge.errors import CommandRejected

            raise CommandRejected("X", "no COMMAND_ACK")
        return answer

    def send(self, command, *params):
        self.sent.append((command, params[0]))


def negotiation(results, *, answers_version=True):
    link, protocols = Link(), Protocols()
    neg = Negotiation(
        link, None, protocols, system_id=lambda: 7, heartbeat_types=lambda: (ARDUPILOT, QUAD)
    )
    commands = Commands(results, (lambda: neg.on_message(version())) if answers_version else None)
    neg._commands = commands
    return neg, commands, link, protocols


def test_the_version_names_the_firmware_and_its_capabilities():
    fw = firmware_from(version(), ARDUPILOT, QUAD)
    assert fw.name == "ArduCopter 4.0.7 (83158ed)" and fw.version == (4, 0, 7)
    assert fw.has(mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE)
    px4 = firmware_from(version(0x011000C0, git=b""), mav.MAV_AUTOPILOT_PX4, QUAD)
    assert px4.name == "PX4 1.16.0 rc" and px4.release == "rc"
    old = firmware_from(version(0x030507FF, caps=0x3BEF), ARDUPILOT, QUAD)
    assert old.name.startswith("ArduCopter 3.5.7")
    assert not old.has(mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE)


def test_identify_by_request_message_where_it_is_supported():
    neg, commands, _, p = negotiation({})
    fw = asyncio.run(neg.identify())
    assert fw is not None and fw.version == (4, 0, 7)
    assert commands.asked == [(REQUEST_MESSAGE, (mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0.0))]
    assert p.request_message is True and p.notes == []


@pytest.mark.parametrize("refusal", [UNSUPPORTED, None])
def test_identify_falls_back_to_request_autopilot_capabilities(refusal):
    neg, commands, _, p = negotiation({REQUEST_MESSAGE: refusal})
    fw = asyncio.run(neg.identify())
    assert fw is not None
    assert [c for c, _ in commands.asked] == [REQUEST_MESSAGE, CAPABILITIES]
    assert p.request_message is False
    assert p.notes == [
        f"REQUEST_MESSAGE {'UNSUPPORTED' if refusal else 'unanswered'} → AUTOPILOT_VERSION "
        "asked with REQUEST_AUTOPILOT_CAPABILITIES, home with GET_HOME_POSITION"
    ]


def test_a_version_that_does_not_come_is_none_and_taken_when_it_does():
    neg, _, _, p = negotiation({}, answers_version=False)
    assert asyncio.run(neg.identify()) is None
    neg.on_message(version())
    assert p.firmware is not None and p.firmware.version == (4, 0, 7)


RATES = {
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0,
    mav.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: 2.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 0.5,
}


def test_streams_by_message_interval_when_accepted():
    neg, commands, link, p = negotiation({})
    asyncio.run(neg.request_streams(RATES))
    assert commands.asked == [(SET_INTERVAL, (m, 1e6 / hz)) for m, hz in RATES.items()]
    assert p.message_interval is True and link.streams == [] and p.notes == []


def test_refused_message_intervals_fall_back_to_data_streams_by_group():
    neg, commands, link, p = negotiation({SET_INTERVAL: UNSUPPORTED})
    asyncio.run(neg.request_streams(RATES))
    assert len(commands.asked) == 1  # the first refusal decides
    assert p.message_interval is False
    assert p.notes == ["SET_MESSAGE_INTERVAL UNSUPPORTED → streams asked with REQUEST_DATA_STREAM"]
    groups = {(s, r) for _, _, s, r, start in link.streams if start == 1}
    assert groups == {
        (mav.MAV_DATA_STREAM_POSITION, 10),
        (mav.MAV_DATA_STREAM_EXTRA1, 10),
        (mav.MAV_DATA_STREAM_EXTENDED_STATUS, 2),  # the faster of GPS (2 Hz) and SYS_STATUS
    }
    assert len(link.streams) == 3 * len(groups)  # three times: no ACK comes
    assert {(sys, comp) for sys, comp, *_ in link.streams} == {(7, 1)}
    # A second request goes straight to the groups.
    asyncio.run(neg.request_streams(RATES))
    assert len(commands.asked) == 1


def test_one_message_refused_after_others_were_accepted_is_only_noted():
    results = {SET_INTERVAL: ACCEPTED}
    neg, commands, link, p = negotiation(results)

    async def result(command, params):
        return UNSUPPORTED if params[0] == mav.MAVLINK_MSG_ID_SYS_STATUS else ACCEPTED

    commands.result = result
    asyncio.run(neg.request_streams(RATES))
    assert p.message_interval is True and link.streams == []
    assert p.notes == ["SET_MESSAGE_INTERVAL for SYS_STATUS UNSUPPORTED"]
    quiet, _, _, q = negotiation(results)
    quiet._commands.result = result
    asyncio.run(quiet.request_streams(RATES, frozenset({mav.MAVLINK_MSG_ID_SYS_STATUS})))
    assert q.message_interval is True and q.notes == []  # an optional one: no note


def test_messages_map_to_the_groups_ardupilot_sends_them_in():
    assert DATA_STREAM_OF[mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT] == mav.MAV_DATA_STREAM_POSITION
    assert DATA_STREAM_OF[mav.MAVLINK_MSG_ID_EKF_STATUS_REPORT] == mav.MAV_DATA_STREAM_EXTRA3


@pytest.mark.parametrize(
    ("request_message", "expected"),
    [
        (None, [REQUEST_MESSAGE, REQUEST_MESSAGE, mav.MAV_CMD_GET_HOME_POSITION]),
        (True, [REQUEST_MESSAGE, REQUEST_MESSAGE]),
        (False, [mav.MAV_CMD_GET_HOME_POSITION]),
    ],
)
def test_home_is_asked_the_way_the_firmware_understands(request_message, expected):
    neg, commands, _, p = negotiation({})
    p.request_message = request_message
    neg.request_home()
    assert [c for c, _ in commands.sent] == expected


def test_the_fence_protocol_follows_the_capability_bit_on_ardupilot_only():
    p = Protocols()
    assert p.fence_protocol("ardupilot") is None  # unknown: try the mission protocol
    p.firmware = firmware_from(version(caps=0x3BEF), ARDUPILOT, QUAD)
    assert p.fence_protocol("ardupilot") == "legacy"
    assert p.fence_protocol("px4") is None  # PX4 has nothing else: try anyway
    p.firmware = firmware_from(version(), ARDUPILOT, QUAD)
    assert p.fence_protocol("ardupilot") == "mission"
    p.fence = "none"
    assert p.fence_protocol("ardupilot") == "none"  # learnt beats the bit


def test_protocols_as_dict_for_the_run_folder():
    p = Protocols(message_interval=False, set_mode_command=True, fence="legacy")
    p.note("x")
    p.note("x")  # once
    d = p.as_dict()
    assert d == {
        "firmware": None,
        "capabilities": None,
        "streams": "REQUEST_DATA_STREAM",
        "set_mode": "DO_SET_MODE",
        "fence": "legacy",
        "notes": ["x"],
    }
