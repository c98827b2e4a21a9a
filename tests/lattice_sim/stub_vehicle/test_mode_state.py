"""Mode names, behaviours, and when a switch is a change of mode."""

from lattice_sim.stub_vehicle.flavours import ARDUCOPTER, PX4, Behaviour
from lattice_sim.stub_vehicle.mode_state import ModeState


def test_a_switch_by_behaviour_takes_the_flavours_mode():
    px4, ap = ModeState(PX4), ModeState(ARDUCOPTER)
    assert px4.switch(Behaviour.GUIDED) and px4.mode == "OFFBOARD"
    assert ap.switch(Behaviour.MISSION) and ap.mode == "AUTO"
    assert ap.switch(Behaviour.HOLD) and ap.mode == "LOITER"


def test_another_mode_with_the_same_behaviour_is_a_change():
    px4 = ModeState(PX4)
    assert px4.switch(Behaviour.HOLD, "POSCTL")
    assert px4.switch(Behaviour.HOLD) and px4.mode == "HOLD"
    assert not px4.switch(Behaviour.HOLD)


def test_brake_is_loiter_shown_under_its_own_name():
    ap = ModeState(ARDUCOPTER)
    assert ap.switch(Behaviour.HOLD, "BRAKE") and ap.mode == "BRAKE"
    assert not ap.switch(Behaviour.HOLD, "LOITER") and ap.mode == "LOITER"
    assert not ap.switch(Behaviour.HOLD, "BRAKE")
    assert not ap.switch(Behaviour.HOLD) and ap.mode == "BRAKE"  # the autopilot's hold
    assert ap.switch(Behaviour.HOLD, "ALT_HOLD")
    assert ap.switch(Behaviour.HOLD) and ap.mode == "LOITER"


def test_ardupilots_take_off_is_a_behaviour_of_guided():
    ap = ModeState(ARDUCOPTER)
    ap.switch(Behaviour.GUIDED, "GUIDED")
    assert ap.switch(Behaviour.TAKEOFF)  # announced although the name stays
    assert (ap.mode, ap.behaviour) == ("GUIDED", Behaviour.TAKEOFF)
    assert ap.setpoint_ends_takeoff() and ap.behaviour is Behaviour.GUIDED
    assert not ap.setpoint_ends_takeoff()


def test_px4s_take_off_mode_ignores_setpoints():
    px4 = ModeState(PX4)
    px4.switch(Behaviour.TAKEOFF)
    assert px4.mode == "TAKEOFF"
    assert not px4.setpoint_ends_takeoff() and px4.behaviour is Behaviour.TAKEOFF
