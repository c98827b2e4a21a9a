"""The one mode table: asking for a mode gives back that mode's name."""

import pytest
from pymavlink import mavutil

from mavlink_bridge.modes import (
    ARDUCOPTER_MODES,
    PX4_MODES,
    custom_mode,
    flavour_of,
    lookup_mode,
    mode_name,
    mode_request,
    requested_mode,
)

PX4, ARDUPILOT = 12, 3  # MAV_AUTOPILOT


@pytest.mark.parametrize("name", sorted(PX4_MODES))
def test_px4_requests_round_trip_through_the_heartbeat_encoding(name):
    (base, main, sub), custom = mode_request("px4", name, armed=True)
    assert base == 1 | 128  # custom mode enabled, armed
    assert custom == main << 16 | sub << 24 == custom_mode("px4", name)
    assert mode_name(flavour_of(PX4), custom) == name
    assert requested_mode("px4", main, sub) == name


@pytest.mark.parametrize("name", sorted(ARDUCOPTER_MODES))
def test_ardupilot_requests_are_the_plain_mode_number(name):
    (base, number, _), custom = mode_request("ardupilot", name, armed=False)
    assert base == 1 and number == custom == custom_mode("ardupilot", name)
    assert mode_name(flavour_of(ARDUPILOT), custom) == name
    assert requested_mode("ardupilot", number) == name


def test_the_tables_are_pymavlinks_numbers():
    assert {ARDUCOPTER_MODES[n]: n for n in ARDUCOPTER_MODES} == mavutil.mode_mapping_acm
    for name in ("MANUAL", "POSCTL", "OFFBOARD", "MISSION", "RTL", "LAND", "TAKEOFF"):
        _, main, sub = mavutil.px4_map[name]
        assert PX4_MODES[name] == (main, sub)
    _, main, sub = mavutil.px4_map["LOITER"]  # PX4 and its ground stations call it Hold
    assert PX4_MODES["HOLD"] == (main, sub)


def test_unknown_modes_and_families():
    with pytest.raises(ValueError, match="ArduCopter has no mode 'OFFBOARD'"):
        mode_request("ardupilot", "OFFBOARD", armed=False)
    with pytest.raises(ValueError, match="PX4 has no mode 'GUIDED'"):
        mode_request("px4", "GUIDED", armed=False)
    assert flavour_of(ARDUPILOT) == "ardupilot" and flavour_of(PX4) == "px4"
    assert flavour_of(0) == "px4"  # generic autopilots get PX4 encoding, as MAVSDK does
    assert mode_name("px4", 99 << 16) == f"UNKNOWN({99 << 16})"
    assert lookup_mode("ardupilot", 250) is None
    assert requested_mode("px4", float("nan")) is None
    # A PX4 sub mode it does not know falls back to the main mode.
    assert lookup_mode("px4", 6 << 16 | 9 << 24) == "OFFBOARD"
