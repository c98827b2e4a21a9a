"""A plain pymavlink ground station flies the stub over real UDP sockets on loopback."""

import math
import socket

import numpy as np

from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.vehicle import StubVehicle
from mavlink_bridge.dialect import mav
from mavlink_bridge.modes import PX4_MODES

SPEEDUP = 10.0


def test_found_as_a_px4_autopilot_with_health_and_home(stub_and_gcs):
    _, gcs = stub_and_gcs
    assert gcs.pump(
        5, lambda: gcs.get("HEARTBEAT") and gcs.get("SYS_STATUS") and gcs.get("GPS_RAW_INT")
    )
    hb = gcs.get("HEARTBEAT")
    assert hb.get_srcComponent() == 1 and hb.autopilot == mav.MAV_AUTOPILOT_PX4
    assert hb.type == mav.MAV_TYPE_QUADROTOR and hb.base_mode & 1
    status = gcs.get("SYS_STATUS")
    gps_bit = mav.MAV_SYS_STATUS_SENSOR_GPS
    assert status.onboard_control_sensors_health & gps_bit
    assert gcs.get("GPS_RAW_INT").fix_type >= 3
    assert gcs.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    assert gcs.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION) == 0
    assert gcs.pump(3, lambda: gcs.get("AUTOPILOT_VERSION") and gcs.get("HOME_POSITION"))
    assert gcs.get("AUTOPILOT_VERSION").capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert gcs.get("HOME_POSITION").latitude == int(47.397742 * 1e7)
    assert gcs.command(60000) == mav.MAV_RESULT_UNSUPPORTED


def test_arm_takeoff_offboard_land_disarm(stub_and_gcs):
    vehicle, gcs = stub_and_gcs
    gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
    assert gcs.command(mav.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, 498.0) == mav.MAV_RESULT_DENIED
    assert gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    assert gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0  # arming twice is fine
    assert gcs.command(mav.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, 498.0) == 0  # 10 m AMSL+
    assert gcs.pump(10, lambda: gcs.mode() == "TAKEOFF")
    assert gcs.pump(30, lambda: gcs.mode() == "HOLD" and abs(gcs.rel_alt_m() - 10) < 0.3)
    assert gcs.armed()
    # OFFBOARD is refused without setpoints, accepted with a stream of them.
    main, sub = PX4_MODES["OFFBOARD"]
    assert gcs.command(mav.MAV_CMD_DO_SET_MODE, 1 | 128, main, sub) == mav.MAV_RESULT_DENIED
    ignore_vel_acc_yaw = 0b0000_1101_1111_1000

    def setpoint():
        gcs.link.mav.set_position_target_local_ned_send(
            0,
            1,
            1,
            mav.MAV_FRAME_LOCAL_NED,
            ignore_vel_acc_yaw,
            8.0,
            -6.0,
            -12.0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )

    for _ in range(5):
        setpoint()
        gcs.pump(0.01)
    assert gcs.command(mav.MAV_CMD_DO_SET_MODE, 1 | 128, main, sub) == 0

    def arrived():
        setpoint()
        p = gcs.local()
        return gcs.mode() == "OFFBOARD" and p is not None and math.dist(p, (8, -6, -12)) < 0.3

    assert gcs.pump(30, arrived)
    # Setpoints stop: PX4 falls back to Hold and says so.
    assert gcs.pump(10, lambda: gcs.mode() == "HOLD")
    assert any("setpoints lost" in t for t in vehicle.statustexts)
    assert gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0) == mav.MAV_RESULT_DENIED  # in air
    assert gcs.command(mav.MAV_CMD_NAV_LAND) == 0
    assert gcs.pump(
        40,
        lambda: (
            not gcs.armed()
            and gcs.get("EXTENDED_SYS_STATE")
            and gcs.get("EXTENDED_SYS_STATE").landed_state == mav.MAV_LANDED_STATE_ON_GROUND
        ),
    )
    p = gcs.local()
    assert math.dist(p[:2], (8, -6)) < 0.3 and abs(p[2]) < 0.05


