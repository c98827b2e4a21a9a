"""The pymavlink backend without a link: mode changes confirmed by the heartbeat, and
telemetry read from its messages."""

import asyncio
import math

import pytest

from mavlink_bridge.dialect import mav
from mavlink_bridge.errors import CommandRejected
from mavlink_bridge.modes import custom_mode
from mavlink_bridge.pymavlink_backend import PymavlinkVehicle

ARDUPILOT = mav.MAV_AUTOPILOT_ARDUPILOTMEGA


def ardupilot_in(mode, received, *, result=mav.MAV_RESULT_ACCEPTED, switches=False):
    """An unopened vehicle whose ArduCopter heartbeat shows ``mode``; DO_SET_MODE gets
    ``result``, and the heartbeat then shows the new mode only if ``switches``."""
    v = PymavlinkVehicle("udpin://127.0.0.1:14540")

    def heartbeat(name):
        hb = mav.MAVLink_heartbeat_message(
            mav.MAV_TYPE_QUADROTOR, ARDUPILOT, 1, custom_mode("ardupilot", name), 3, 3
        )
        v._on_link_message(received(hb))

    heartbeat(mode)
    asked = []

    async def command_result(command, params, effect=None):
        asked.append((command, params))
        if switches:
            number = int(params[1])
            name = next(n for n in ("GUIDED", "LOITER", "SMART_RTL") if
                        custom_mode("ardupilot", n) == number)  # fmt: skip
            asyncio.get_running_loop().call_later(0.05, heartbeat, name)
        return result

    v.commands.result = command_result
    return v, asked


def test_a_mode_that_never_shows_is_rejected_by_its_whole_name(received):
    v, asked = ardupilot_in("STABILIZE", received)
    with pytest.raises(CommandRejected) as info:
        asyncio.run(v.set_mode("GUIDED", timeout_s=0.2))
    assert info.value.command == "mode GUIDED"  # not "mode G/U/I/D/E/D"
    assert info.value.result == "heartbeat still shows STABILIZE after 0.2 s"
    assert asked == [(mav.MAV_CMD_DO_SET_MODE, (1, custom_mode("ardupilot", "GUIDED"), 0,
                                                0, 0, 0, 0))]  # fmt: skip


def test_a_mode_whose_name_is_part_of_the_one_asked_for_is_not_it(received):
    v, _ = ardupilot_in("RTL", received)
    with pytest.raises(CommandRejected) as info:
        asyncio.run(v.set_mode("SMART_RTL", timeout_s=0.2))
    assert info.value.command == "mode SMART_RTL"
    assert v.mode == "RTL"


def test_set_mode_returns_once_the_heartbeat_shows_the_mode(received):
    v, asked = ardupilot_in("RTL", received, switches=True)
    asyncio.run(v.set_mode("SMART_RTL", timeout_s=2.0))
    assert v.mode == "SMART_RTL" and len(asked) == 1
    asyncio.run(v.set_mode("SMART_RTL"))
    assert len(asked) == 1  # already there: nothing sent


def test_a_refused_mode_change_names_the_command_and_the_result(received):
    v, _ = ardupilot_in("STABILIZE", received, result=mav.MAV_RESULT_DENIED)
    with pytest.raises(CommandRejected) as info:
        asyncio.run(v.set_mode("GUIDED"))
    assert (info.value.command, info.value.result) == ("DO_SET_MODE GUIDED", "MAV_RESULT_DENIED")


def test_the_sample_is_the_local_position_with_the_global_one_beside(received):
    v, _ = ardupilot_in("GUIDED", received)
    assert v._sample() is None
    glob = mav.MAVLink_global_position_int_message(0, 473977420, 85455940, 498000, 10000,
                                                   300, -400, 0, 65535)  # fmt: skip
    v._on_link_message(received(glob))
    only_global = v._sample()
    assert only_global.local_ned_m is None and only_global.speed_m_s == pytest.approx(5.0)
    assert (only_global.lat_deg, only_global.lon_deg, only_global.alt_amsl_m) == (
        47.397742, 8.545594, 498.0,
    )  # fmt: skip
    assert math.isnan(only_global.yaw_deg)  # 65535: heading unknown
    local = mav.MAVLink_local_position_ned_message(0, 1.5, -2.25, -10.0, 0.0, 3.0, 4.0)
    v._on_link_message(received(local))
    v._on_link_message(received(mav.MAVLink_global_position_int_message(
        0, 473977420, 85455940, 498000, 10000, 0, 0, 0, 27000)))  # fmt: skip
    s = v._sample()
    assert s.local_ned_m == (1.5, -2.25, -10.0) and s.speed_m_s == pytest.approx(5.0)
    assert s.yaw_deg == 270.0
