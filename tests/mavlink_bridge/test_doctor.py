"""``uavsense doctor`` against the real stub over loopback UDP."""

import shutil
import subprocess
import sys
import time

import pytest

from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.vehicle import StubVehicle
from mavlink_bridge.doctor import diagnose
from mavlink_bridge.errors import ConnectionTimeout


@pytest.mark.parametrize(("flavour", "mode"), [("px4", "HOLD"), ("ardupilot", "STABILIZE")])
def test_doctor_reports_a_healthy_stub(flavour, mode, free_udp_port):
    port = free_udp_port()
    stub = StubVehicle(
        StubConfig(flavour=flavour, speedup=5.0, connect=(f"udpout:127.0.0.1:{port}",))
    ).start()
    try:
        report = diagnose(f"udpin://127.0.0.1:{port}", listen_s=1.0, timeout_s=5.0)
    finally:
        stub.stop()
    assert (report.system, report.flavour, report.mode, report.armed) == (1, flavour, mode, False)
    assert report.home == pytest.approx((47.397742, 8.545594, 488.0), abs=1e-6)
    assert report.gps_fix_type == 3 and report.battery_percent == 100
    assert report.missing == ()
    assert any("heard system 1 component 1" in line for line in report.lines())


def test_nothing_on_the_port_is_a_connection_timeout_with_a_hint(free_udp_port):
    port = free_udp_port()
    t0 = time.monotonic()
    with pytest.raises(ConnectionTimeout) as info:
        diagnose(f"udpin:127.0.0.1:{port}", timeout_s=1.0)
    assert time.monotonic() - t0 < 3.0
    assert str(port) in str(info.value) and "14540" in info.value.hint


def test_doctor_command_line(free_udp_port):
    exe = shutil.which("uavsense")
    cmd = [exe] if exe else [sys.executable, "-m", "missions.cli"]
    port = free_udp_port()
    res = subprocess.run(
        [*cmd, "doctor", f"udpin://127.0.0.1:{port}", "--timeout-s", "1"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert res.returncode == 2 and "no autopilot heartbeat" in res.stderr
    stub = StubVehicle(StubConfig(connect=(f"udpout:127.0.0.1:{port}",))).start()
    try:
        res = subprocess.run(
            [*cmd, "doctor", f"udpin:127.0.0.1:{port}", "--listen-s", "1"],
            capture_output=True,
            text=True,
            timeout=30,
        )
    finally:
        stub.stop()
    assert res.returncode == 0, res.stderr
    assert "mode HOLD" in res.stdout and "nothing missing" in res.stdout


def test_a_serial_port_that_is_not_there_is_a_link_open_error_with_a_hint():
    from mavlink_bridge.errors import LinkOpenError

    with pytest.raises(LinkOpenError) as info:
        diagnose("serial:///dev/ttyNOSUCH0:57600", listen_s=0.1, timeout_s=0.5)
    assert info.value.url == "serial:///dev/ttyNOSUCH0:57600"
    assert "ttyNOSUCH0" in str(info.value) and "dialout" in info.value.hint


def test_doctor_names_refused_requests_and_gets_old_firmware_ready(free_udp_port):
    port = free_udp_port()
    stub = StubVehicle(
        StubConfig(
            flavour="ardupilot",
            firmware="legacy",
            speedup=5.0,
            connect=(f"udpout:127.0.0.1:{port}",),
        )
    ).start()
    try:
        report = diagnose(f"udpin://127.0.0.1:{port}", listen_s=0.5, timeout_s=5.0)
    finally:
        stub.stop()
    assert report.firmware == "ArduCopter 3.5.7"
    assert "SET_MESSAGE_INTERVAL UNSUPPORTED → streams asked with REQUEST_DATA_STREAM" in (
        report.protocol_notes
    )
    assert report.missing == () and report.gps_fix_type == 3
    lines = report.lines()
    assert "firmware: ArduCopter 3.5.7" in lines
    assert any(line.startswith("protocol: REQUEST_MESSAGE UNSUPPORTED") for line in lines)


def test_doctor_waits_for_a_booting_vehicle_and_says_why_meanwhile(free_udp_port):
    port = free_udp_port()
    # No fix for 2 vehicle seconds at 1x: missing at first, then ready.
    stub = StubVehicle(
        StubConfig(gps_fix_after_s=2.0, connect=(f"udpout:127.0.0.1:{port}",))
    ).start()
    seen: list[list[str]] = []
    try:
        report = diagnose(
            f"udpin://127.0.0.1:{port}", listen_s=0.2, timeout_s=5.0, wait_s=15.0,
            progress=seen.append,
        )  # fmt: skip
    finally:
        stub.stop()
    assert report.missing == () and report.gps_fix_type == 3
    assert 1.0 < report.waited_s < 15.0
    assert seen and any("fix" in line.lower() for line in seen[0])
    assert any("nothing missing (ready after" in line for line in report.lines())


def test_doctor_that_runs_out_of_time_lists_what_is_missing(free_udp_port):
    port = free_udp_port()
    stub = StubVehicle(
        StubConfig(gps_fix_after_s=600.0, connect=(f"udpout:127.0.0.1:{port}",))
    ).start()
    try:
        report = diagnose(f"udpin://127.0.0.1:{port}", listen_s=0.2, timeout_s=5.0, wait_s=1.5)
    finally:
        stub.stop()
    assert 1.5 <= report.waited_s < 3.0
    assert any("3-D GPS fix" in m or "GLOBAL_POSITION_INT" in m for m in report.missing)
