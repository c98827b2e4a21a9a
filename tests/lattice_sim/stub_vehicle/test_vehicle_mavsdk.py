"""MAVSDK 4.x, a client no one here wrote, flies the stub over loopback UDP."""

import asyncio
import math
import time

import mavsdk.asyncio as mavsdk_asyncio
import pytest
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync

from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.link import Faults
from lattice_sim.stub_vehicle.vehicle import StubVehicle

SPEEDUP = 8.0
HOME = (47.397742, 8.545594, 488.0)


def mission_item(lat_deg: float, lon_deg: float, rel_alt_m: float) -> MissionItem:
    """A fly-through waypoint at 5 m/s with a 1 m acceptance radius and no actions."""
    nan = math.nan
    return MissionItem(
        lat_deg,
        lon_deg,
        rel_alt_m,
        5.0,
        True,
        nan,
        nan,
        MissionItem.CameraAction.NONE,
        nan,
        nan,
        1.0,
        nan,
        nan,
        MissionItem.VehicleAction.NONE,
    )


async def first(stream, predicate, timeout_s: float):
    """The first item of an async stream that satisfies ``predicate``, or fail."""

    async def scan():
        async for item in stream:
            if predicate(item):
                return item
        return None

    return await asyncio.wait_for(scan(), timeout_s)


_opened: list = []  # this test's Mavsdk instances, destroyed by run_with_stub


async def connect(port: int):
    m = mavsdk_asyncio.Mavsdk(
        mavsdk_asyncio.Configuration.create_with_component_type(
            mavsdk_asyncio.ComponentType.GROUND_STATION
        )
    )
    _opened.append(m)
    await m.add_any_connection(f"udpin://127.0.0.1:{port}")  # loopback only
    system = await m.first_autopilot(timeout_s=10.0)
    assert system is not None, "MAVSDK did not find the stub as an autopilot"
    return system


async def arm_and_take_off(tel: TelemetryAsync, act: ActionAsync) -> None:
    """Healthy, armed and above 2.3 m (PX4's default MIS_TAKEOFF_ALT is 2.5 m)."""
    await first(tel.subscribe_health_all_ok(), bool, 15)
    await act.arm()
    await act.takeoff()
    await first(tel.subscribe_position(), lambda p: p.relative_altitude_m > 2.3, 30)


@pytest.fixture
def run_with_stub(free_udp_port):
    """``run_with_stub(scenario, **config)``: ``scenario(port, vehicle)`` against a
    stub on a fresh port, stopped afterwards, and every MAVSDK instance the scenario
    connected destroyed even when it failed (left to the garbage collector, MAVSDK's
    destructor warns in whichever later test it happens to run)."""

    def run(scenario, **config):
        port = free_udp_port()
        vehicle = StubVehicle(
            StubConfig(speedup=SPEEDUP, connect=(f"udpout:127.0.0.1:{port}",), **config)
        )
        vehicle.start()
        try:
            asyncio.run(asyncio.wait_for(scenario(port, vehicle), 120))
        finally:
            while _opened:
                _opened.pop().destroy()
            vehicle.stop()

    return run


def test_mavsdk_health_home_params_arm_takeoff_goto_rtl(run_with_stub):
    async def scenario(port, vehicle):
        system = await connect(port)
        tel, act, par = TelemetryAsync(system), ActionAsync(system), ParamAsync(system)
        await first(tel.subscribe_health_all_ok(), bool, 15)
        home = await first(tel.subscribe_home(), lambda h: h.latitude_deg != 0, 10)
        assert home.latitude_deg == pytest.approx(HOME[0], abs=1e-6)
        await act.set_takeoff_altitude(6.0)  # MIS_TAKEOFF_ALT through the param protocol
        assert await act.get_takeoff_altitude() == pytest.approx(6.0)
        assert await par.get_param_float("RTL_RETURN_ALT") == pytest.approx(30.0)
        await act.arm()
        await first(tel.subscribe_armed(), bool, 10)
        await act.takeoff()
        await first(tel.subscribe_position(), lambda p: abs(p.relative_altitude_m - 6) < 0.2, 30)
        await first(tel.subscribe_flight_mode(), lambda f: f == FlightMode.HOLD, 20)
        north = HOME[0] + math.degrees(20.0 / 6378137.0)
        await act.goto_location(north, HOME[1], HOME[2] + 10.0, 0.0)
        reached = await first(
            tel.subscribe_position(),
            lambda p: abs(p.latitude_deg - north) < 2e-6 and abs(p.relative_altitude_m - 10) < 0.2,
            40,
        )
        assert abs(reached.longitude_deg - HOME[1]) < 2e-6
        await act.return_to_launch()
        await first(tel.subscribe_flight_mode(), lambda f: f == FlightMode.RETURN_TO_LAUNCH, 10)
        await first(tel.subscribe_armed(), lambda a: not a, 90)
        p = await first(tel.subscribe_position(), lambda p: True, 5)
        assert abs(p.latitude_deg - HOME[0]) < 2e-6 and abs(p.relative_altitude_m) < 0.1

    run_with_stub(scenario)


