"""``uavsense stub`` runs real stub vehicles until SIGINT/SIGTERM and leaves nothing behind."""

import os
import shutil
import signal
import subprocess
import sys

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

from tests.lattice_sim.stub_vehicle.test_vehicle_pymavlink import free_udp_port


def test_stub_command_serves_a_vehicle_and_stops_cleanly_on_sigterm():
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
    assert proc.returncode == 130, err
    assert f"udpout:127.0.0.1:{port}" in out and "system 1" in out


def test_stub_refuses_what_it_cannot_do_yet():
    exe = shutil.which("uavsense")
    cmd = [exe] if exe else [sys.executable, "-m", "missions.cli"]
    res = subprocess.run(
        [*cmd, "stub", "--flavour", "ardupilot"], capture_output=True, text=True, timeout=30
    )
    assert res.returncode == 2 and "only 'px4'" in res.stderr
