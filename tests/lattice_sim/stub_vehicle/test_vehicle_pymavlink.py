"""A plain pymavlink ground station flies the stub over real UDP sockets on loopback."""

import math
import socket
import time

import numpy as np
import pytest

from lattice_sim.stub_vehicle.vehicle import StubConfig, StubVehicle
from mavlink_bridge.dialect import mav, mavlink2_connection
from mavlink_bridge.modes import PX4_MODES

SPEEDUP = 10.0


class GroundStation:
    """A minimal pymavlink client: system 255, component 190, like MAVProxy."""

    def __init__(self, port: int) -> None:
        self.link = mavlink2_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self.latest: dict[tuple[int, str], object] = {}
        self.send_heartbeats = True
        self.texts: list[str] = []

    def close(self) -> None:
        self.link.close()

    def pump(self, seconds: float, until=None, system: int = 1):
        """Read messages (keeping the latest per system and type) until ``until()``."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            msg = self.link.recv_match(blocking=True, timeout=0.05)
            if msg is not None and msg.get_type() != "BAD_DATA":
                self.latest[(msg.get_srcSystem(), msg.get_type())] = msg
                if msg.get_type() == "STATUSTEXT":
                    self.texts.append(msg.text)
                if msg.get_type() == "HEARTBEAT" and self.send_heartbeats:
                    self.link.mav.heartbeat_send(
                        mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0
                    )
            if until is not None and until():
                return True
        return until is None

    def get(self, kind: str, system: int = 1):
        return self.latest.get((system, kind))

    def command(self, command: int, *params: float, system: int = 1, tries: int = 3) -> int:
        p = [*params, *([0.0] * (7 - len(params)))]
        for _ in range(tries):  # MAVSDK-like: 3 tries, 0.5 s each
            self.latest.pop((system, "COMMAND_ACK"), None)
            self.link.mav.command_long_send(system, 1, command, 0, *p)

            def acked():
                ack = self.get("COMMAND_ACK", system)
                return ack is not None and ack.command == command

            if self.pump(0.5, acked):
                ack = self.get("COMMAND_ACK", system)
                assert ack.target_system == 255 and ack.target_component == 190
                return ack.result
        raise TimeoutError(f"no COMMAND_ACK for command {command}")

    def mode(self, system: int = 1) -> str | None:
        hb = self.get("HEARTBEAT", system)
        if hb is None:
            return None
        code = ((hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF)
        return {v: k for k, v in PX4_MODES.items()}.get(code)

    def armed(self, system: int = 1) -> bool:
        hb = self.get("HEARTBEAT", system)
        return bool(hb and hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)

    def rel_alt_m(self, system: int = 1) -> float:
        gp = self.get("GLOBAL_POSITION_INT", system)
        return math.nan if gp is None else gp.relative_alt / 1000.0

    def local(self, system: int = 1):
        lp = self.get("LOCAL_POSITION_NED", system)
        return None if lp is None else (lp.x, lp.y, lp.z)


@pytest.fixture
def stub_and_gcs(free_udp_port):
    port = free_udp_port()
    gcs = GroundStation(port)
    vehicle = StubVehicle(StubConfig(speedup=SPEEDUP, connect=(f"udpout:127.0.0.1:{port}",)))
    vehicle.start()
    try:
        yield vehicle, gcs
    finally:
        vehicle.stop()
        gcs.close()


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


def test_two_instances_commands_to_system_2_do_not_move_system_1(free_udp_port):
    port = free_udp_port()
    gcs = GroundStation(port)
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


def deg_e7(north_m: float, east_m: float) -> tuple[int, int]:
    lat = 47.397742 + math.degrees(north_m / 6378137.0)
    lon = 8.545594 + math.degrees(east_m / (6378137.0 * math.cos(math.radians(47.397742))))
    return int(lat * 1e7), int(lon * 1e7)


def upload(gcs: GroundStation, items: list[tuple], mission_type: int = 0) -> int:
    """The client side of a mission upload; returns the MISSION_ACK result."""
    gcs.latest.pop((1, "MISSION_ACK"), None)
    gcs.link.mav.mission_count_send(1, 1, len(items), mission_type)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        gcs.latest.pop((1, "MISSION_REQUEST_INT"), None)
        if gcs.pump(0.5, lambda: gcs.get("MISSION_REQUEST_INT") or gcs.get("MISSION_ACK")):
            ack = gcs.get("MISSION_ACK")
            if ack is not None:
                return ack.type
            seq = gcs.get("MISSION_REQUEST_INT").seq
            frame, command, x, y, z = items[seq]
            gcs.link.mav.mission_item_int_send(
                1, 1, seq, frame, command, 0, 1, 0, 0.5, 0, math.nan, x, y, z, mission_type
            )
    raise TimeoutError("mission upload did not finish")


def download(gcs: GroundStation, mission_type: int = 0) -> list:
    gcs.latest.pop((1, "MISSION_COUNT"), None)
    gcs.link.mav.mission_request_list_send(1, 1, mission_type)
    assert gcs.pump(3, lambda: gcs.get("MISSION_COUNT"))
    items = []
    for seq in range(gcs.get("MISSION_COUNT").count):
        gcs.latest.pop((1, "MISSION_ITEM_INT"), None)
        gcs.link.mav.mission_request_int_send(1, 1, seq, mission_type)
        assert gcs.pump(3, lambda: gcs.get("MISSION_ITEM_INT"))
        items.append(gcs.get("MISSION_ITEM_INT"))
    gcs.link.mav.mission_ack_send(1, 1, mav.MAV_MISSION_ACCEPTED, mission_type)
    return items


def test_mission_upload_download_fly_and_clear(stub_and_gcs):
    _, gcs = stub_and_gcs
    gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
    rel, rel_int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    wps = [(10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]
    # Both the current frame number (3) and the superseded one (6) are flown the same.
    items = [(rel, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 8.0)] + [
        (rel if i % 2 else rel_int, mav.MAV_CMD_NAV_WAYPOINT, *deg_e7(n, e), 8.0)
        for i, (n, e) in enumerate(wps)
    ]
    assert upload(gcs, items) == mav.MAV_MISSION_ACCEPTED
    back = download(gcs)
    assert [(it.command, it.x, it.y, it.z) for it in back] == [
        (c, x, y, z) for _, c, x, y, z in items
    ]
    main, sub = PX4_MODES["MISSION"]
    gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert gcs.command(mav.MAV_CMD_DO_SET_MODE, 1 | 128, main, sub) == 0
    reached = []

    def watch():
        msg = gcs.get("MISSION_ITEM_REACHED")
        if msg is not None and (not reached or reached[-1] != msg.seq):
            reached.append(msg.seq)
            if msg.seq >= 1:
                n, e = wps[msg.seq - 1]
                p = gcs.local()
                assert math.dist(p, (n, e, -8.0)) < 1.0
        return reached[-1:] == [3]

    assert gcs.pump(60, watch)
    assert reached == [0, 1, 2, 3]
    assert gcs.pump(
        3,
        lambda: (
            gcs.get("MISSION_CURRENT")
            and gcs.get("MISSION_CURRENT").mission_state == mav.MISSION_STATE_COMPLETE
        ),
    )
    gcs.link.mav.mission_clear_all_send(1, 1, 0)
    assert gcs.pump(3, lambda: gcs.get("MISSION_ACK"))
    assert download(gcs) == []
    assert gcs.command(mav.MAV_CMD_DO_SET_MODE, 1 | 128, main, sub) == mav.MAV_RESULT_DENIED


def test_geofence_is_a_separate_list(stub_and_gcs):
    _, gcs = stub_and_gcs
    gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
    fence = [
        (mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, *deg_e7(n, e), 0.0)
        for n, e in ((-50, -50), (50, -50), (50, 50), (-50, 50))
    ]
    assert upload(gcs, fence, mission_type=mav.MAV_MISSION_TYPE_FENCE) == 0
    assert len(download(gcs, mav.MAV_MISSION_TYPE_FENCE)) == 4
    assert download(gcs, mav.MAV_MISSION_TYPE_MISSION) == []


def stub_with(port: int, **cfg) -> StubVehicle:
    return StubVehicle(StubConfig(connect=(f"udpout:127.0.0.1:{port}",), **cfg)).start()


def take_off(gcs: GroundStation, rel_alt_m: float = 10.0) -> None:
    gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
    gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    gcs.command(mav.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, 488.0 + rel_alt_m)
    assert gcs.pump(30, lambda: gcs.mode() == "HOLD" and abs(gcs.rel_alt_m() - rel_alt_m) < 0.3)


def test_losing_the_ground_station_holds_then_returns_at_20x_speed(free_udp_port):
    port = free_udp_port()
    gcs = GroundStation(port)
    vehicle = stub_with(port, speedup=20.0, gcs_timeout_s=5.0, gcs_rtl_after_s=10.0)
    try:
        take_off(gcs)
        t0, v0 = time.monotonic(), vehicle.vehicle_time_s
        gcs.send_heartbeats = False
        assert gcs.pump(8, lambda: any("lost, holding" in t for t in gcs.texts))
        assert gcs.mode() == "HOLD"
        assert gcs.pump(4, lambda: gcs.mode() == "RTL")
        wall, flown = time.monotonic() - t0, vehicle.vehicle_time_s - v0
        # 3 missed heartbeats (60 s of vehicle time at 20x) + 10 s: about 3.5 s of wall time.
        assert 60.0 <= flown <= 80.0 and 2.5 < wall < 6.0
        assert flown / wall == pytest.approx(20.0, rel=0.15)
        assert any("lost, returning" in t for t in gcs.texts)
        gcs.send_heartbeats = True
        assert gcs.pump(5, lambda: any("regained" in t for t in gcs.texts))
    finally:
        vehicle.stop()
        gcs.close()


def test_low_battery_returns_to_launch(free_udp_port):
    from lattice_sim.stub_vehicle.kinematics import Limits

    port = free_udp_port()
    gcs = GroundStation(port)
    vehicle = stub_with(
        port, speedup=20.0, low_battery=0.8, limits=Limits(battery_endurance_s=100.0)
    )
    try:
        take_off(gcs, 5.0)
        assert gcs.pump(20, lambda: gcs.mode() == "RTL")
        assert any("low battery" in t for t in gcs.texts)
        assert gcs.get("BATTERY_STATUS").battery_remaining <= 80
        assert gcs.pump(60, lambda: not gcs.armed())
    finally:
        vehicle.stop()
        gcs.close()


def test_leaving_the_geofence_returns_to_launch(stub_and_gcs):
    _, gcs = stub_and_gcs
    gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
    circle = [(mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, *deg_e7(0, 0), 0.0)]
    gcs.link.mav.mission_count_send(1, 1, 1, mav.MAV_MISSION_TYPE_FENCE)
    assert gcs.pump(3, lambda: gcs.get("MISSION_REQUEST_INT"))
    gcs.link.mav.mission_item_int_send(
        1,
        1,
        0,
        mav.MAV_FRAME_GLOBAL,
        circle[0][1],
        0,
        1,
        12.0,
        0,
        0,
        0,
        circle[0][2],
        circle[0][3],
        0.0,
        mav.MAV_MISSION_TYPE_FENCE,
    )
    assert gcs.pump(3, lambda: gcs.get("MISSION_ACK"))
    take_off(gcs, 5.0)
    lat, lon = deg_e7(25.0, 0.0)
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
        lat,
        lon,
        493.0,
    )
    assert gcs.pump(30, lambda: gcs.mode() == "RTL")
    assert any("geofence" in t for t in gcs.texts)
    north = gcs.local()[0]
    assert 11.0 < north < 16.0  # turned back just past the 12 m fence


def test_loss_latency_and_a_cut_link(free_udp_port):
    from lattice_sim.stub_vehicle.vehicle import Faults

    port = free_udp_port()
    gcs = GroundStation(port)
    vehicle = stub_with(
        port, speedup=5.0, faults=Faults(loss_in=0.2, loss_out=0.2, latency_s=0.05, seed=1)
    )
    try:
        assert gcs.pump(10, lambda: gcs.get("HEARTBEAT"))
        t0 = time.monotonic()
        results = [  # some need their retries: a try gets through with p = 0.8²
            gcs.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION, tries=8)
            for _ in range(5)
        ]
        assert results == [0] * 5 and time.monotonic() - t0 >= 5 * 0.05
        vehicle.cut_link(1.2)
        gcs.pump(0.2)  # what was already on its way
        gcs.latest.clear()
        gcs.pump(0.8)
        assert gcs.get("HEARTBEAT") is None and gcs.get("GLOBAL_POSITION_INT") is None
        assert gcs.pump(3, lambda: gcs.get("GLOBAL_POSITION_INT"))  # back after the cut
    finally:
        vehicle.stop()
        gcs.close()


def test_global_setpoints_in_both_frame_numbers(stub_and_gcs):
    _, gcs = stub_and_gcs
    take_off(gcs, 5.0)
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


def test_ardupilot_flavour_guided_takeoff_brake_auto_mission_skipping_home(free_udp_port):
    port = free_udp_port()
    gcs = GroundStation(port)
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
        assert upload(gcs, items) == mav.MAV_MISSION_ACCEPTED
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


def test_gps_noise_is_reported_not_flown_and_wind_is_held_against(free_udp_port):
    port = free_udp_port()
    gcs = GroundStation(port)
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
