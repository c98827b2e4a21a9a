"""Failsafes and link faults over loopback UDP, with a plain pymavlink ground station."""

import time

import pytest

from mavlink_bridge.dialect import mav


def test_losing_the_ground_station_holds_then_returns_at_20x_speed(
    free_udp_port, ground_station, stub_with
):
    port = free_udp_port()
    gcs = ground_station(port)
    vehicle = stub_with(port, speedup=20.0, gcs_timeout_s=5.0, gcs_rtl_after_s=10.0)
    try:
        gcs.take_off()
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


def test_low_battery_returns_to_launch(free_udp_port, ground_station, stub_with):
    from lattice_sim.stub_vehicle.kinematics import Limits

    port = free_udp_port()
    gcs = ground_station(port)
    vehicle = stub_with(
        port, speedup=20.0, low_battery=0.8, limits=Limits(battery_endurance_s=100.0)
    )
    try:
        gcs.take_off(5.0)
        assert gcs.pump(20, lambda: gcs.mode() == "RTL")
        assert any("low battery" in t for t in gcs.texts)
        # The heartbeat showing RTL may arrive before the BATTERY_STATUS sent after the
        # charge crossed 80 %: the next ones say it.
        assert gcs.pump(5, lambda: gcs.get("BATTERY_STATUS").battery_remaining <= 80)
        assert gcs.pump(60, lambda: not gcs.armed())
    finally:
        vehicle.stop()
        gcs.close()


def test_loss_latency_and_a_cut_link(free_udp_port, ground_station, stub_with):
    from lattice_sim.stub_vehicle.link import Faults

    port = free_udp_port()
    gcs = ground_station(port)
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
