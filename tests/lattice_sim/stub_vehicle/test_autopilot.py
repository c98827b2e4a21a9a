"""The autopilot state machine, driven directly: no sockets, vehicle time only."""

import math

import numpy as np
import pytest

from lattice_sim.stub_vehicle.flavours import Behaviour
from lattice_sim.stub_vehicle.frames import PX4_SITL_HOME, LocalFrame
from lattice_sim.stub_vehicle.setpoints import Setpoint
from mavlink_bridge.dialect import mav

ACCEPTED, DENIED = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_DENIED
HOME_ALT = PX4_SITL_HOME.alt_amsl_m
POSITION_ONLY = 0b0000_1101_1111_1000
FRAME = LocalFrame(PX4_SITL_HOME)


def position(n: float, e: float, d: float, mask: int = POSITION_ONLY) -> Setpoint:
    return Setpoint(mask, 0.0, (0.0, 0.0, 0.0), lambda: np.array([n, e, d]))


# ---- modes ---------------------------------------------------------------------------


@pytest.mark.parametrize(("flavour", "mode"), [("px4", "HOLD"), ("ardupilot", "STABILIZE")])
def test_it_starts_disarmed_in_the_flavours_initial_mode(make_autopilot, flavour, mode):
    ap, sent, _ = make_autopilot(flavour)
    assert (ap.mode, ap.behaviour, ap.armed, ap.time_s) == (mode, Behaviour.HOLD, False, 0.0)
    assert sent == []


@pytest.mark.parametrize(
    ("flavour", "mode", "behaviour"),
    [
        ("px4", "POSCTL", Behaviour.HOLD),
        ("px4", "ALTCTL", Behaviour.HOLD),
        ("px4", "LAND", Behaviour.LAND),
        ("ardupilot", "LOITER", Behaviour.HOLD),
        ("ardupilot", "ALT_HOLD", Behaviour.HOLD),
        ("ardupilot", "GUIDED", Behaviour.GUIDED),
        ("ardupilot", "LAND", Behaviour.LAND),
    ],
)
def test_a_requested_mode_keeps_the_flavours_name_and_is_announced(
    make_autopilot, flavour, mode, behaviour
):
    ap, sent, _ = make_autopilot(flavour)
    assert ap.request_mode(mode) == ACCEPTED
    assert (ap.mode, ap.behaviour) == (mode, behaviour)
    assert sent.texts() == [f"Mode {mode}"]
    assert ap.request_mode(mode) == ACCEPTED
    assert sent.texts() == [f"Mode {mode}"]  # no change, nothing to say


@pytest.mark.parametrize(
    ("flavour", "name"),
    [("px4", "ACRO"), ("px4", None), ("ardupilot", "POSHOLD"), ("ardupilot", "OFFBOARD")],
)
def test_modes_it_does_not_implement_are_unsupported(make_autopilot, flavour, name):
    ap, sent, _ = make_autopilot(flavour)
    before = ap.mode
    assert ap.request_mode(name) == mav.MAV_RESULT_UNSUPPORTED
    assert ap.mode == before and sent.texts() == ["Mode unknown"]
    assert sent[0].severity == mav.MAV_SEVERITY_WARNING


@pytest.mark.parametrize(("flavour", "mode"), [("px4", "MISSION"), ("ardupilot", "AUTO")])
def test_the_mission_mode_is_refused_without_a_mission(make_autopilot, flavour, mode, item):
    ap, sent, lists = make_autopilot(flavour)
    assert ap.request_mode(mode) == DENIED
    assert sent.texts() == ["Mission refused: no mission"]
    lists[0] = [item(0, 5, 0, 5)]
    assert ap.request_mode(mode) == ACCEPTED and ap.behaviour is Behaviour.MISSION


