"""The flavour tables: modes encoded with the shared table, parameters in their units."""

import dataclasses
import math

import pytest

from lattice_sim.stub_vehicle.flavours import (
    ARDUCOPTER,
    FLAVOURS,
    PX4,
    Behaviour,
    Setting,
    flavour_named,
)
from mavlink_bridge import modes
from mavlink_bridge.dialect import mav

SETTINGS = {
    Setting.TAKEOFF_ALT_M: 2.5,
    Setting.RTL_ALT_M: 30.0,
    Setting.HORIZONTAL_SPEED_M_S: 5.0,
}


def test_there_is_one_flavour_per_family_of_the_shared_table():
    assert FLAVOURS == modes.FLAVOURS
    assert [flavour_named(name).name for name in FLAVOURS] == list(FLAVOURS)
    with pytest.raises(ValueError, match="not one of px4, ardupilot"):
        flavour_named("inav")


def test_the_implemented_modes_are_todays():
    assert list(PX4.modes) == [
        "MANUAL", "ALTCTL", "POSCTL", "OFFBOARD", "STABILIZED", "READY", "TAKEOFF", "HOLD",
        "MISSION", "RTL", "LAND",
    ]  # fmt: skip
    assert list(ARDUCOPTER.modes) == [
        "STABILIZE", "ALT_HOLD", "AUTO", "GUIDED", "LOITER", "RTL", "LAND", "BRAKE",
    ]  # fmt: skip


@pytest.mark.parametrize("flavour", [PX4, ARDUCOPTER], ids=lambda f: f.name)
def test_every_mode_is_encoded_with_the_table_the_bridge_reads(flavour):
    for mode in flavour.modes:
        custom = flavour.custom_mode(mode)
        assert custom == modes.custom_mode(flavour.name, mode)
        assert modes.mode_name(flavour.name, custom) == mode


def test_the_mode_numbers_on_the_wire():
    assert PX4.custom_mode("OFFBOARD") == 6 << 16
    assert PX4.custom_mode("HOLD") == 4 << 16 | 3 << 24
    assert {m: ARDUCOPTER.custom_mode(m) for m in ("STABILIZE", "GUIDED", "LOITER", "BRAKE")} == {
        "STABILIZE": 0, "GUIDED": 4, "LOITER": 5, "BRAKE": 17,
    }  # fmt: skip
    assert (PX4.autopilot, ARDUCOPTER.autopilot) == (
        mav.MAV_AUTOPILOT_PX4,
        mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
    )


def test_the_modes_each_behaviour_switches_to():
    assert dict(PX4.mode_for) == {
        Behaviour.HOLD: "HOLD", Behaviour.GUIDED: "OFFBOARD", Behaviour.TAKEOFF: "TAKEOFF",
        Behaviour.LAND: "LAND", Behaviour.RTL: "RTL", Behaviour.MISSION: "MISSION",
    }  # fmt: skip
    assert dict(ARDUCOPTER.mode_for) == {
        Behaviour.HOLD: "LOITER", Behaviour.GUIDED: "GUIDED", Behaviour.TAKEOFF: "GUIDED",
        Behaviour.LAND: "LAND", Behaviour.RTL: "RTL", Behaviour.MISSION: "AUTO",
    }  # fmt: skip
    assert ARDUCOPTER.canonical("BRAKE") == "LOITER" and ARDUCOPTER.canonical("LAND") == "LAND"
    assert ARDUCOPTER.modes["BRAKE"] is Behaviour.HOLD


def test_px4_parameters_are_si_and_ardupilots_centimetres():
    assert PX4.initial_params(SETTINGS) == {
        "MIS_TAKEOFF_ALT": 2.5, "RTL_RETURN_ALT": 30.0, "MPC_XY_VEL_MAX": 5.0,
        "MPC_Z_VEL_MAX_UP": 2.5, "COM_DISARM_LAND": 2.0,
    }  # fmt: skip
    assert ARDUCOPTER.initial_params(SETTINGS) == {
        "RTL_ALT": 3000.0, "WPNAV_SPEED": 500.0, "PILOT_TKOFF_ALT": 250.0, "DISARM_DELAY": 10.0,
    }  # fmt: skip
    ap = ARDUCOPTER.initial_params(SETTINGS)
    assert ARDUCOPTER.setting(ap, Setting.RTL_ALT_M) == 30.0
    assert ARDUCOPTER.setting(ap, Setting.TAKEOFF_ALT_M) == 2.5
    assert ARDUCOPTER.setting(ap, Setting.LAND_DISARM_S) == 1.0  # no parameter for it
    assert PX4.setting(PX4.initial_params(SETTINGS), Setting.LAND_DISARM_S) == 2.0
    assert PX4.param("MPC_XY_VEL_MAX").sets is Setting.HORIZONTAL_SPEED_M_S
    with pytest.raises(KeyError):
        PX4.param("RTL_ALT")


def test_take_off_altitudes_px4_amsl_ardupilot_above_home():
    assert PX4.takeoff_alt_rel_m(498.0, 2.5, 488.0) == 10.0
    assert PX4.takeoff_alt_rel_m(math.nan, 2.5, 488.0) == 2.5
    assert ARDUCOPTER.takeoff_alt_rel_m(10.0, 2.5, 488.0) == 10.0
    assert ARDUCOPTER.takeoff_alt_rel_m(0.0, 2.5, 488.0) == 2.5
    assert ARDUCOPTER.takeoff_alt_rel_m(math.nan, 2.5, 488.0) == 2.5


def test_the_habits_of_each_family():
    assert (PX4.after_takeoff, ARDUCOPTER.after_takeoff) == (Behaviour.HOLD, Behaviour.GUIDED)
    assert (PX4.reposition, ARDUCOPTER.reposition) == (Behaviour.HOLD, Behaviour.GUIDED)
    assert (PX4.takeoff_only_in, ARDUCOPTER.takeoff_only_in) == (None, Behaviour.GUIDED)
    assert (PX4.setpoint_timeout_s, ARDUCOPTER.setpoint_timeout_s) == (0.5, None)
    assert (PX4.skips_home_item, ARDUCOPTER.skips_home_item) == (False, True)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"modes": {**PX4.modes, "FLY": Behaviour.HOLD}}, "PX4 has no mode 'FLY'"),
        ({"initial_mode": "ACRO"}, "not implemented"),
        ({"mode_for": {Behaviour.HOLD: "HOLD"}}, "every behaviour"),
        ({"variants": {"POSCTL": "OFFBOARD"}}, "behave like"),
        ({"fixed_settings": {Setting.TAKEOFF_ALT_M: 1.0}}, "defined twice"),
    ],
)
def test_an_inconsistent_flavour_is_refused(change, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(PX4, **change)
