"""The Vehicle facade, both backends, against the stub over loopback UDP (and, for the
checks of its arguments, without a link)."""

import asyncio
import math
import time

import pytest

from lattice_sim.stub_vehicle import telemetry
from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.vehicle import StubVehicle
from mavlink_bridge.connect import BACKENDS, connect, make_vehicle
from mavlink_bridge.dialect import mav, mavlink2_connection
from mavlink_bridge.errors import (
    BridgeError,
    CommandRejected,
    ConnectionTimeout,
    LinkLost,
    NotReady,
)
from mavlink_bridge.frames import Anchor
from mavlink_bridge.logs.track import read_track
from mavlink_bridge.modes import custom_mode

SPEEDUP = 20.0
HOME = (47.397742, 8.545594, 488.0)
FLYING_MODE = {"px4": "OFFBOARD", "ardupilot": "GUIDED"}


@pytest.fixture
def run(free_udp_port):
    """``run(scenario, ...)``: ``scenario(vehicle, stub)`` with a stub on a fresh port;
    the stub is stopped afterwards."""

    def run_scenario(
        scenario, *, flavour="px4", backend="pymavlink", anchor=None, tlog=None, **stub_kwargs
    ):
        port = free_udp_port()
        stub = StubVehicle(
            StubConfig(
                flavour=flavour,
                speedup=stub_kwargs.pop("speedup", SPEEDUP),
                connect=(f"udpout:127.0.0.1:{port}",),
                **stub_kwargs,
            )
        ).start()

        async def main():
            async with connect(
                f"udpin://127.0.0.1:{port}", backend=backend, timeout_s=10, anchor=anchor, tlog=tlog
            ) as v:
                return await scenario(v, stub)

        try:
            return asyncio.run(main())
        finally:
            stub.stop()

    return run_scenario


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_each_backend_flies_each_flavour_to_the_targets_and_home(backend, flavour, tmp_path, run):
    targets = [(3.125, 0.0, 5.41), (3.125, 3.125, 10.83), (-6.25, 3.125, 16.24)]

    async def scenario(v, stub):
        await v.wait_ready(10)
        assert v.flavour == flavour and v.system_id == 1
        assert v.home == Anchor(*HOME)
        await v.arm()
        pose = await v.takeoff(4.0)
        assert pose.alt_rel_m >= 3.7 and v.armed
        reached = []
        for t in targets:
            await v.goto(*t)
            reached.append(await v.wait_arrived(0.05, timeout_s=20))
        assert v.mode == FLYING_MODE[flavour]
        truth = stub.kin.position_ned_m.copy()
        await v.return_to_launch()
        landed = await v.wait_landed(30)
        return reached, truth, landed, stub.kin.position_ned_m.copy(), list(stub.statustexts)

    tlog = tmp_path / "flight.tlog"
    reached, truth, landed, at, texts = run(scenario, flavour=flavour, backend=backend, tlog=tlog)
    for t, p in zip(targets, reached, strict=True):
        assert math.dist(t, (p.north_m, p.east_m, p.up_m)) <= 0.05
        # Home is the anchor: above home = above the tangent plane, but for curvature.
        assert p.alt_rel_m == pytest.approx(p.up_m, abs=1e-4)
    # The last pose reported is where the vehicle really was (to float32 precision).
    assert (reached[-1].north_m, reached[-1].east_m, -reached[-1].up_m) == pytest.approx(
        tuple(truth), abs=1e-4
    )
    assert landed, texts
    assert any(t.startswith("Mode RTL") for t in texts)
    assert math.hypot(at[0], at[1]) < 0.3 and abs(at[2]) < 0.05, at  # home, on the ground
    track = read_track(tlog)  # both directions, readable by pymavlink
    assert track.system == 1 and len(track) > 20
    assert track.alt_rel_m.max() > 15.0


def test_exact_arrival_on_a_noiseless_stub_is_micrometres_from_the_target(run):
    async def scenario(v, stub):
        await v.wait_ready(10)
        await v.arm()
        await v.takeoff(3.0)
        await v.goto(12.5, -9.375, 21.650635)
        return await v.wait_arrived(1e-4, timeout_s=30)

    anchor = Anchor(47.3975, 8.5453, 488.0)  # the field's corner, not home
    p = run(scenario, anchor=anchor)
    assert math.dist((p.north_m, p.east_m, p.up_m), (12.5, -9.375, 21.650635)) < 1e-4