def test_brake_holds_like_loiter_and_stays_brake_through_a_failsafe_hold(airborne, fly):
    ap, sent, _ = airborne("ardupilot")
    ap.gcs_heartbeat()
    assert ap.request_mode("BRAKE") == ACCEPTED
    assert (ap.mode, ap.behaviour, sent.texts()) == ("BRAKE", Behaviour.HOLD, ["Mode BRAKE"])
    assert ap.request_mode("LOITER") == ACCEPTED and ap.mode == "LOITER"
    assert ap.request_mode("BRAKE") == ACCEPTED and ap.mode == "BRAKE"
    assert sent.texts() == ["Mode BRAKE"]  # the same mode under two names
    assert fly(ap, 20, until=lambda: ap.failsafes.active is not None)
    assert ap.mode == "BRAKE"
    assert sent.texts()[-1] == "Failsafe: ground station lost, holding"


# ---- arming --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("flavour", "refusal"),
    [("px4", "Arming denied: GPS fix too low"), ("ardupilot", "PreArm: Need 3D Fix")],
)
def test_arming_waits_for_a_gps_fix_with_the_flavours_words(make_autopilot, fly, flavour, refusal):
    ap, sent, _ = make_autopilot(flavour, gps_fix_after_s=3.0)
    assert ap.arm() == DENIED and not ap.armed
    assert sent.texts() == [refusal] and sent[0].severity == mav.MAV_SEVERITY_CRITICAL
    fly(ap, 3.1)
    assert ap.gps_fixed and ap.arm() == ACCEPTED and ap.armed
    assert ap.arm() == ACCEPTED  # arming twice is fine, and said once
    assert sent.texts() == [refusal, "Armed"]


def test_a_failing_pre_arm_check_refuses_every_attempt(make_autopilot):
    ap, sent, _ = make_autopilot(arm_refusal="PreArm: Compass not calibrated")
    assert [ap.arm(), ap.arm()] == [DENIED, DENIED]
    assert sent.texts() == ["PreArm: Compass not calibrated"] * 2 and not ap.armed


def test_disarming_in_the_air_is_refused_unless_forced(airborne):
    ap, sent, _ = airborne()
    assert ap.disarm() == DENIED and ap.armed
    assert sent.texts() == ["Disarm refused: in the air"]
    assert ap.disarm(force=True) == ACCEPTED and not ap.armed
    assert sent.texts()[-1] == "Disarmed"


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_an_armed_vehicle_that_never_takes_off_disarms_after_10_s(make_autopilot, fly, flavour):
    ap, sent, _ = make_autopilot(flavour)
    fly(ap, 1.0)
    ap.arm()
    fly(ap, 9.9)
    assert ap.armed
    assert fly(ap, 0.5, until=lambda: not ap.armed)
    assert sent.texts()[-1] == "Disarmed: landed"
    assert ap.time_s - 1.0 == pytest.approx(10.05, abs=0.06)


# ---- take-off ------------------------------------------------------------------------


def test_px4_takes_off_to_an_amsl_altitude_then_holds(make_autopilot, fly):
    ap, sent, _ = make_autopilot()
    assert ap.takeoff(HOME_ALT + 10) == DENIED
    assert sent.texts() == ["Takeoff denied: disarmed"]
    ap.arm()
    assert ap.takeoff(HOME_ALT + 10) == ACCEPTED
    assert (ap.mode, ap.behaviour) == ("TAKEOFF", Behaviour.TAKEOFF)
    assert fly(ap, 30, until=lambda: ap.mode == "HOLD")
    assert ap.kin.altitude_m == pytest.approx(10.0, abs=0.2)
    assert sent.texts()[-2:] == ["Mode TAKEOFF", "Mode HOLD: takeoff complete"]


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
@pytest.mark.parametrize("dt_s", [0.005, 0.05, 0.4])
def test_after_a_take_off_it_settles_at_the_take_off_altitude_whatever_the_tick(
    make_autopilot, fly, flavour, dt_s
):
    # The tick's length depends on the machine's load; where the vehicle ends must not.
    ap, _, _ = make_autopilot(flavour=flavour)
    ap.arm()
    if flavour == "ardupilot":
        ap.request_mode("GUIDED")
    ap.takeoff(HOME_ALT + 10 if flavour == "px4" else 10.0)
    assert fly(ap, 30, dt_s, until=lambda: ap.behaviour != Behaviour.TAKEOFF)
    fly(ap, 20, dt_s)
    assert ap.kin.altitude_m == pytest.approx(10.0, abs=1e-6)


