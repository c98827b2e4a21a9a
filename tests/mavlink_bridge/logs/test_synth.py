"""The telemetry an on-board log's samples are re-published as."""

import math

import pytest

from mavlink_bridge.dialect import mav
from mavlink_bridge.logs.records import Gap, Home, VehicleSample
from mavlink_bridge.logs.synth import Synthesizer
from mavlink_bridge.modes import custom_mode

NAN = math.nan


def _sample(t, *, lat=47.3977, mode="GUIDED", armed=True, local=None):
    return VehicleSample(t, 1, lat, 8.5456, 510.0, 22.0, local, (3.0, 4.0, -1.0), 10.0, -5.0,
                         270.0, armed, mode, "test")  # fmt: skip


def _decode(packets):
    parser = mav.MAVLink(None)
    return [parser.parse_char(bytearray(p)) for p in packets]


def test_a_sample_becomes_an_autopilots_telemetry():
    synth = Synthesizer(mav.MAV_AUTOPILOT_ARDUPILOTMEGA, mav.MAV_TYPE_QUADROTOR)
    assert synth.packets(Home(0.0, 47.3976, 8.5455, 488.0)) == []  # sent with the next sample
    msgs = {m.get_type(): m for m in _decode(synth.packets(_sample(100.0)))}
    assert set(msgs) == {"HEARTBEAT", "GLOBAL_POSITION_INT", "GPS_RAW_INT",
                         "LOCAL_POSITION_NED", "ATTITUDE", "HOME_POSITION"}  # fmt: skip
    hb = msgs["HEARTBEAT"]
    assert hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.type == mav.MAV_TYPE_QUADROTOR
    assert hb.custom_mode == custom_mode("ardupilot", "GUIDED")
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    g = msgs["GLOBAL_POSITION_INT"]
    assert (g.lat, g.lon, g.alt, g.relative_alt) == (473977000, 85456000, 510000, 22000)
    assert (g.vx, g.vy, g.vz, g.hdg, g.time_boot_ms) == (300, 400, -100, 27000, 0)
    assert msgs["GPS_RAW_INT"].fix_type == mav.GPS_FIX_TYPE_3D_FIX
    a = msgs["ATTITUDE"]
    assert (math.degrees(a.roll), math.degrees(a.yaw)) == pytest.approx((10.0, -90.0))
    h = msgs["HOME_POSITION"]
    assert (h.latitude, h.longitude, h.altitude) == (473976000, 85455000, 488000)
    # no local position logged: the one of the sample from home (111 m north of it)
    loc = msgs["LOCAL_POSITION_NED"]
    assert (loc.x, loc.z) == pytest.approx((11.1, -22.0), abs=0.1)


def test_heartbeat_and_home_about_once_a_second_and_time_from_the_first_sample():
    synth = Synthesizer(mav.MAV_AUTOPILOT_PX4, mav.MAV_TYPE_QUADROTOR)
    kinds = []
    for k in range(25):  # 5 s at 5 Hz
        msgs = _decode(synth.packets(_sample(50.0 + k * 0.2, mode="POSCTL",
                                             local=(1.0, 2.0, -3.0))))  # fmt: skip
        kinds += [m.get_type() for m in msgs]
        last = {m.get_type(): m for m in msgs}
    assert kinds.count("HEARTBEAT") == 5 and kinds.count("HOME_POSITION") == 5
    assert kinds.count("GLOBAL_POSITION_INT") == 25
    assert last["GLOBAL_POSITION_INT"].time_boot_ms == 4800
    assert (last["LOCAL_POSITION_NED"].x, last["LOCAL_POSITION_NED"].z) == (1.0, -3.0)
    assert synth.packets(Gap(1.0, 2.0)) == []


def test_modes_by_the_logs_autopilot_and_vehicle_type():
    plane = Synthesizer(mav.MAV_AUTOPILOT_ARDUPILOTMEGA, mav.MAV_TYPE_FIXED_WING)
    (hb,) = [m for m in _decode(plane.packets(_sample(0.0, mode="FBWA"))) if
             m.get_type() == "HEARTBEAT"]  # fmt: skip
    assert hb.custom_mode == 5 and hb.type == mav.MAV_TYPE_FIXED_WING  # ArduPlane's FBWA
    px4 = Synthesizer(mav.MAV_AUTOPILOT_PX4, mav.MAV_TYPE_QUADROTOR)
    (hb,) = [m for m in _decode(px4.packets(_sample(0.0, mode="MISSION", armed=False)))
             if m.get_type() == "HEARTBEAT"]  # fmt: skip
    assert hb.custom_mode == custom_mode("px4", "MISSION")
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    unknown = Synthesizer(mav.MAV_AUTOPILOT_PX4, mav.MAV_TYPE_QUADROTOR)
    (hb,) = [m for m in _decode(unknown.packets(_sample(0.0, mode=None)))
             if m.get_type() == "HEARTBEAT"]  # fmt: skip
    assert hb.custom_mode == 0
