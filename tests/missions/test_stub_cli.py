"""``uavsense stub`` runs real stub vehicles until SIGINT/SIGTERM and leaves nothing behind."""

import os
import shutil
import signal
import subprocess
import sys

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil


def test_stub_command_serves_a_vehicle_and_stops_cleanly_on_sigterm(free_udp_port):
    port = free_udp_port()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    exe = shutil.which("uavsense")
    cmd = [exe] if exe else [sys.executable, "-m", "missions.cli"]
    proc = subprocess.Popen(
        [*cmd, "stub", "--speedup", "5", "--connect", f"udpout:127.0.0.1:{port}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=15)
        assert hb is not None and hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
        gcs.close()
    assert proc.returncode == 130 and "stub vehicles stopped" in err, err
    assert f"udpout:127.0.0.1:{port}" in out and "system 1" in out


def test_stub_bad_arguments_get_one_line_errors():
    exe = shutil.which("uavsense")
    cmd = [exe] if exe else [sys.executable, "-m", "missions.cli"]
    for args, needle in (
        (["--speedup", "-2"], "speedup must be positive"),
        (["--instances", "2", "--connect", "udpout:127.0.0.1:9"], "--connect"),
        (["--instances", "0"], "at least 1"),
    ):
        res = subprocess.run([*cmd, "stub", *args], capture_output=True, text=True, timeout=30)
        assert res.returncode == 2 and needle in res.stderr and "Traceback" not in res.stderr


def test_the_readme_mavsdk_script_flies_two_stub_vehicles(free_udp_port):
    from pathlib import Path

    from lattice_sim.stub_vehicle.config import StubConfig
    from lattice_sim.stub_vehicle.vehicle import StubVehicle

    script = Path(__file__).parents[2] / "examples" / "mavsdk_two_vehicles.py"
    ports = [free_udp_port(), free_udp_port()]
    stubs = [
        StubVehicle(StubConfig(instance=i, speedup=5.0, connect=(f"udpout:127.0.0.1:{p}",))).start()
        for i, p in enumerate(ports)
    ]
    try:
        res = subprocess.run(
            [sys.executable, str(script), *map(str, ports)],
            capture_output=True,
            text=True,
            timeout=90,
        )
    finally:
        for s in stubs:
            s.stop()
    assert res.returncode == 0, res.stderr[-2000:]
    for p in ports:
        assert f"UAV on {p}: took off to 2.3 m and landed" in res.stdout
    assert all(not s.armed and s.kin.on_ground for s in stubs)