def test_px4_take_off_without_an_altitude_uses_mis_takeoff_alt(make_autopilot, fly):
    ap, _, _ = make_autopilot(takeoff_altitude_m=4.0)
    assert ap.params["MIS_TAKEOFF_ALT"] == 4.0
    ap.params["MIS_TAKEOFF_ALT"] = 6.0  # as a PARAM_SET leaves it
    ap.arm()
    ap.takeoff(math.nan)
    fly(ap, 30, until=lambda: ap.mode == "HOLD")
    assert ap.kin.altitude_m == pytest.approx(6.0, abs=0.2)


def test_a_take_off_goes_at_least_1_m_up(make_autopilot, fly):
    ap, _, _ = make_autopilot()
    ap.arm()
    ap.takeoff(HOME_ALT - 50.0)  # below home
    fly(ap, 10, until=lambda: ap.mode == "HOLD")
    assert ap.kin.altitude_m == pytest.approx(1.0, abs=0.2)


def test_ardupilot_takes_off_only_in_guided_and_stays_there(make_autopilot, fly):
    ap, sent, _ = make_autopilot("ardupilot")
    ap.arm()
    assert ap.takeoff(10.0) == DENIED
    assert sent.texts()[-1] == "Takeoff denied: not in GUIDED"
    ap.request_mode("GUIDED")
    assert ap.takeoff(10.0) == ACCEPTED  # metres above home
    assert (ap.mode, ap.behaviour) == ("GUIDED", Behaviour.TAKEOFF)
    assert ap.takeoff(20.0) == DENIED  # already taking off
    assert fly(ap, 30, until=lambda: ap.behaviour is Behaviour.GUIDED)
    assert ap.mode == "GUIDED" and ap.kin.altitude_m == pytest.approx(10.0, abs=0.2)
    assert sent.texts()[-1] == "Mode GUIDED: takeoff complete"
    fly(ap, 10)
    assert ap.kin.altitude_m == pytest.approx(10.0, abs=0.01)  # holds the target


def test_ardupilot_take_off_without_an_altitude_uses_pilot_tkoff_alt_in_cm(make_autopilot, fly):
    ap, _, _ = make_autopilot("ardupilot", takeoff_altitude_m=3.0)
    assert ap.params["PILOT_TKOFF_ALT"] == 300.0
    ap.params["PILOT_TKOFF_ALT"] = 700.0
    ap.arm()
    ap.request_mode("GUIDED")
    ap.takeoff(0.0)
    fly(ap, 30, until=lambda: ap.behaviour is Behaviour.GUIDED)
    assert ap.kin.altitude_m == pytest.approx(7.0, abs=0.2)


def test_a_setpoint_ends_ardupilots_take_off_but_not_px4s(make_autopilot, fly):
    ap, sent, _ = make_autopilot("ardupilot")
    ap.arm()
    ap.request_mode("GUIDED")
    ap.takeoff(10.0)
    fly(ap, 1.0)
    texts = sent.texts()
    ap.setpoint(position(5, 0, -4))
    assert (ap.mode, ap.behaviour) == ("GUIDED", Behaviour.GUIDED)
    assert sent.texts() == texts  # silently: it is still GUIDED
    fly(ap, 20)
    np.testing.assert_allclose(ap.kin.position_ned_m, [5, 0, -4], atol=0.01)

    px4, _, _ = make_autopilot("px4")
    px4.arm()
    px4.takeoff(HOME_ALT + 10)
    px4.setpoint(position(5, 0, -4))
    assert px4.mode == "TAKEOFF"
    fly(px4, 30, until=lambda: px4.mode == "HOLD")
    np.testing.assert_allclose(px4.kin.position_ned_m, [0, 0, -10], atol=0.2)