def test_mavsdk_offboard_position_control(run_with_stub):
    async def scenario(port, vehicle):
        system = await connect(port)
        tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        await arm_and_take_off(tel, act)
        await off.set_position_ned(PositionNedYaw(10.0, 5.0, -8.0, 90.0))
        await off.start()
        await first(tel.subscribe_flight_mode(), lambda f: f == FlightMode.OFFBOARD, 10)
        t0 = time.monotonic()
        pv = await first(
            tel.subscribe_position_velocity_ned(),
            lambda s: (
                math.dist((s.position.north_m, s.position.east_m, s.position.down_m), (10, 5, -8))
                < 0.3
            ),
            40,
        )
        assert time.monotonic() - t0 < 40 and pv is not None
        heading = await first(tel.subscribe_heading(), lambda h: abs(h.heading_deg - 90) < 2, 10)
        assert heading is not None
        await off.stop()
        await act.land()
        await first(tel.subscribe_armed(), lambda a: not a, 60)

    run_with_stub(scenario)


def test_mavsdk_uploads_downloads_and_flies_a_three_waypoint_mission(run_with_stub):
    async def scenario(port, vehicle):
        system = await connect(port)
        tel, act, mis = TelemetryAsync(system), ActionAsync(system), MissionAsync(system)
        await first(tel.subscribe_health_all_ok(), bool, 15)
        metres = 1.0 / 6378137.0
        coslat = math.cos(math.radians(HOME[0]))
        wps = [(15.0, 0.0), (15.0, 12.0), (0.0, 12.0)]

        def item(n, e):
            return mission_item(
                HOME[0] + math.degrees(n * metres), HOME[1] + math.degrees(e * metres / coslat), 7.0
            )

        plan = MissionPlan([item(n, e) for n, e in wps])
        await mis.upload_mission(plan)
        back = await mis.download_mission()
        assert len(back.mission_items) == 3
        for got, want in zip(back.mission_items, plan.mission_items, strict=True):
            assert got.latitude_deg == pytest.approx(want.latitude_deg, abs=1e-7)
            assert got.relative_altitude_m == pytest.approx(7.0)
        await arm_and_take_off(tel, act)
        await mis.start_mission()
        await first(tel.subscribe_flight_mode(), lambda f: f == FlightMode.MISSION, 10)
        seen = []

        async def corners():
            async for s in tel.subscribe_position_velocity_ned():
                here = (s.position.north_m, s.position.east_m)
                for i, wp in enumerate(wps):
                    if i not in seen and math.dist(here, wp) < 1.0:
                        seen.append(i)
                if len(seen) == 3 and await mis.is_mission_finished():
                    return

        await asyncio.wait_for(corners(), 60)
        assert seen == [0, 1, 2]
        await act.return_to_launch()
        await first(tel.subscribe_armed(), lambda a: not a, 90)

    run_with_stub(scenario)


def test_mavsdk_mission_upload_survives_30_percent_loss_both_ways(run_with_stub):
    async def scenario(port, vehicle):
        system = await connect(port)
        mis = MissionAsync(system)
        items = [mission_item(HOME[0] + 1e-4 * i, HOME[1], 10.0) for i in range(1, 9)]
        await mis.upload_mission(MissionPlan(items))  # MAVSDK's retries carry it through
        stored = vehicle.missions.lists[0]
        assert [it.seq for it in stored] == list(range(len(stored)))  # none lost, none twice
        waypoints = [it for it in stored if it.command == 16]  # MAV_CMD_NAV_WAYPOINT
        assert [it.x for it in waypoints] == [round(i.latitude_deg * 1e7) for i in items]

    # MAVSDK sends an item at most 5 times, so 5 losses in a row on one stream fail any
    # upload whatever the vehicle does; with seed 7 each message type's draws lose 30 %
    # with no more than 3 in a row (the draws are per type, so the same on a loaded CI).
    run_with_stub(scenario, faults=Faults(loss_in=0.3, loss_out=0.3, seed=7))


def test_mavsdk_flies_the_ardupilot_flavour(run_with_stub):
    async def scenario(port, vehicle):
        system = await connect(port)
        tel, act = TelemetryAsync(system), ActionAsync(system)
        await first(tel.subscribe_health_all_ok(), bool, 15)
        await act.set_takeoff_altitude(5.0)  # ArduPilot: MAVSDK keeps it and sends it in p7
        await act.arm()
        await act.takeoff()  # MAVSDK switches to GUIDED first, as for a real ArduCopter
        await first(tel.subscribe_position(), lambda p: abs(p.relative_altitude_m - 5) < 0.2, 30)
        assert vehicle.mode == "GUIDED"
        north = HOME[0] + math.degrees(12.0 / 6378137.0)
        await act.goto_location(north, HOME[1], HOME[2] + 8.0, 0.0)
        await first(
            tel.subscribe_position(),
            lambda p: abs(p.latitude_deg - north) < 2e-6 and abs(p.relative_altitude_m - 8) < 0.2,
            40,
        )
        await act.land()
        await first(tel.subscribe_armed(), lambda a: not a, 60)
        assert vehicle.mode == "LAND"

    run_with_stub(scenario, flavour="ardupilot")