def test_reposition_and_return_to_launch(stub_and_gcs):
    vehicle, gcs = stub_and_gcs
    gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
    assert gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    # MIS_TAKEOFF_ALT, 2.5 m
    assert gcs.command(mav.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7) == 0, list(vehicle.statustexts)
    assert gcs.pump(20, lambda: gcs.mode() == "HOLD" and abs(gcs.rel_alt_m() - 2.5) < 0.2), (
        gcs.mode(),
        gcs.rel_alt_m(),
        list(vehicle.statustexts),
    )
    lat = 47.397742 + math.degrees(15.0 / 6378137.0)  # 15 m north
    gcs.link.mav.command_int_send(
        1,
        1,
        mav.MAV_FRAME_GLOBAL,
        mav.MAV_CMD_DO_REPOSITION,
        0,
        0,
        -1,
        1,
        0,
        math.nan,
        int(lat * 1e7),
        int(8.545594 * 1e7),
        496.0,
    )
    assert gcs.pump(30, lambda: gcs.local() and math.dist(gcs.local(), (15, 0, -8)) < 0.3)
    assert gcs.command(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH) == 0
    assert gcs.pump(5, lambda: gcs.mode() == "RTL")
    assert gcs.pump(60, lambda: not gcs.armed())
    p = gcs.local()
    assert math.dist(p, (0, 0, 0)) < 0.3


def test_two_instances_commands_to_system_2_do_not_move_system_1(free_udp_port, ground_station):
    port = free_udp_port()
    gcs = ground_station(port)
    stubs = [
        StubVehicle(StubConfig(instance=i, speedup=SPEEDUP, connect=(f"udpout:127.0.0.1:{port}",)))
        for i in (0, 1)
    ]
    for s in stubs:
        s.start()
    try:
        assert gcs.pump(5, lambda: gcs.get("HEARTBEAT", 1) and gcs.get("HEARTBEAT", 2))
        assert gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, system=2) == 0
        assert gcs.command(mav.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, 493.0, system=2) == 0
        assert gcs.pump(20, lambda: abs(gcs.rel_alt_m(2) - 5.0) < 0.2, system=2)
        assert not gcs.armed(1) and abs(gcs.rel_alt_m(1)) < 0.01
        assert stubs[0].kin.on_ground and not stubs[0].armed
    finally:
        for s in stubs:
            s.stop()
        gcs.close()