def test_goto_geodetic_reaches_the_point(run):
    target = Anchor(*HOME).to_geodetic(-5.0, 7.5, 8.0)

    async def scenario(v, stub):
        await v.wait_ready(10)
        await v.arm()
        await v.takeoff(3.0)
        await v.goto_geodetic(*target)
        return await v.wait_arrived(0.05, timeout_s=30)

    p = run(scenario, backend="mavsdk")
    assert (p.lat_deg, p.lon_deg) == pytest.approx(target[:2], abs=1e-6)
    assert p.alt_amsl_m == pytest.approx(target[2], abs=0.05)


@pytest.mark.parametrize("backend", BACKENDS)
def test_nothing_behind_the_url_raises_connection_timeout_with_the_port_hint(
    backend, free_udp_port
):
    port = free_udp_port()

    async def main():
        async with connect(f"udpin://127.0.0.1:{port}", backend=backend, timeout_s=1.5):
            pass

    t0 = time.monotonic()
    with pytest.raises(ConnectionTimeout) as info:
        asyncio.run(main())
    assert time.monotonic() - t0 < 5.0
    assert f"127.0.0.1:{port}" in str(info.value) and "14540" in str(info.value)


@pytest.mark.parametrize("backend", BACKENDS)
def test_arm_refusal_surfaces_the_vehicle_reason(backend, run):
    async def scenario(v, stub):
        await v.wait_ready(10)
        with pytest.raises(CommandRejected) as info:
            await v.arm(timeout_s=1.5, retry_every_s=0.3)
        return info.value

    err = run(scenario, backend=backend, arm_refusal="PreArm: Throttle not down")
    assert "Throttle not down" in str(err) and err.command == "ARM"
    assert "uavsense doctor" in str(err)


def test_waits_for_the_gps_fix_says_what_is_missing_then_arms(run):
    async def scenario(v, stub):
        with pytest.raises(NotReady) as info:
            await v.wait_ready(0.3)
        await v.wait_ready(10)  # the fix comes 40 vehicle-s = 2 s after start
        await v.arm(timeout_s=10, retry_every_s=0.2)
        return info.value, v.armed

    err, armed = run(scenario, gps_fix_after_s=40.0)
    assert "3-D GPS fix" in str(err) and "uavsense doctor" in str(err)
    assert armed


def test_retries_arming_until_the_estimator_is_ready_and_shows_no_error(run):
    async def scenario(v, stub):
        await asyncio.sleep(0.2)  # connected, but the GPS has no fix yet: no wait_ready
        await v.arm(timeout_s=10, retry_every_s=0.2)
        return v.armed, v.texts_since(-math.inf)

    armed, texts = run(scenario, flavour="ardupilot", gps_fix_after_s=30.0)
    assert armed and "PreArm: Need 3D Fix" in texts  # refused first, in its own words


@pytest.mark.parametrize("backend", BACKENDS)
def test_older_ardupilot_without_do_set_mode_gets_the_set_mode_message(backend, run, tmp_path):
    async def scenario(v, stub):
        await v.wait_ready(10)
        await v.arm()
        await v.takeoff(3.0)
        await v.goto(3.125, 0.0, 5.41)
        pose = await v.wait_arrived(0.05, timeout_s=20)
        await v.hold()
        return pose, v.mode

    tlog = tmp_path / "flight.tlog"
    pose, mode = run(
        scenario, backend=backend, flavour="ardupilot", set_mode_command=False, tlog=tlog
    )
    assert math.dist((pose.north_m, pose.east_m, pose.up_m), (3.125, 0.0, 5.41)) <= 0.05
    assert mode == "LOITER"
    log = mavlink2_connection(str(tlog))
    asked = []
    while (msg := log.recv_match(type="SET_MODE")) is not None:
        asked.append((msg.target_system, msg.custom_mode))
    log.close()
    wanted = {(1, custom_mode("ardupilot", m)) for m in ("GUIDED", "LOITER")}
    assert wanted <= set(asked), asked  # by the message, as that firmware needs


def test_a_cut_link_raises_link_lost_while_waiting(run):
    async def scenario(v, stub):
        await v.wait_ready(10)
        await v.arm()
        await v.takeoff(3.0)
        await v.goto(30.0, 30.0, 20.0)
        stub.cut_link(60.0)
        t0 = time.monotonic()
        with pytest.raises(LinkLost) as info:
            await v.wait_arrived(0.05, timeout_s=30)
        return info.value, time.monotonic() - t0

    err, waited = run(scenario, speedup=5.0)
    assert 2.5 < waited < 5.0  # link_timeout_s is 3 s
    assert "nothing heard" in str(err)