# ---- guided / offboard ---------------------------------------------------------------


def test_px4_offboard_needs_a_setpoint_stream_and_falls_back_to_hold(airborne, fly):
    ap, sent, _ = airborne(speedup=4.0)
    assert ap.request_mode("OFFBOARD") == DENIED
    assert sent.texts() == ["Offboard refused: no setpoints"]
    ap.setpoint(position(8, -6, -12))
    assert ap.request_mode("OFFBOARD") == ACCEPTED and ap.behaviour is Behaviour.GUIDED
    ap.setpoint(position(8, -6, -12))  # now flown
    for _ in range(200):  # 10 s of a stream every 0.05 s
        ap.setpoint(position(8, -6, -12))
        fly(ap, 0.05)
    np.testing.assert_allclose(ap.kin.position_ned_m, [8, -6, -12], atol=0.01)
    # Setpoints stop: 0.5 s of wall time at 4x is 2 s of vehicle time.
    stopped_s = ap.time_s
    assert fly(ap, 5, until=lambda: ap.mode == "HOLD")
    assert ap.time_s - stopped_s == pytest.approx(2.0, abs=0.06)
    assert sent.texts()[-1] == "Mode HOLD: offboard setpoints lost"


def test_ardupilot_guided_flies_a_single_target_and_keeps_it(airborne, fly):
    ap, sent, _ = airborne("ardupilot")
    ap.setpoint(position(6, 4, -10))
    fly(ap, 60)
    assert (ap.mode, ap.behaviour) == ("GUIDED", Behaviour.GUIDED)
    np.testing.assert_allclose(ap.kin.position_ned_m, [6, 4, -10], atol=0.01)
    assert sent.texts() == []


def test_setpoints_outside_guided_are_not_flown(airborne, fly):
    ap, _, _ = airborne()
    ap.setpoint(position(20, 0, -10))
    fly(ap, 10)
    np.testing.assert_allclose(ap.kin.position_ned_m, [0, 0, -10], atol=0.2)


def test_a_velocity_setpoint_is_flown_and_a_masked_one_ignored(airborne, fly):
    ap, _, _ = airborne("ardupilot")
    velocity = Setpoint(0b0000_1101_1100_0111, 0.0, (1.0, 0.0, 0.0), lambda: np.zeros(3))
    ap.setpoint(velocity)
    fly(ap, 5)
    assert ap.kin.velocity_ned_m_s[0] == pytest.approx(1.0, abs=1e-6)
    nothing = Setpoint(0b0000_1101_1111_1111, 0.0, (0.0, 5.0, 0.0), lambda: np.zeros(3))
    ap.setpoint(nothing)
    fly(ap, 1)
    assert ap.kin.velocity_ned_m_s[1] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize(("flavour", "mode"), [("px4", "HOLD"), ("ardupilot", "GUIDED")])
def test_a_reposition_flies_in_the_flavours_mode(airborne, fly, flavour, mode):
    ap, _, _ = airborne(flavour)
    if flavour == "ardupilot":
        ap.request_mode("LOITER")
    lat, lon, _ = FRAME.to_geodetic(np.array([15.0, 0.0, 0.0]))
    assert ap.reposition(lat, lon, HOME_ALT + 8, math.radians(90)) == ACCEPTED
    assert ap.mode == mode
    fly(ap, 30)
    np.testing.assert_allclose(ap.kin.position_ned_m, [15, 0, -8], atol=0.01)
    assert ap.kin.yaw_deg == pytest.approx(90.0)
    assert ap.reposition(math.nan, 0.0, math.nan, math.nan) == ACCEPTED  # stay here
    fly(ap, 5)
    np.testing.assert_allclose(ap.kin.position_ned_m, [15, 0, -8], atol=0.01)