def test_garbage_and_foreign_messages_do_not_crash_it(stub_and_gcs):
    vehicle, gcs = stub_and_gcs
    gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
    vehicle_address = vehicle.link.connections[0].port.getsockname()  # where it listens
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for payload in (b"\xfd\x09garbage", b"\x00" * 300, b"\xfe\x05\x00\x00"):
            sock.sendto(payload, vehicle_address)
    finally:
        sock.close()
    gcs.link.mav.command_long_send(7, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    gcs.pump(0.5)
    assert not vehicle.armed  # addressed to system 7: ignored
    assert gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    assert vehicle.running


def test_global_setpoints_in_both_frame_numbers(stub_and_gcs, deg_e7):
    _, gcs = stub_and_gcs
    gcs.take_off(5.0)
    lat, lon = deg_e7(-6.0, 9.0)
    main, sub = PX4_MODES["OFFBOARD"]
    targets = {mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: 7.0, mav.MAV_FRAME_GLOBAL: 488.0 + 9.0}
    for frame, alt in targets.items():

        def setpoint(frame=frame, alt=alt):
            gcs.link.mav.set_position_target_global_int_send(
                0, 1, 1, frame, 0b0000_1101_1111_1000, lat, lon, alt, 0, 0, 0, 0, 0, 0, 0, 0
            )

        for _ in range(5):  # a stream, as PX4 wants before it accepts OFFBOARD
            setpoint()
            gcs.pump(0.01)
        if gcs.mode() != "OFFBOARD":
            assert gcs.command(mav.MAV_CMD_DO_SET_MODE, 1 | 128, main, sub) == 0
        up = alt - 488.0 if frame == mav.MAV_FRAME_GLOBAL else alt

        def there(up=up, setpoint=setpoint):
            setpoint()
            p = gcs.local()
            return p is not None and math.dist(p, (-6.0, 9.0, -up)) < 0.3

        assert gcs.pump(30, there)


def test_ardupilot_flavour_guided_takeoff_brake_auto_mission_skipping_home(
    free_udp_port, ground_station, deg_e7, stub_with
):
    port = free_udp_port()
    gcs = ground_station(port)
    vehicle = stub_with(port, speedup=10.0, flavour="ardupilot")
    ap = {"STABILIZE": 0, "AUTO": 3, "GUIDED": 4, "LAND": 9, "BRAKE": 17}
    try:
        assert gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
        hb = gcs.get("HEARTBEAT")
        assert hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.custom_mode == 0
        assert gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
        assert gcs.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10.0) == 2  # not GUIDED
        gcs.link.mav.set_mode_send(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ap["GUIDED"])
        assert gcs.pump(3, lambda: gcs.get("HEARTBEAT").custom_mode == ap["GUIDED"])
        assert gcs.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10.0) == 0  # p7 relative
        assert gcs.pump(30, lambda: abs(gcs.rel_alt_m() - 10) < 0.2)
        assert gcs.get("HEARTBEAT").custom_mode == ap["GUIDED"]  # no separate takeoff mode
        # GUIDED flies a single position target: no stream needed.
        gcs.link.mav.set_position_target_local_ned_send(
            0,
            1,
            1,
            mav.MAV_FRAME_LOCAL_NED,
            0b0000_1101_1111_1000,
            6.0,
            4.0,
            -10.0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )
        assert gcs.pump(20, lambda: gcs.local() and math.dist(gcs.local(), (6, 4, -10)) < 0.3)
        assert gcs.command(mav.MAV_CMD_DO_SET_MODE, 1, ap["BRAKE"]) == 0
        assert gcs.pump(3, lambda: gcs.get("HEARTBEAT").custom_mode == ap["BRAKE"])
        items = [(mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_WAYPOINT, *deg_e7(0, 0), 488.0)] + [
            (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_CMD_NAV_WAYPOINT, *deg_e7(n, e), 10.0)
            for n, e in ((12.0, 4.0), (12.0, -6.0))
        ]
        assert gcs.upload(items) == mav.MAV_MISSION_ACCEPTED
        assert gcs.command(mav.MAV_CMD_DO_SET_MODE, 1, ap["AUTO"]) == 0
        assert gcs.command(mav.MAV_CMD_MISSION_START, 0, 0) == 0
        reached = []

        def done():
            msg = gcs.get("MISSION_ITEM_REACHED")
            if msg is not None and msg.seq not in reached:
                reached.append(msg.seq)
            return 2 in reached

        assert gcs.pump(40, done)
        assert reached == [1, 2]  # item 0 is home: never flown
        assert math.dist(gcs.local(), (12, -6, -10)) < 1.0
        assert gcs.command(mav.MAV_CMD_NAV_LAND) == 0
        assert gcs.pump(40, lambda: not gcs.armed())
        assert gcs.get("HEARTBEAT").custom_mode == ap["LAND"]
    finally:
        vehicle.stop()
        gcs.close()


def test_gps_noise_is_reported_not_flown_and_wind_is_held_against(
    free_udp_port, ground_station, stub_with
):
    port = free_udp_port()
    gcs = ground_station(port)
    vehicle = stub_with(port, speedup=10.0, gps_noise_m=0.5, wind_ned_m_s=(0.0, 3.0, 0.0))
    try:
        gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
        gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        gcs.command(mav.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, 498.0)
        assert gcs.pump(30, lambda: abs(-vehicle.kin.position_ned_m[2] - 10) < 0.2)
        gcs.pump(3)  # hold against a 3 m/s crosswind
        assert abs(vehicle.kin.position_ned_m[1]) < 0.3
        norths = []
        gcs.pump(3, lambda: norths.append(gcs.local()[0]) and False)
        spread = float(np.std(norths))
        assert 0.2 < spread < 1.0  # noisy reports around a steady vehicle
    finally:
        vehicle.stop()
        gcs.close()