@pytest.mark.parametrize("backend", BACKENDS)
def test_an_uploaded_geofence_is_the_vehicles_and_it_enforces_it(backend, run):
    square = [(-10.0, -10.0), (60.0, -10.0), (60.0, 60.0), (-10.0, 60.0)]

    async def scenario(v, stub):
        await v.wait_ready(10)
        assert await v.upload_geofence(square) == "mission"
        fence = list(stub.missions.lists[1])
        await v.arm()
        await v.takeoff(3.0)
        await v.goto(0.0, -30.0, 5.0)  # 20 m outside
        ok = await v._until(lambda: v.mode == "RTL", 20.0)
        return fence, ok, list(stub.statustexts)

    fence, returned, texts = run(scenario, backend=backend)
    anchor = Anchor(*HOME)
    assert [(it.x, it.y) for it in fence] == [
        tuple(round(d * 1e7) for d in anchor.to_geodetic(n, e, 0.0)[:2]) for n, e in square
    ]
    assert returned and any("geofence breached" in t for t in texts)


def test_goto_takeoff_arrival_and_fence_check_their_arguments_before_any_link():
    v = make_vehicle("udpin://127.0.0.1:14540", backend="pymavlink")
    with pytest.raises(ValueError, match="goto up_m must be finite, got nan"):
        asyncio.run(v.goto(1.0, 2.0, math.nan))
    with pytest.raises(ValueError, match="goto north_m must be finite, got inf"):
        asyncio.run(v.goto(math.inf, 2.0, 3.0))
    with pytest.raises(ValueError, match=r"takeoff alt_rel_m must be > 0, got 0\.0"):
        asyncio.run(v.takeoff(0.0))
    with pytest.raises(ValueError, match="3 or more vertices, got 2"):
        asyncio.run(v.upload_geofence([(0.0, 0.0), (1.0, 1.0)]))
    with pytest.raises(BridgeError, match=r"udpin://127.0.0.1:14540: wait_arrived\(\) before"):
        asyncio.run(v.wait_arrived())
    assert v.target_field is None


@pytest.fixture
def home_moves_when_armed(monkeypatch):
    """The stub's HOME_POSITION reports home 1.7 m higher while it is armed, as PX4 1.16
    SITL moves its home by up to ±1.5 m every second or so, in flight too (the stub
    itself still climbs from its true home, as PX4 does from the ground)."""
    original = telemetry.ENCODERS[mav.MAVLINK_MSG_ID_HOME_POSITION]

    def moved(t):
        msg = original(t)
        if t.autopilot.armed:
            msg.altitude += 1700
        return msg

    monkeypatch.setitem(telemetry.ENCODERS, mav.MAVLINK_MSG_ID_HOME_POSITION, moved)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_takeoff_climbs_above_the_ground_it_armed_on_whatever_home_says_since(
    backend, flavour, run, home_moves_when_armed
):
    """Judged by the latest home, this take-off to 7.5 m would time out at 5.8 m."""

    async def scenario(v, stub):
        await v.wait_ready(10)
        ground_m = v.pose().alt_amsl_m
        await v.arm()
        # The moved home arrives with the next HOME_POSITION (about 1 Hz): on a busy
        # machine only after a quick climb had ended. Waiting for it makes sure the
        # climb is judged while the latest home says otherwise.
        for _ in range(200):
            if v.home is not None and v.home.alt_amsl_m > HOME[2] + 1.0:
                break
            await asyncio.sleep(0.05)
        pose = await v.takeoff(7.5, timeout_s=30)
        await asyncio.sleep(0.5)  # the climb's end: where the autopilot was sent
        return ground_m, pose, v.home, -float(stub.kin.position_ned_m[2])

    ground_m, pose, home, up_m = run(scenario, flavour=flavour, backend=backend)
    assert home.alt_amsl_m == pytest.approx(HOME[2] + 1.7, abs=0.01)  # the moved one
    assert ground_m == pytest.approx(HOME[2], abs=0.05)
    assert pose.alt_amsl_m >= ground_m + 7.5 - 0.4
    assert pose.alt_rel_m < 7.5 - 1.0  # by the moved home
    assert up_m == pytest.approx(7.5, abs=0.3)  # the stub was sent 7.5 m up


@pytest.mark.parametrize("backend", BACKENDS)
def test_goto_from_hold_returns_once_the_heartbeat_shows_offboard(backend, run):
    # The fleet's watchdog reads the heartbeat's mode right after a UAV is taken back
    # from HOLD: the old mode then would look like a pilot's or a failsafe's doing.
    async def scenario(v, stub):
        await v.wait_ready(10)
        await v.arm()
        await v.takeoff(4.0)
        modes = []
        for _ in range(3):
            await v.hold()
            assert v.mode in ("HOLD", "LOITER")
            await v.goto(1.0, 1.0, 5.0)
            modes.append(v.mode)
        return modes

    assert run(scenario, backend=backend) == ["OFFBOARD"] * 3
