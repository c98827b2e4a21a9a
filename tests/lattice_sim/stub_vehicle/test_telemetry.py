"""Telemetry: the messages built from the autopilot's state, and their rates."""

import collections

import numpy as np
import pytest

from lattice_sim.stub_vehicle.frames import PX4_SITL_HOME
from lattice_sim.stub_vehicle.missions import MissionItem
from lattice_sim.stub_vehicle.telemetry import DEFAULT_PERIODS_S, ENCODERS, Telemetry
from mavlink_bridge.dialect import mav

ID = {name: getattr(mav, f"MAVLINK_MSG_ID_{name}") for name in (
    "HEARTBEAT", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE", "SYS_STATUS",
    "GPS_RAW_INT", "BATTERY_STATUS", "EXTENDED_SYS_STATE", "SYSTEM_TIME", "HOME_POSITION",
    "MISSION_CURRENT", "GPS_GLOBAL_ORIGIN", "AUTOPILOT_VERSION",
)}  # fmt: skip


@pytest.fixture
def telemetry(make_autopilot):
    """``telemetry(flavour="px4", **config)``: ``(autopilot, telemetry, sent)``; the
    noise draws come from a seeded generator."""

    def make(flavour="px4", **config):
        ap, _, _ = make_autopilot(flavour, **config)
        rng = np.random.default_rng(0)
        sent = []
        tel = Telemetry(ap, sent.append, lambda sigma: rng.normal(0.0, sigma, 3))
        return ap, tel, sent

    return make


def test_every_encoder_builds_its_own_message(telemetry):
    _, tel, _ = telemetry()
    for msg_id, encode in ENCODERS.items():
        assert encode(tel).get_msgId() == msg_id
    assert set(DEFAULT_PERIODS_S) < set(ENCODERS)


@pytest.mark.parametrize(
    ("flavour", "mode", "custom"),
    [("px4", "HOLD", 4 << 16 | 3 << 24), ("px4", "POSCTL", 3 << 16), ("ardupilot", "BRAKE", 17)],
)
def test_the_heartbeat_is_the_flavours(telemetry, flavour, mode, custom):
    ap, tel, _ = telemetry(flavour)
    ap.request_mode(mode)
    hb = tel.message(ID["HEARTBEAT"])
    autopilot = mav.MAV_AUTOPILOT_PX4 if flavour == "px4" else mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert (hb.type, hb.autopilot, hb.custom_mode) == (mav.MAV_TYPE_QUADROTOR, autopilot, custom)
    assert hb.base_mode == mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.system_status == mav.MAV_STATE_STANDBY
    ap.arm()
    hb = tel.message(ID["HEARTBEAT"])
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mav.MAV_STATE_ACTIVE


def test_ardupilots_take_off_is_shown_as_guided_and_landed_state_takeoff(telemetry):
    ap, tel, _ = telemetry("ardupilot")
    ap.advance(0.05)
    ap.arm()
    ap.request_mode("GUIDED")
    ap.takeoff(5.0)
    ap.advance(0.5)
    assert tel.message(ID["HEARTBEAT"]).custom_mode == 4
    state = tel.message(ID["EXTENDED_SYS_STATE"]).landed_state
    assert state == mav.MAV_LANDED_STATE_TAKEOFF


def test_stream_rates_in_vehicle_time(make_autopilot):
    ap, _, _ = make_autopilot()
    times = collections.defaultdict(list)
    tel = Telemetry(ap, lambda m: times[m.get_msgId()].append(ap.time_s), lambda s: np.zeros(3))
    dt_s = 0.05
    for _ in range(200):  # 10 s
        tel.stream()
        ap.advance(dt_s)
    periods_s = {**DEFAULT_PERIODS_S, ID["HEARTBEAT"]: 1.0}
    for msg_id, period_s in periods_s.items():
        gaps = np.diff(times[msg_id])
        assert len(times[msg_id]) >= 10 / (period_s + dt_s)
        assert period_s - 1e-9 <= gaps.min() and gaps.max() <= period_s + dt_s + 1e-9
    assert times[ID["GLOBAL_POSITION_INT"]][0] == 0.0  # all of them at once on start
    assert not times[ID["GPS_GLOBAL_ORIGIN"]] and not times[ID["AUTOPILOT_VERSION"]]


def test_set_message_interval(telemetry):
    ap, tel, sent = telemetry()
    att = ID["ATTITUDE"]
    assert tel.set_interval(att, 500_000) == mav.MAV_RESULT_ACCEPTED
    assert tel.periods_s[att] == 0.5
    assert tel.set_interval(att, -1) == mav.MAV_RESULT_ACCEPTED
    for _ in range(40):
        tel.stream()
        ap.advance(0.05)
    assert all(m.get_msgId() != att for m in sent)
    assert tel.set_interval(att, 0) == mav.MAV_RESULT_ACCEPTED
    assert tel.periods_s[att] == DEFAULT_PERIODS_S[att]
    assert tel.set_interval(ID["HEARTBEAT"], 1) == mav.MAV_RESULT_ACCEPTED  # stays 1 Hz
    assert tel.set_interval(ID["AUTOPILOT_VERSION"], 1) == mav.MAV_RESULT_UNSUPPORTED
    assert tel.set_interval(9999, 1) == mav.MAV_RESULT_UNSUPPORTED