def test_a_disarmed_vehicle_does_not_reposition_or_return(make_autopilot):
    ap, _, _ = make_autopilot()
    assert ap.reposition(PX4_SITL_HOME.lat_deg, PX4_SITL_HOME.lon_deg, 500.0, 0.0) == DENIED
    assert ap.return_to_launch() == DENIED and ap.mode == "HOLD"


# ---- return and landing --------------------------------------------------------------


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_return_climbs_first_then_flies_home_and_lands(airborne, fly, flavour):
    ap, sent, _ = airborne(flavour, alt_m=5.0, rtl_altitude_m=20.0)
    ap.reposition(*FRAME.to_geodetic(np.array([30.0, 0.0, -5.0])), math.nan)
    fly(ap, 30)
    assert ap.return_to_launch() == ACCEPTED and ap.mode == "RTL"
    track = []
    fly(ap, 120, until=lambda: track.append(ap.kin.position_ned_m.copy()) or not ap.armed)
    up = next(i for i, p in enumerate(track) if p[2] < -19.8)
    assert max(abs(p[0] - 30) for p in track[:up]) < 0.01  # straight up, then home
    assert min(p[2] for p in track) == pytest.approx(-20.0, abs=0.01)
    p = ap.kin.position_ned_m
    assert math.hypot(p[0], p[1]) < 0.2 and p[2] == 0.0  # lands on arrival at home
    assert sent.texts()[-3:] == ["Mode RTL", "Mode LAND: returned", "Disarmed: landed"]


@pytest.mark.parametrize(("flavour", "delay_s"), [("px4", 2.0), ("ardupilot", 1.0)])
def test_a_landing_disarms_after_the_flavours_delay(airborne, fly, flavour, delay_s):
    ap, sent, _ = airborne(flavour, alt_m=3.0)
    assert ap.land() == ACCEPTED and ap.mode == "LAND"
    assert fly(ap, 30, until=lambda: ap.kin.on_ground)
    landed_s = ap.time_s
    assert fly(ap, 5, until=lambda: not ap.armed)
    assert ap.time_s - landed_s == pytest.approx(delay_s, abs=0.11)
    assert sent.texts() == ["Mode LAND", "Disarmed: landed"]


def test_ardupilot_return_altitude_is_rtl_alt_in_centimetres(airborne, fly):
    ap, _, _ = airborne("ardupilot", alt_m=5.0, rtl_altitude_m=12.0)
    assert ap.params["RTL_ALT"] == 1200.0
    ap.params["RTL_ALT"] = 1500.0
    ap.setpoint(position(20, 0, -5))
    fly(ap, 20)
    ap.return_to_launch()
    fly(ap, 20, until=lambda: ap.kin.position_ned_m[0] < 10)  # on its way home
    assert ap.kin.altitude_m == pytest.approx(15.0, abs=0.01)


# ---- parameters and messages ---------------------------------------------------------


def test_setting_px4s_horizontal_speed_limits_the_flight(make_autopilot):
    ap, _, _ = make_autopilot()
    ap.set_param("MPC_XY_VEL_MAX", 3.0)
    assert ap.params["MPC_XY_VEL_MAX"] == 3.0 and ap.kin.limits.horizontal_speed_m_s == 3.0
    ap.set_param("MPC_XY_VEL_MAX", 0.0)
    assert ap.kin.limits.horizontal_speed_m_s == 0.1


def test_a_statustext_is_cut_to_50_bytes_on_the_wire_only(make_autopilot):
    ap, sent, _ = make_autopilot()
    ap.say("x" * 60)
    assert sent[0].text == "x" * 50 and ap.statustexts[-1] == "x" * 60