def test_no_global_position_home_or_origin_before_a_fix(telemetry):
    ap, tel, _ = telemetry(gps_fix_after_s=2.0)
    for name in ("GLOBAL_POSITION_INT", "HOME_POSITION", "GPS_GLOBAL_ORIGIN"):
        assert tel.message(ID[name]) is None and not tel.send_once(ID[name])
    assert tel.message(ID["GPS_RAW_INT"]).fix_type == mav.GPS_FIX_TYPE_NO_FIX
    assert tel.message(ID["LOCAL_POSITION_NED"]) is not None
    for _ in range(41):
        ap.advance(0.05)
    assert tel.message(ID["GPS_RAW_INT"]).fix_type == mav.GPS_FIX_TYPE_3D_FIX
    home = tel.message(ID["HOME_POSITION"])
    assert (home.latitude, home.longitude, home.altitude) == (
        round(PX4_SITL_HOME.lat_deg * 1e7),
        round(PX4_SITL_HOME.lon_deg * 1e7),
        488000,
    )
    origin = tel.message(ID["GPS_GLOBAL_ORIGIN"])
    assert (origin.latitude, origin.altitude) == (home.latitude, home.altitude)


def test_positions_speeds_and_heading(telemetry, fly):
    ap, tel, _ = telemetry()
    ap.advance(0.05)
    ap.arm()
    ap.takeoff(PX4_SITL_HOME.alt_amsl_m + 10)
    fly(ap, 1.0)
    gp = tel.message(ID["GLOBAL_POSITION_INT"])
    lp = tel.message(ID["LOCAL_POSITION_NED"])
    k = ap.kin
    assert gp.relative_alt == round(k.altitude_m * 1000) and lp.z == pytest.approx(-k.altitude_m)
    assert gp.alt == pytest.approx(488000 + k.altitude_m * 1000, abs=1)
    assert gp.vz == int(k.velocity_ned_m_s[2] * 100) < 0  # climbing
    assert gp.time_boot_ms == int(ap.time_s * 1000)
    assert tel.message(ID["SYS_STATUS"]).battery_remaining == 100
    assert tel.message(ID["BATTERY_STATUS"]).voltages[0] == 4000
    assert tel.message(ID["EXTENDED_SYS_STATE"]).landed_state == mav.MAV_LANDED_STATE_TAKEOFF
    version = tel.message(ID["AUTOPILOT_VERSION"])
    assert version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert version.uid == 1  # the system id


def test_gps_noise_is_reported_not_flown(telemetry):
    ap, tel, _ = telemetry(gps_noise_m=0.5)
    reports = np.array([tel.message(ID["LOCAL_POSITION_NED"]).x for _ in range(400)])
    assert np.array_equal(ap.kin.position_ned_m, np.zeros(3))
    assert 0.4 < float(np.std(reports)) < 0.6
    _, again, _ = telemetry(gps_noise_m=0.5)
    assert again.message(ID["LOCAL_POSITION_NED"]).x == pytest.approx(reports[0], abs=1e-6)


def test_mission_current_follows_the_mission(make_autopilot):
    ap, sent, lists = make_autopilot()
    tel = Telemetry(ap, sent.append, lambda sigma: np.zeros(3))

    def current():
        m = tel.message(ID["MISSION_CURRENT"])
        return m.seq, m.total, m.mission_state

    assert current() == (0, 0, mav.MISSION_STATE_NO_MISSION)
    lists[0] = [MissionItem(i, 3, 16, 0, 1, 0, 0, 0, 0, 0, 0, 5.0) for i in range(2)]
    assert current() == (0, 2, mav.MISSION_STATE_NOT_STARTED)
    ap.request_mode("MISSION")
    assert current() == (0, 2, mav.MISSION_STATE_ACTIVE)
    ap.set_mission_current(7)  # past the end: done
    assert current() == (1, 2, mav.MISSION_STATE_COMPLETE)
    assert sent[-1].get_type() == "MISSION_CURRENT"


def _fence_square(frame, half_m):
    items = []
    for seq, (n, e) in enumerate([(-half_m, -half_m), (half_m, -half_m), (half_m, half_m),
                                  (-half_m, half_m)]):  # fmt: skip
        lat, lon, _ = frame.to_geodetic(np.array([n, e, 0.0]))
        vertex = mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
        x, y = round(lat * 1e7), round(lon * 1e7)
        items.append(MissionItem(seq, 0, vertex, 0, 1, 4, 0, 0, 0, x, y, 0.0, 1))
    return items


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_sys_status_reports_the_geofence_as_ardupilot_does(make_autopilot, flavour):
    """In either flavour (PX4 itself leaves the bit unset; the stub reports it as
    ArduPilot does). No fence: no geofence bit at all (an idle stub shows no breach); a
    fence loaded: present, enabled and healthy inside it; outside it: present,
    enabled, unhealthy."""
    ap, _, lists = make_autopilot(flavour)
    tel = Telemetry(ap, [].append, lambda sigma: np.zeros(3))
    fence = mav.MAV_SYS_STATUS_GEOFENCE

    def bits():
        m = tel.message(ID["SYS_STATUS"])
        return (bool(m.onboard_control_sensors_present & fence),
                bool(m.onboard_control_sensors_enabled & fence),
                bool(m.onboard_control_sensors_health & fence))  # fmt: skip

    assert bits() == (False, False, False)
    lists[1] = _fence_square(ap.frame, 20.0)
    assert bits() == (True, True, True)
    ap.kin.position_ned_m[:] = (30.0, 0.0, -5.0)  # outside, as a drift would leave it
    assert bits() == (True, True, False)
    others = tel.message(ID["SYS_STATUS"])
    assert others.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_GPS
